// The one place a gRPC client's channel credentials are made, for the CLI
// and the worker alike: TLS with the system's roots or a CA file (checked to
// hold a PEM certificate, so a wrong file is named at start rather than
// failing every handshake), or plaintext. Each caller keeps its own channel
// arguments (the worker's reconnect backoff, the CLI's message sizes).
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "common/status.h"

namespace granlab::rpc {

// `tls` or a CA file: TLS; else plaintext. Errors name --ca-cert.
Result<std::shared_ptr<grpc::ChannelCredentials>> channel_credentials(bool tls, const std::string& ca_cert_file);

}  // namespace granlab::rpc
