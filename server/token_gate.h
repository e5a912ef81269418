// Refuses calls without a valid token before gRPC reads their body, on TLS
// ports. gRPC's synchronous handlers see a request only once it is read and
// parsed whole, so a check inside the handler lets an unauthenticated peer
// make the server hold a message of any size the limit allows; this
// processor runs on the metadata alone. gRPC 1.51 offers it only for secure
// credentials: plaintext ports (loopback, unix sockets) rely on the memory
// quota instead (docs/reliability.md, "Bounded memory").
#pragma once

#include <grpcpp/security/auth_metadata_processor.h>

#include "server/rpc_core.h"

namespace granlab::server::rpc {

class TokenGate final : public grpc::AuthMetadataProcessor {
 public:
  explicit TokenGate(Core& core) : core_(core) {}
  bool IsBlocking() const override { return true; }  // looks the token up in the store
  grpc::Status Process(const InputMetadata& auth_metadata, grpc::AuthContext* context,
                       OutputMetadata* consumed_auth_metadata, OutputMetadata* response_metadata) override;

 private:
  Core& core_;
};

}  // namespace granlab::server::rpc
