#include "server/http/csv.h"

#include <charconv>

#include "common/csv_field.h"

namespace granlab::server::http {
namespace {

std::string cell_text(const Json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_float()) {
    // Shortest round-trip form, as the store's GetTable cells (and so
    // `granlab table --format csv`): 0 rather than JSON's 0.0.
    char buf[32];
    auto r = std::to_chars(buf, buf + sizeof buf, v.get<double>());
    return std::string(buf, r.ptr);
  }
  return v.dump();  // integers, booleans, objects
}

}  // namespace

std::string csv_line(const std::vector<std::string>& cells) {
  std::string out;
  for (size_t i = 0; i < cells.size(); ++i) {
    if (i) out += ',';
    out += csv_field(cells[i]);
  }
  return out + "\n";
}

std::string csv_row(const std::vector<std::string>& columns, const Json& row) {
  std::vector<std::string> cells;
  cells.reserve(columns.size());
  for (const auto& c : columns) cells.push_back(row.contains(c) ? cell_text(row[c]) : "");
  return csv_line(cells);
}

}  // namespace granlab::server::http
