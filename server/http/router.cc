#include "server/http/router.h"

namespace granlab::server::http {

void Router::add(const char* method, const std::string& pattern, Handler h) {
  routes_.push_back(Route{method, std::regex(pattern), std::move(h)});
}

const Handler* Router::find(Request& req, int* status) const {
  *status = 404;
  for (const Route& r : routes_) {
    std::smatch m;
    if (!std::regex_match(req.path, m, r.pattern)) continue;
    if (r.method != req.method) {
      *status = 405;
      continue;
    }
    req.matches.clear();
    for (const auto& g : m) req.matches.push_back(g.str());
    return &r.handler;
  }
  return nullptr;
}

}  // namespace granlab::server::http
