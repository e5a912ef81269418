// The JSON API routes, /api/v1/... (server/README.md, Dashboard).
#pragma once

#include "server/http/message.h"

#include <functional>

#include "server/http/context.h"
#include "server/http/router.h"

namespace granlab::server::http {

// Turns a handler that may throw HttpError into a route's handler that
// answers the error as JSON (dashboard.cc).
using Wrap = std::function<Handler(Handler)>;

void add_api_routes(Router& srv, Context& ctx, const Wrap& wrap);

}  // namespace granlab::server::http
