// The JSON API routes, /api/v1/... (server/README.md, Dashboard).
#pragma once

#include <httplib.h>

#include <functional>

#include "server/http/context.h"

namespace granlab::server::http {

// Turns a handler that may throw HttpError into an httplib handler that
// answers the error as JSON (dashboard.cc).
using Handler = std::function<void(const httplib::Request&, httplib::Response&)>;
using Wrap = std::function<httplib::Server::Handler(Handler)>;

void add_api_routes(httplib::Server& srv, Context& ctx, const Wrap& wrap);

}  // namespace granlab::server::http
