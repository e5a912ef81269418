#include "client/args.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <sstream>

namespace granlab::cli {
namespace {

std::string quoted(std::string_view s) {
  std::string out(1, '\'');
  out += s;
  out += '\'';
  return out;
}

std::string err(std::string_view option, std::string_view msg) { return std::string(option) + ": " + std::string(msg); }

// Decimal places written in a plain decimal number ("0.05" -> 2, "3" -> 0);
// -1 for exponent notation, where the written precision is not obvious.
int decimals(std::string_view t) {
  t = trim(t);
  if (t.find_first_of("eE") != std::string_view::npos) return -1;
  const auto dot = t.find('.');
  return dot == std::string_view::npos ? 0 : static_cast<int>(t.size() - dot - 1);
}

// Round v to `places` decimal places (or to 15 significant digits when the
// precision is unknown), so a range step of 0.1 yields the doubles nearest to
// 0.3, 0.7, ... - the same values a user would type in a list, hence the same
// scene hashes.
double round_to(double v, int places) {
  char buf[64];
  if (places >= 0 && places <= 17)
    std::snprintf(buf, sizeof buf, "%.*f", places, v);
  else
    std::snprintf(buf, sizeof buf, "%.15g", v);
  return std::strtod(buf, nullptr);
}

void parse_range(std::string_view option, std::string_view item, std::vector<double>& out) {
  const auto c1 = item.find(':');
  const auto c2 = item.find(':', c1 + 1);
  const std::string bad = err(option, quoted(item) + " is not a range a:b:step (e.g. 0.1:1.0:0.1)");
  if (c2 == std::string_view::npos || item.find(':', c2 + 1) != std::string_view::npos) throw UsageError(bad);
  const std::string_view ta = item.substr(0, c1), tb = item.substr(c1 + 1, c2 - c1 - 1), ts = item.substr(c2 + 1);
  double a = 0, b = 0, step = 0;
  if (!parse_double(ta, a) || !parse_double(tb, b) || !parse_double(ts, step)) throw UsageError(bad);
  if (step == 0) throw UsageError(err(option, "range " + quoted(item) + " has step 0"));
  const double span = (b - a) / step;
  const double tol = 1e-9;  // relative round-off allowed when deciding whether b is reached
  if (span < -tol) {
    throw UsageError(err(option, "range " + quoted(item) + " is empty: going from " + std::string(trim(ta)) +
                                     " by " + std::string(trim(ts)) + " never reaches " + std::string(trim(tb))));
  }
  const double n_real = std::floor(span + tol * std::max(1.0, std::fabs(span))) + 1.0;
  if (!(n_real <= static_cast<double>(kMaxAxisValues)))
    throw UsageError(err(option, "range " + quoted(item) + " gives more than " + std::to_string(kMaxAxisValues) +
                                     " values"));
  const auto n = static_cast<std::size_t>(n_real);
  int places = std::max({decimals(ta), decimals(tb), decimals(ts)});
  if (decimals(ta) < 0 || decimals(tb) < 0 || decimals(ts) < 0) places = -1;
  for (std::size_t i = 0; i < n; ++i) {
    double v = i == 0 ? a : round_to(a + static_cast<double>(i) * step, places);
    // The last value lands on b when b is reached within round-off.
    if (i + 1 == n && std::fabs(v - b) <= tol * std::max(std::fabs(step), std::fabs(b))) v = b;
    out.push_back(v);
  }
}

}  // namespace

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool parse_double(std::string_view text, double& out) {
  text = trim(text);
  if (text.empty()) return false;
  if (text.front() == '+') text.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || p != text.data() + text.size() || !std::isfinite(v)) return false;
  out = v;
  return true;
}

bool parse_int64(std::string_view text, std::int64_t& out) {
  text = trim(text);
  if (text.empty()) return false;
  if (text.front() == '+') text.remove_prefix(1);
  std::int64_t v = 0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || p != text.data() + text.size()) return false;
  out = v;
  return true;
}

