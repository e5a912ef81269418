#include "client/study_metrics.h"

#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "client/args.h"

namespace granlab::cli {

using nlohmann::json;

namespace {

double num(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : kNaN;
}

}  // namespace

RunMetrics metrics_from_jsonl(std::string_view text) {
  RunMetrics m;
  json last_cycle, job;
  std::size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    auto nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    const std::string_view line = trim(text.substr(pos, nl - pos));
    pos = nl + 1;
    ++line_no;
    if (line.empty()) continue;
    json j = json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object()) {
      m.error = "line " + std::to_string(line_no) + " is not a JSON object";
      return m;
    }
    const std::string type = j.value("type", "");
    if (type == "state") {
      ++m.states;
      if (!j.value("converged", true)) ++m.unconverged;
      m.sample_grains = j.value("grains", m.sample_grains);
      const double sy = num(j, "sigma_yy_mpa"), top = num(j, "sigma_yy_top_mpa"), bot = num(j, "sigma_yy_bottom_mpa");
      if (sy > 10 && std::isfinite(top) && std::isfinite(bot)) {
        const double imb = std::fabs(top - bot) / sy;
        if (!(m.max_imbalance >= imb)) m.max_imbalance = imb;
      }
    } else if (type == "cycle") {
      last_cycle = std::move(j);
    } else if (type == "job") {
      job = std::move(j);
    }
  }
  if (job.is_null()) {
    m.error = "no job line (the run did not finish)";
    return m;
  }
  if (last_cycle.is_null()) {
    m.error = "no cycle line";
    return m;
  }
  m.steps = job.value("steps", std::int64_t{0});
  m.wall_s = num(job, "wall_s");
  m.cycles = last_cycle.value("cycle", 0);
  m.q = {num(last_cycle, "mu_m"),     num(last_cycle, "k_final_mpa"), num(last_cycle, "alpha"),
         num(last_cycle, "coordination"), num(last_cycle, "porosity"),  num(last_cycle, "entropy")};
  if (std::isnan(m.q[kMuM])) m.error = "cycle " + std::to_string(m.cycles) + " has no Mohr fit (mu_m)";
  else if (std::isnan(m.q[kKFinal])) m.error = "cycle " + std::to_string(m.cycles) + " has no k_final_mpa";
  m.ok = m.error.empty();
  return m;
}

Values relative_deviation(const Values& x, const Values& ref) {
  Values d;
  for (int i = 0; i < kQuantities; ++i)
    d[i] = std::isfinite(x[i]) && std::isfinite(ref[i]) && ref[i] != 0 ? std::fabs(x[i] - ref[i]) / std::fabs(ref[i])
                                                                         : kNaN;
  return d;
}

Values mean_of(const std::vector<Values>& runs) {
  Values m;
  for (int i = 0; i < kQuantities; ++i) {
    double s = 0;
    int n = 0;
    for (const Values& r : runs)
      if (std::isfinite(r[i])) s += r[i], ++n;
    m[i] = n > 0 ? s / n : kNaN;
  }
  return m;
}

Values relative_spread(const std::vector<Values>& runs) {
  const Values mean = mean_of(runs);
  Values out;
  for (int i = 0; i < kQuantities; ++i) {
    double ss = 0;
    int n = 0;
    for (const Values& r : runs)
      if (std::isfinite(r[i])) ss += (r[i] - mean[i]) * (r[i] - mean[i]), ++n;
    out[i] = n >= 2 && mean[i] != 0 ? std::sqrt(ss / (n - 1)) / std::fabs(mean[i]) : kNaN;
  }
  return out;
}

Tolerances parse_tolerances(std::string_view text, Tolerances base) {
  std::size_t pos = 0;
  while (pos <= text.size()) {
    auto comma = text.find(',', pos);
    if (comma == std::string_view::npos) comma = text.size();
    const std::string_view item = trim(text.substr(pos, comma - pos));
    pos = comma + 1;
    if (item.empty()) {
      if (comma == text.size()) break;
      continue;
    }
    const auto eq = item.find('=');
    if (eq == std::string_view::npos) throw UsageError("--tol: '" + std::string(item) + "' is not QUANTITY=FRACTION");
    const std::string key(trim(item.substr(0, eq)));
    const std::string_view val = trim(item.substr(eq + 1));
    int idx = -1;
    for (int i = 0; i < kQuantities; ++i)
      if (key == kQuantityKeys[i]) idx = i;
    if (idx < 0 && key != "imbalance")
      throw UsageError("--tol: unknown quantity '" + key + "' (mu_m, k_final, alpha, z, porosity, entropy, imbalance)");
    double v = 0;
    if (val == "inf" || val == "off") v = std::numeric_limits<double>::infinity();
    else if (!parse_double(val, v) || !(v > 0))
      throw UsageError("--tol " + key + ": '" + std::string(val) + "' must be a positive fraction (0.02 = 2%) or inf");
    (idx < 0 ? base.imbalance : base.tol[idx]) = v;
    if (comma == text.size()) break;
  }
  return base;
}

std::string describe(const Tolerances& t) {
  std::string out;
  for (int i = 0; i < kQuantities; ++i) {
    if (!std::isfinite(t.tol[i])) continue;
    char b[48];
    std::snprintf(b, sizeof b, "%s %g%%", kQuantityTitles[i], t.tol[i] * 100);
    out += (out.empty() ? "" : ", ") + std::string(b);
  }
  if (std::isfinite(t.imbalance)) {
    char b[48];
    std::snprintf(b, sizeof b, "piston imbalance %g%%", t.imbalance * 100);
    out += (out.empty() ? "" : ", ") + std::string(b);
  }
  return out.empty() ? "(none)" : out;
}

bool balanced(double max_imbalance, const Tolerances& t) {
  return !std::isfinite(t.imbalance) || std::isnan(max_imbalance) || max_imbalance <= t.imbalance;
}

bool within(const Values& deviation, const Tolerances& t) {
  for (int i = 0; i < kQuantities; ++i) {
    if (!std::isfinite(t.tol[i])) continue;
    if (!(deviation[i] <= t.tol[i])) return false;  // NaN fails
  }
  return true;
}

}  // namespace granlab::cli
