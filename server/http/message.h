// One HTTP request and its answer, as the dashboard's handlers see them:
// independent of the server library (http_server.h), so the limits of the
// transport and the meaning of the routes can be read and tested apart.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace granlab::server::http {

// Header names compare without case (RFC 9110 §5.1).
struct CaseLess {
  bool operator()(std::string_view a, std::string_view b) const;
};
using Headers = std::multimap<std::string, std::string, CaseLess>;
using Fields = std::multimap<std::string, std::string>;

struct Request {
  std::string method;       // "GET", "POST", ...
  std::string target;       // as sent: path and query, still percent-encoded
  std::string path;         // decoded, without the query
  std::string query;        // after '?', still encoded
  Headers headers;
  std::string body;
  std::string remote_addr;  // the peer's IP address
  Fields params;            // the decoded query (filled by the router)
  std::vector<std::string> matches;  // the route's regex groups; [0] is the path

  bool has_header(std::string_view name) const;
  std::string header(std::string_view name) const;  // "" if absent; the first if repeated
  bool has_param(std::string_view name) const;
  std::string param(std::string_view name) const;
  std::size_t param_count(std::string_view name) const;
};

// A streamed body's next piece: `data` to send (may be empty), `last` when
// the body is complete, `failed` to cut the transfer (the client then sees
// a truncated response rather than a short table).
struct Chunk {
  std::string data;
  bool last = false;
  bool failed = false;
};

struct Response {
  int status = 200;
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  // When set, the body is sent chunked, piece by piece (large CSV).
  std::function<Chunk()> stream;

  // Replaces any earlier value of the header.
  void set_header(const std::string& name, const std::string& value);
  std::string header(std::string_view name) const;
  void set_content(std::string content, const std::string& content_type);
  void set_stream(std::function<Chunk()> source, const std::string& content_type);
  void redirect(const std::string& location, int status = 303);
};

// Percent-decoding of a URL component; '+' is a space only in a query or
// form (`plus_is_space`). nullopt on a malformed escape or on a result that
// is not valid UTF-8.
std::optional<std::string> percent_decode(std::string_view s, bool plus_is_space);
// Percent-encoding of a query value: everything but unreserved characters and '/'.
std::string percent_encode(std::string_view s);
// "a=1&b=2" decoded. A key or value that does not decode is an error naming it.
struct FormError {
  std::string what;  // the undecodable piece, cut and made printable
};
std::optional<FormError> parse_form(std::string_view s, Fields& out);
bool valid_utf8(std::string_view s);

}  // namespace granlab::server::http
