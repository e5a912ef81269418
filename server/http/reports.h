// Programme reports on the dashboard: `serve --reports DIR` serves each
// DIR/NAME/report.html that `granlab-programme run|report --out DIR/NAME`
// wrote, at /reports/NAME/, and their list at /reports. A report reads
// every sweep it was built from, whoever owns them, so only admins see
// reports. The file is served as it is, under a sandboxing CSP: it is
// self-contained (inline SVG, PNGs as data: URLs) and runs no script.
#pragma once

#include "server/http/context.h"
#include "server/http/router.h"

namespace granlab::server::http {

void add_report_routes(Router& srv, Context& ctx);

}  // namespace granlab::server::http
