#include "common/status.h"

namespace granlab {

std::string Status::ToString() const {
  switch (code_) {
    case StatusCode::kOk: return "OK";
    case StatusCode::kInvalidArgument: return "invalid argument: " + message_;
    case StatusCode::kFailedPrecondition: return "failed precondition: " + message_;
    case StatusCode::kNumericalFailure: return "numerical failure: " + message_;
    case StatusCode::kInternal: return "internal: " + message_;
    case StatusCode::kIoError: return "I/O error: " + message_;
    case StatusCode::kUnavailable: return "unavailable: " + message_;
    case StatusCode::kResourceExhausted: return "resource exhausted: " + message_;
    case StatusCode::kDataLoss: return "data loss: " + message_;
  }
  return message_;
}

}  // namespace granlab
