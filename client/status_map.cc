#include "client/status_map.h"

#include <grpcpp/support/status.h>

#include "proto/status_names.h"

namespace granlab::cli {

int exit_code_for_grpc(int code) {
  switch (static_cast<grpc::StatusCode>(code)) {
    case grpc::StatusCode::OK: return kExitOk;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED: return kExitUnreachable;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED: return kExitAuth;
    default: return kExitServerError;
  }
}

std::string describe_failure(int code, const std::string& message, const std::string& server, bool tls) {
  auto has = [&](const char* s) { return message.find(s) != std::string::npos; };
  switch (static_cast<grpc::StatusCode>(code)) {
    case grpc::StatusCode::UNAVAILABLE: {
      std::string hint = "Is granlab-server running there? Choose another with --server HOST:PORT or GRANLAB_SERVER.";
      if (has("certificate verify failed"))
        hint = "The server's certificate is not trusted: give the CA that signed it with --ca-cert FILE "
               "(or \"ca_cert\" in ~/.config/granlab/config.json).";
      else if (tls && (has("WRONG_VERSION_NUMBER") || has("Handshake") || has("handshake")))
        hint = "The TLS handshake failed; if the server runs without TLS, drop --tls / --ca-cert.";
      else if (!tls && (has("Socket closed") || has("Connection reset")))
        hint = "The server closed the connection; if it uses TLS, add --tls (and --ca-cert FILE).";
      return "cannot reach the granlab server at " + server + " (" + message + ")\n  " + hint;
    }
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return "the granlab server at " + server + " did not answer in time (" + message +
             ")\n  Try again, or raise the deadline with --timeout SECONDS.";
    case grpc::StatusCode::UNAUTHENTICATED:
      return "not authenticated by the server at " + server + ": " + message +
             "\n  Give a valid token with --token, GRANLAB_TOKEN or \"token\" in ~/.config/granlab/config.json "
             "(an admin creates one with: granlab-server token add NAME).";
    case grpc::StatusCode::PERMISSION_DENIED: return "permission denied: " + message;
    case grpc::StatusCode::NOT_FOUND: return message.empty() ? "not found" : message;
    case grpc::StatusCode::INVALID_ARGUMENT: return "rejected by the server: " + message;
    case grpc::StatusCode::UNIMPLEMENTED:
      return "the server at " + server + " does not support this request (" + message +
             "); it may be an older version";
    default: return "server error (" + granlab::v1::grpc_code_name(code) + "): " + message;
  }
}

std::string describe_failure(const grpc::Status& st, const std::string& server, bool tls) {
  return describe_failure(static_cast<int>(st.error_code()), st.error_message(), server, tls);
}

}  // namespace granlab::cli
