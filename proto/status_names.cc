#include "status_names.h"

#include <iterator>

namespace granlab::v1 {

std::string grpc_code_name(int code) {
  // Indexed by grpc::StatusCode, whose values the gRPC spec fixes (0-16).
  static const char* const kNames[] = {
      "OK",      "CANCELLED",    "UNKNOWN",       "INVALID_ARGUMENT", "DEADLINE_EXCEEDED",   "NOT_FOUND",
      "ALREADY_EXISTS",          "PERMISSION_DENIED",                 "RESOURCE_EXHAUSTED",  "FAILED_PRECONDITION",
      "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL",         "UNAVAILABLE",         "DATA_LOSS",
      "UNAUTHENTICATED"};
  if (code >= 0 && code < static_cast<int>(std::size(kNames))) return kNames[code];
  return "code " + std::to_string(code);
}

}  // namespace granlab::v1
