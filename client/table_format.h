// Rendering of tables (GetTable answers, `list`, `show`) as aligned text,
// CSV (RFC 4180 quoting) or JSON. Cells arrive as strings; numbers are
// recognised for alignment (text) and typing (JSON).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/csv_field.h"

namespace granlab::cli {

struct TextTable {
  std::vector<std::string> columns;
  std::vector<std::vector<std::string>> rows;
};

enum class Format { kText, kCsv, kJson };
// "text" | "csv" | "json"; throws UsageError naming `option` otherwise.
Format parse_format(std::string_view option, std::string_view text);

// Is the cell a number (possibly "a ± b" or "3/5")? Used to right-align.
bool is_numeric_cell(std::string_view cell);

// Columns aligned, a rule under the header, numeric columns right-aligned.
// Widths count UTF-8 code points (so "±" is one column).
std::string format_text(const TextTable& t);
// RFC 4180: fields with , " CR LF or surrounding blanks are quoted, " doubled; CRLF-free (\n line ends).
std::string format_csv(const TextTable& t);
using granlab::csv_field;  // common/csv_field.h
// Array of objects {column: value}; numeric cells become numbers, empty / nan / inf become null.
nlohmann::json format_json(const TextTable& t);
std::string render(const TextTable& t, Format f);

// For people: "<x>_mean" + "<x>_std" columns become one "<x>" column
// "mean ± std" (4 significant digits), "jobs_done" + "jobs_total" become
// "jobs done/total" (last), other float cells are shortened to 6 significant
// digits, wire names get readable titles (polydispersity -> delta,
// k_final_mpa -> K_final [MPa], ...) and rotation true/false reads on/off.
// Used for the text format only; csv and json keep every name and digit.
TextTable humanize(const TextTable& t);
std::string short_number(std::string_view cell, int significant);
// "0.236 ± 0.019": the std to 2 significant digits, the mean to the same
// decimal place (9112, 1020 -> "9100 ± 1000").
std::string mean_pm_std(std::string_view mean, std::string_view std_dev);

// Display width of a UTF-8 string (code points).
std::size_t display_width(std::string_view s);

}  // namespace granlab::cli
