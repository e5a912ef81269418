// Parsing of the CLI's value syntaxes, independent of CLI11 and gRPC:
//   numeric axes   "0.1:1.0:0.1" (a:b:step, b included within round-off),
//                  "0.1,0.5,0.9" (lists; items may themselves be ranges),
//                  "0.5" (one value)
//   rotation       on | off | both
//   cycles         N | until_stationary
//   scene keys     key=value (value parsed as JSON when it is JSON, else a string)
// Every error is a UsageError whose message starts with the option name and
// quotes the bad value, e.g. "--mu: '0.1:x' is not a range a:b:step".
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace granlab::cli {

// A mistake in how the command was called: exit code 2, nothing sent.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Largest number of values one axis may expand to (the server limits the
// whole sweep; this only stops an accidental 0:1:1e-9 from eating memory).
inline constexpr std::size_t kMaxAxisValues = 100000;

std::vector<double> parse_values(std::string_view option, std::string_view text);
std::vector<bool> parse_rotation(std::string_view option, std::string_view text);

struct Cycles {
  std::int64_t count = 0;         // > 0 for a fixed count
  bool until_stationary = false;  // or run until the limit cycle
  bool set() const { return count > 0 || until_stationary; }
};
Cycles parse_cycles(std::string_view option, std::string_view text);

// "key=value" -> (key, JSON value). Numbers, true/false, null, quoted strings,
// arrays and objects are JSON; anything else (restitution, on, until_stationary)
// is taken as a string.
std::pair<std::string, nlohmann::json> parse_set(std::string_view option, std::string_view text);

// A positive integer ID (job or sweep).
std::int64_t parse_id(std::string_view what, std::string_view text);
// "3,7,40": state indices of `option`, at least one; a UsageError names a bad item.
std::vector<long long> parse_index_list(const std::string& option, const std::string& text);

// Strict number parsing: the whole (trimmed) text, finite values only.
bool parse_double(std::string_view text, double& out);
bool parse_int64(std::string_view text, std::int64_t& out);

// "0.1, 0.2" -> "0.1, 0.2" without surrounding blanks.
std::string_view trim(std::string_view s);

// Shortest text that reads back as exactly v ("0.3", not "0.30000000000000004").
std::string format_double(double v);

}  // namespace granlab::cli
