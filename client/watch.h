// `granlab watch`: a sweep followed live (the Watch stream, else polling),
// drawn in place on a terminal or as plain lines, reconnecting with backoff.
#pragma once

#include <cstdint>

#include "client/rpc_client.h"

namespace granlab::cli {

// Follows the sweep until it ends; the exit code: kExitOk, or
// kExitServerError when some job failed.
int watch_sweep(Client& client, std::int64_t sweep_id, bool plain);

}  // namespace granlab::cli
