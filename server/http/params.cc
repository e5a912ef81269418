#include "server/http/params.h"

#include <cctype>
#include <charconv>
#include <cmath>

namespace granlab::server::http {
namespace {

// Values are echoed in messages; a long or binary one is cut and escaped by
// the JSON encoder, so it cannot break the answer.
std::string shown(const std::string& v) { return v.size() > 64 ? v.substr(0, 64) + "..." : v; }

HttpError bad(const char* name, const std::string& value, const std::string& why) {
  return HttpError(400, std::string(name) + " = '" + shown(value) + "': " + why, name);
}

}  // namespace

std::optional<bool> parse_bool(std::string_view s) {
  if (s == "true" || s == "on" || s == "1") return true;
  if (s == "false" || s == "off" || s == "0") return false;
  return std::nullopt;
}

Params::Params(const Request& req, std::initializer_list<const char*> allowed) : req_(req) {
  std::set<std::string> ok(allowed.begin(), allowed.end());
  for (const auto& [k, v] : req.params) {
    if (!ok.count(k)) {
      std::string list;
      for (const auto& a : ok) list += (list.empty() ? "" : ", ") + a;
      throw HttpError(400, "unknown query parameter '" + shown(k) + "' (this endpoint takes: " +
                               (list.empty() ? "none" : list) + ")", k);
    }
    if (req.param_count(k) > 1) throw HttpError(400, "query parameter '" + k + "' given twice", k);
  }
}

std::optional<std::string> Params::text(const char* name) const {
  if (!req_.has_param(name)) return std::nullopt;
  return req_.param(name);
}

std::optional<double> Params::number(const char* name) const {
  auto t = text(name);
  if (!t) return std::nullopt;
  double v = 0;
  auto r = std::from_chars(t->data(), t->data() + t->size(), v);
  if (t->empty() || r.ec != std::errc() || r.ptr != t->data() + t->size() || !std::isfinite(v))
    throw bad(name, *t, "not a finite number");
  return v;
}

std::optional<bool> Params::boolean(const char* name) const {
  auto t = text(name);
  if (!t) return std::nullopt;
  auto b = parse_bool(*t);
  if (!b) throw bad(name, *t, "must be true or false (or on/off, 1/0)");
  return b;
}

std::optional<std::int64_t> Params::integer(const char* name, std::int64_t min, std::int64_t max) const {
  auto t = text(name);
  if (!t) return std::nullopt;
  std::int64_t v = 0;
  auto r = std::from_chars(t->data(), t->data() + t->size(), v);
  if (t->empty() || r.ec != std::errc() || r.ptr != t->data() + t->size()) throw bad(name, *t, "not an integer");
  if (v < min || v > max)
    throw bad(name, *t, "must be in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
  return v;
}

int Params::limit(int def, int max) const {
  auto v = integer("limit", 1, max);
  return v ? static_cast<int>(*v) : def;
}

Cursor Params::page_token(bool two_part) const {
  auto t = text("page_token");
  if (!t || t->empty()) return two_part ? Cursor{0, -1} : Cursor{0};
  auto c = parse_cursor(*t, two_part);
  if (!c) throw bad("page_token", *t, "not a token this endpoint returned as next_page_token");
  return *c;
}

std::optional<std::string> Params::status(const char* name) const {
  auto t = text(name);
  if (!t) return std::nullopt;
  std::string lower = *t;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (!parse_job_state(lower)) throw bad(name, *t, "must be queued, running, done, failed or cancelled");
  return lower;
}

bool Params::csv() const {
  auto t = text("format");
  if (!t || *t == "json") return false;
  if (*t == "csv") return true;
  throw bad("format", *t, "must be json or csv");
}

}  // namespace granlab::server::http