std::string format_double(double v) {
  char buf[64];
  for (int prec = 1; prec <= 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

std::vector<double> parse_values(std::string_view option, std::string_view text) {
  std::vector<double> out;
  if (trim(text).empty()) throw UsageError(err(option, "needs a value, a list a,b,c or a range a:b:step"));
  std::size_t start = 0;
  while (start <= text.size()) {
    const auto comma = text.find(',', start);
    const std::string_view item = trim(text.substr(start, comma == std::string_view::npos ? text.npos : comma - start));
    if (item.empty()) throw UsageError(err(option, quoted(text) + " has an empty list item"));
    if (item.find(':') != std::string_view::npos) {
      parse_range(option, item, out);
    } else {
      double v = 0;
      if (!parse_double(item, v))
        throw UsageError(err(option, quoted(item) + " is not a number (expected a value, a list a,b,c or a range a:b:step)"));
      out.push_back(v);
    }
    if (out.size() > kMaxAxisValues)
      throw UsageError(err(option, "more than " + std::to_string(kMaxAxisValues) + " values"));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  std::set<double> seen;
  for (double v : out)
    if (!seen.insert(v).second)
      throw UsageError(err(option, "value " + format_double(v) + " is given twice in " + quoted(text)));
  return out;
}

std::vector<bool> parse_rotation(std::string_view option, std::string_view text) {
  const std::string_view t = trim(text);
  if (t == "on" || t == "true" || t == "yes") return {true};
  if (t == "off" || t == "false" || t == "no") return {false};
  if (t == "both") return {false, true};
  throw UsageError(err(option, quoted(text) + " is not one of on, off, both"));
}

Cycles parse_cycles(std::string_view option, std::string_view text) {
  const std::string_view t = trim(text);
  Cycles c;
  if (t == "until_stationary") {
    c.until_stationary = true;
    return c;
  }
  std::int64_t n = 0;
  if (!parse_int64(t, n) || n < 1)
    throw UsageError(err(option, quoted(text) + " is not a positive number of cycles or 'until_stationary'"));
  c.count = n;
  return c;
}

std::pair<std::string, nlohmann::json> parse_set(std::string_view option, std::string_view text) {
  const auto eq = text.find('=');
  if (eq == std::string_view::npos)
    throw UsageError(err(option, quoted(text) + " is not key=value (e.g. --set width_rmax=8)"));
  const std::string key(trim(text.substr(0, eq)));
  const std::string_view value = trim(text.substr(eq + 1));
  if (key.empty()) throw UsageError(err(option, quoted(text) + " has no key before '='"));
  for (char ch : key)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_'))
      throw UsageError(err(option, "key '" + key + "' is not a scene key name (letters, digits, _)"));
  if (value.empty()) throw UsageError(err(option, quoted(text) + " has no value after '='"));
  nlohmann::json v = nlohmann::json::parse(value.begin(), value.end(), nullptr, /*allow_exceptions=*/false);
  if (v.is_discarded()) v = std::string(value);
  if (v.is_number_float() && !std::isfinite(v.get<double>()))
    throw UsageError(err(option, quoted(text) + ": value is not finite"));
  return {key, v};
}

std::int64_t parse_id(std::string_view what, std::string_view text) {
  std::int64_t id = 0;
  if (!parse_int64(text, id) || id < 1)
    throw UsageError(std::string(what) + ": '" + std::string(text) + "' is not an ID (a positive integer)");
  return id;
}

// Comma-separated state indices (0, 1, 2, ...) of an option such as --states.
std::vector<long long> parse_index_list(const std::string& option, const std::string& text) {
  std::vector<long long> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    long long v = -1;
    try {
      v = std::stoll(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || v < 0) throw UsageError(option + ": '" + item + "' is not a state index (0, 1, 2, ...)");
    out.push_back(v);
  }
  if (out.empty()) throw UsageError(option + ": give at least one state index");
  return out;
}

}  // namespace granlab::cli
