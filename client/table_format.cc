#include "client/table_format.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "client/args.h"

namespace granlab::cli {
namespace {

constexpr std::string_view kPlusMinus = " \u00b1 ";

bool is_plain_number(std::string_view s) {
  double d = 0;
  return parse_double(s, d);
}

// nan / inf as the server may print them.
bool is_nonfinite_word(std::string_view s) {
  s = trim(s);
  for (std::string_view w : {"nan", "-nan", "inf", "-inf", "NaN", "Inf", "-Inf", "infinity", "-infinity"})
    if (s == w) return true;
  return false;
}

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

// Column titles for people (text format only): the wire names stay in csv/json.
std::string display_name(const std::string& wire) {
  static const std::map<std::string, std::string> kNames = {
      {"polydispersity", "delta"},     {"angularity", "beta"},         {"mu_m", "mu_M"},
      {"cohesion_mpa", "c [MPa]"},      {"k_final_mpa", "K_final [MPa]"}, {"coordination", "Z"},
      {"entropy", "S"},                {"limit_cycle", "cycles to limit"}, {"sigma_yy_mpa", "sigma_yy [MPa]"},
      {"sigma_xx_mpa", "sigma_xx [MPa]"}, {"mu_m_c0", "mu_M (c=0)"},     {"k0_mpa", "K0 [MPa]"},
      {"a_mpa", "A [MPa]"},            {"sigma_xx_lw_mpa", "sigma_xx_lw [MPa]"},
      {"coordination_no_rattlers", "Z (no rattlers)"},
  };
  auto it = kNames.find(wire);
  return it == kNames.end() ? wire : it->second;
}

}  // namespace

Format parse_format(std::string_view option, std::string_view text) {
  if (text == "text" || text == "table") return Format::kText;
  if (text == "csv") return Format::kCsv;
  if (text == "json") return Format::kJson;
  throw UsageError(std::string(option) + ": '" + std::string(text) + "' is not one of text, csv, json");
}

std::size_t display_width(std::string_view s) {
  std::size_t n = 0;
  for (unsigned char c : s)
    if ((c & 0xC0) != 0x80) ++n;
  return n;
}

bool is_numeric_cell(std::string_view cell) {
  cell = trim(cell);
  if (cell.empty()) return false;
  if (is_plain_number(cell) || is_nonfinite_word(cell)) return true;
  if (auto p = cell.find(kPlusMinus); p != std::string_view::npos)
    return is_numeric_cell(cell.substr(0, p)) && is_numeric_cell(cell.substr(p + kPlusMinus.size()));
  if (auto p = cell.find('/'); p != std::string_view::npos)
    return is_plain_number(cell.substr(0, p)) && is_plain_number(cell.substr(p + 1));
  return false;
}

std::string format_text(const TextTable& t) {
  const std::size_t nc = t.columns.size();
  std::vector<std::size_t> width(nc, 0);
  std::vector<bool> right(nc, false);
  for (std::size_t c = 0; c < nc; ++c) {
    width[c] = display_width(t.columns[c]);
    bool numeric = true, any = false;
    for (const auto& r : t.rows) {
      if (c >= r.size()) continue;
      width[c] = std::max(width[c], display_width(r[c]));
      if (r[c].empty() || r[c] == "-") continue;
      any = true;
      if (numeric && !is_numeric_cell(r[c])) numeric = false;
    }
    right[c] = any && numeric;
  }
  auto pad = [](std::string& out, std::string_view cell, std::size_t w, bool r) {
    const std::size_t n = display_width(cell);
    const std::string fill(w > n ? w - n : 0, ' ');
    if (r) out += fill, out += cell;
    else out += cell, out += fill;
  };
  auto line = [&](const std::vector<std::string>& cells) {
    std::string out;
    for (std::size_t c = 0; c < nc; ++c) {
      if (c) out += "  ";
      pad(out, c < cells.size() ? std::string_view(cells[c]) : std::string_view(), width[c], right[c]);
    }
    while (!out.empty() && out.back() == ' ') out.pop_back();
    return out + "\n";
  };
  std::string out = line(t.columns);
  std::string rule;
  for (std::size_t c = 0; c < nc; ++c) rule += (c ? "  " : "") + std::string(width[c], '-');
  out += rule + "\n";
  for (const auto& r : t.rows) out += line(r);
  return out;
}

std::string format_csv(const TextTable& t) {
  std::string out;
  auto line = [&](const std::vector<std::string>& cells) {
    for (std::size_t c = 0; c < cells.size(); ++c) {
      if (c) out += ',';
      out += csv_field(cells[c]);
    }
    out += "\n";
  };
  line(t.columns);
  for (const auto& r : t.rows) line(r);
  return out;
}

nlohmann::json format_json(const TextTable& t) {
  nlohmann::json arr = nlohmann::json::array();
  for (const auto& r : t.rows) {
    nlohmann::json o = nlohmann::json::object();
    for (std::size_t c = 0; c < t.columns.size(); ++c) {
      const std::string cell = c < r.size() ? r[c] : std::string();
      std::int64_t i = 0;
      double d = 0;
      if (cell.empty() || is_nonfinite_word(cell)) o[t.columns[c]] = nullptr;
      else if (cell.find_first_of(".eE") == std::string::npos && parse_int64(cell, i)) o[t.columns[c]] = i;
      else if (parse_double(cell, d)) o[t.columns[c]] = d;
      else if (cell == "true" || cell == "false") o[t.columns[c]] = (cell == "true");
      else o[t.columns[c]] = cell;
    }
    arr.push_back(std::move(o));
  }
  return arr;
}

std::string render(const TextTable& t, Format f) {
  switch (f) {
    case Format::kText: return format_text(humanize(t));
    case Format::kCsv: return format_csv(t);
    case Format::kJson: return format_json(t).dump(2) + "\n";
  }
  return {};
}

std::string short_number(std::string_view cell, int significant) {
  const std::string_view t = trim(cell);
  std::int64_t i = 0;
  if (t.find_first_of(".eE") == std::string_view::npos && parse_int64(t, i)) return std::string(t);
  double d = 0;
  if (!parse_double(t, d)) return std::string(cell);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", significant, d);
  return buf;
}

std::string mean_pm_std(std::string_view mean, std::string_view std_dev) {
  double m = 0, s = 0;
  if (!parse_double(mean, m)) return std::string(mean);
  if (!parse_double(std_dev, s) || s < 0) return short_number(mean, 4);
  char bm[64], bs[64];
  if (s > 0) {
    // The std to 2 significant digits; the mean to the same decimal place.
    const int mag = static_cast<int>(std::floor(std::log10(s)));
    const int places = 1 - mag;
    if (places >= 0 && places <= 6 && std::fabs(m) < 1e7 && s < 1e7) {
      std::snprintf(bm, sizeof bm, "%.*f", places, m);
      std::snprintf(bs, sizeof bs, "%.*f", places, s);
    } else if (places < 0 && std::fabs(m) < 1e7 && s < 1e7) {
      const double unit = std::pow(10.0, -places);  // round to tens, hundreds, ...
      std::snprintf(bm, sizeof bm, "%.0f", std::round(m / unit) * unit);
      std::snprintf(bs, sizeof bs, "%.0f", std::round(s / unit) * unit);
    } else {
      std::snprintf(bm, sizeof bm, "%.4g", m);
      std::snprintf(bs, sizeof bs, "%.2g", s);
    }
  } else {
    std::snprintf(bm, sizeof bm, "%.4g", m);
    std::snprintf(bs, sizeof bs, "0");
  }
  std::string out = bm;
  if (out == "-0" || out.find_first_not_of("-0.") == std::string::npos) out.erase(0, out.front() == '-' ? 1 : 0);
  out += kPlusMinus;
  out += bs;
  return out;
}

TextTable humanize(const TextTable& t) {
  TextTable out;
  std::map<std::string, std::size_t> index;
  for (std::size_t c = 0; c < t.columns.size(); ++c) index[t.columns[c]] = c;

  // Each output column is a function of the input row.
  struct Col {
    std::string name;
    std::size_t a, b;  // b == npos: a single input column
    enum Kind { kCopy, kMeanStd, kRatio } kind;
  };
  constexpr std::size_t npos = std::string::npos;
  std::vector<Col> cols;
  std::vector<bool> used(t.columns.size(), false);
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    if (used[c]) continue;
    const std::string& name = t.columns[c];
    if (ends_with(name, "_mean")) {
      const std::string base = name.substr(0, name.size() - 5);
      if (auto it = index.find(base + "_std"); it != index.end() && !used[it->second]) {
        cols.push_back({base, c, it->second, Col::kMeanStd});
        used[c] = used[it->second] = true;
        continue;
      }
    }
    if (name == "jobs_done") {
      if (auto it = index.find("jobs_total"); it != index.end() && !used[it->second]) {
        cols.push_back({"jobs done/total", c, it->second, Col::kRatio});
        used[c] = used[it->second] = true;
        continue;
      }
    }
    cols.push_back({name, c, npos, Col::kCopy});
    used[c] = true;
  }
  // "jobs done/total" goes last, after the quantities.
  std::stable_partition(cols.begin(), cols.end(), [](const Col& c) { return c.kind != Col::kRatio; });
  for (const Col& c : cols) out.columns.push_back(c.kind == Col::kRatio ? c.name : display_name(c.name));
  for (const auto& r : t.rows) {
    std::vector<std::string> row;
    auto cell = [&](std::size_t i) { return i < r.size() ? r[i] : std::string(); };
    for (const Col& c : cols) {
      switch (c.kind) {
        case Col::kCopy: {
          std::string v = cell(c.a);
          if (c.name == "rotation" && (v == "true" || v == "false")) v = v == "true" ? "on" : "off";
          row.push_back(short_number(v, 6));
          break;
        }
        case Col::kRatio: row.push_back(cell(c.a) + "/" + cell(c.b)); break;
        case Col::kMeanStd: {
          const std::string m = cell(c.a), s = cell(c.b);
          if (m.empty()) row.push_back("-");
          else if (s.empty() || is_nonfinite_word(s)) row.push_back(short_number(m, 4));
          else row.push_back(mean_pm_std(m, s));
          break;
        }
      }
    }
    out.rows.push_back(std::move(row));
  }
  return out;
}

}  // namespace granlab::cli
