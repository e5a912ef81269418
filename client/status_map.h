// Exit codes of `granlab` and the text shown for a failed RPC.
//   0  ok
//   1  the server answered with an error (its message names the field), or
//      a watched sweep ended with failed jobs
//   2  usage error (bad option or value; nothing was sent)
//   3  server unreachable (or not answering within the deadline)
//   4  unauthenticated or permission denied
#pragma once

#include <stdexcept>
#include <string>

namespace grpc {
class Status;
}

namespace granlab::cli {

enum ExitCode : int {
  kExitOk = 0,
  kExitServerError = 1,
  kExitUsage = 2,
  kExitUnreachable = 3,
  kExitAuth = 4,
};

// grpc::StatusCode as int, so the mapping is testable without a server.
int exit_code_for_grpc(int grpc_code);

// A one- or two-line explanation for a failed call to `server`, e.g.
// "cannot reach the granlab server at 127.0.0.1:50551: ... \n(is granlab-server running? ...)".
// `tls`: whether the call used TLS (for the hint when a handshake fails).
std::string describe_failure(const grpc::Status& st, const std::string& server, bool tls = false);
std::string describe_failure(int grpc_code, const std::string& message, const std::string& server, bool tls = false);

// An error the command wants to end with: printed as "granlab: <message>", exits `code`.
struct CommandError : std::runtime_error {
  CommandError(int c, const std::string& message) : std::runtime_error(message), code(c) {}
  int code;
};

}  // namespace granlab::cli
