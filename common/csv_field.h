// One CSV cell as the CLI's `--format csv` and the dashboard's CSV downloads
// write it (RFC 4180): quoted when it holds a comma, a quote or a line break,
// or starts or ends with a blank (which readers would otherwise trim), with
// quotes doubled.
#pragma once

#include <string>
#include <string_view>

namespace granlab {

inline std::string csv_field(std::string_view cell) {
  const bool quote = cell.find_first_of(",\"\r\n") != std::string_view::npos ||
                     (!cell.empty() && (cell.front() == ' ' || cell.back() == ' '));
  if (!quote) return std::string(cell);
  std::string out = "\"";
  for (char ch : cell) {
    if (ch == '"') out += '"';
    out += ch;
  }
  return out + "\"";
}

}  // namespace granlab
