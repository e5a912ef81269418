#include "server/token_gate.h"

#include <spdlog/spdlog.h>

namespace granlab::server::rpc {

grpc::Status TokenGate::Process(const InputMetadata& md, grpc::AuthContext*, OutputMetadata*, OutputMetadata*) {
  // The health service and the handlers decide everything else; this only
  // keeps bodies of callers that cannot be anyone from being read.
  const auto it = md.find("authorization");
  std::string header;
  if (it != md.end()) header.assign(it->second.data(), it->second.size());
  auto tok = bearer_token(header);
  if (!tok.ok()) return {StatusCode::UNAUTHENTICATED, tok.status().message()};
  if (tok->empty()) {
    if (!core_.tokens_required) return grpc::Status::OK;  // loopback TLS in auto mode: the handler decides
    const auto path = md.find(":path");
    if (path != md.end() && std::string_view(path->second.data(), path->second.size()).starts_with("/grpc.health."))
      return grpc::Status::OK;  // probes (Kubernetes) carry no token
    return {StatusCode::UNAUTHENTICATED,
            "this server requires a token: send metadata 'authorization: Bearer <token>' (create one with "
            "`granlab-server token add NAME`)"};
  }
  auto id = core_.store.tokens().identify(*tok);
  if (!id.ok()) return to_grpc(id.status());
  if (!*id) return {StatusCode::UNAUTHENTICATED, "unknown or revoked token"};
  return grpc::Status::OK;
}

}  // namespace granlab::server::rpc
