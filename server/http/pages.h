// The HTML pages (/, /sweeps/ID, /jobs/ID, /compare?jobs=..., /login) and
// the embedded static files under /static/. A page is a small shell: its
// script (assets/*.js) reads the JSON API and draws tables and charts.
#pragma once

#include "server/http/message.h"

#include <string>

#include "server/http/api.h"
#include "server/http/context.h"

namespace granlab::server::http {

void add_page_routes(Router& srv, Context& ctx, const Wrap& wrap);
std::string error_page(int status, const std::string& message);
// Text made safe inside HTML elements and attribute values.
std::string html_escape(std::string_view s);

}  // namespace granlab::server::http
