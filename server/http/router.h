// The dashboard's routes: a method and a regex over the decoded path, as
// the pages and the API declare them (api.cc, pages.cc).
#pragma once

#include <functional>
#include <regex>
#include <string>
#include <vector>

#include "server/http/message.h"

namespace granlab::server::http {

using Handler = std::function<void(const Request&, Response&)>;

class Router {
 public:
  void get(const std::string& pattern, Handler h) { add("GET", pattern, std::move(h)); }
  void post(const std::string& pattern, Handler h) { add("POST", pattern, std::move(h)); }

  // The handler whose pattern matches the whole path (its groups go to
  // req.matches), or nullptr with *status 404, or 405 when only another
  // method has the path. HEAD is not served.
  const Handler* find(Request& req, int* status) const;

 private:
  struct Route {
    std::string method;
    std::regex pattern;
    Handler handler;
  };
  void add(const char* method, const std::string& pattern, Handler h);
  std::vector<Route> routes_;
};

}  // namespace granlab::server::http
