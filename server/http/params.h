// Query-parameter checking for the JSON API: every endpoint names the
// parameters it takes, and anything else, a repeated parameter, or a value
// that does not parse is HTTP 400 with a message naming the parameter (a
// typo such as `?muu=0.3` must not silently return everything).
#pragma once

#include "server/http/message.h"

#include <initializer_list>
#include <optional>
#include <set>
#include <string>

#include "server/http/context.h"

namespace granlab::server::http {

class Params {
 public:
  Params(const Request& req, std::initializer_list<const char*> allowed);

  std::optional<std::string> text(const char* name) const;
  std::optional<double> number(const char* name) const;
  // true/false, also on/off and 1/0 (the CLI prints rotation as on/off).
  std::optional<bool> boolean(const char* name) const;
  std::optional<std::int64_t> integer(const char* name, std::int64_t min, std::int64_t max) const;
  // `limit`: default `def`, 1..max (the server's cap; more is refused, not clamped).
  int limit(int def, int max) const;
  Cursor page_token(bool two_part) const;
  // A job status: the store's lower-case name, or the CLI's upper-case one.
  std::optional<std::string> status(const char* name) const;
  // `format`: json (default) or csv.
  bool csv() const;

 private:
  const Request& req_;
};

// Whether a string names a boolean for Params::boolean.
std::optional<bool> parse_bool(std::string_view s);

}  // namespace granlab::server::http
