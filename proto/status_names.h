// The canonical name of a gRPC status code ("INVALID_ARGUMENT" for 3), for
// messages of the CLI and the worker; a code gRPC does not define prints as
// "code N".
#pragma once

#include <string>

namespace granlab::v1 {

std::string grpc_code_name(int code);

}  // namespace granlab::v1
