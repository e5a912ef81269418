#include "client/study.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "client/args.h"
#include "client/status_map.h"
#include "client/sweep_input.h"
#include "client/table_format.h"
#include "dem/scene.h"

namespace granlab::cli {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::vector<std::pair<double, double>> parse_boxes(const std::string& text) {
  std::vector<std::pair<double, double>> out;
  if (text == "none") return out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    auto comma = text.find(',', pos);
    if (comma == std::string::npos) comma = text.size();
    const std::string item(trim(std::string_view(text).substr(pos, comma - pos)));
    const auto x = item.find('x');
    double w = 0, h = 0;
    if (x == std::string::npos || !parse_double(item.substr(0, x), w) || !parse_double(item.substr(x + 1), h))
      throw UsageError("--boxes: '" + item + "' is not WIDTHxHEIGHT in Rmax (e.g. 28x56)");
    out.emplace_back(w, h);
    pos = comma + 1;
  }
  return out;
}

}  // namespace

StudyGrid build_grid(const StudyOptions& o) {
  StudyGrid g = o.grid_file.empty() ? default_grid() : grid_from_json(read_json_file("--grid", o.grid_file), o.grid_file);
  for (const std::string& s : o.sets) {
    auto [k, v] = parse_set("--set", s);
    g.reference[k] = v;
  }
  if (!o.axes.empty()) {
    g.axes.clear();
    for (const std::string& a : o.axes) g.axes.push_back(parse_axis_option(a));
  }
  if (o.seeds < 0 || o.seeds > 100) throw UsageError("--seeds: " + std::to_string(o.seeds) + " must be in [1, 100]");
  if (o.seeds > 0) g.seeds = o.seeds;
  if (!o.boxes.empty()) g.boxes = parse_boxes(o.boxes);
  return g;
}

json choose_overrides(const std::vector<StudySetting>& settings, const std::vector<RunMetrics>& metrics,
                      const Tolerances& tol, std::vector<std::string>* why) {
  double ref_cost = kNaN;
  Values ref_q{};
  for (std::size_t i = 0; i < settings.size(); ++i)
    if (settings[i].axis == "reference") ref_cost = metrics[i].core_s, ref_q = metrics[i].q;
  std::vector<std::string> axes;
  for (const StudySetting& s : settings)
    if (is_numerical_axis(s.axis) && s.axis != "tighter" && std::find(axes.begin(), axes.end(), s.axis) == axes.end())
      axes.push_back(s.axis);
  json chosen = json::object();
  for (const std::string& a : axes) {
    double best = ref_cost;
    int best_i = -1;
    for (std::size_t i = 0; i < settings.size(); ++i) {
      if (settings[i].axis != a) continue;
      const RunMetrics& m = metrics[i];
      // A stepwise state that is not static hit the relaxation cap: not an
      // acceptable default. Continuous loading never stops to relax, so its
      // states are "not static" by design and are judged on the deviations.
      const bool continuous = settings[i].scene.value("loading", std::string("stepwise")) == "continuous";
      if (!m.ok || (m.unconverged > 0 && !continuous) || !within(relative_deviation(m.q, ref_q), tol) ||
          !balanced(m.max_imbalance, tol))
        continue;
      if (!(m.core_s < best)) continue;
      best = m.core_s;
      best_i = static_cast<int>(i);
    }
    if (best_i < 0) {
      if (why) why->push_back(a + ": the reference's value (no cheaper value within tolerance)");
      continue;
    }
    for (const auto& [k, v] : settings[best_i].overrides.items()) chosen[k] = v;
    if (why)
      why->push_back(a + ": " + settings[best_i].label + " (" + fmt("%.1f", best) + " vs " + fmt("%.1f", ref_cost) +
                     " core-s for the reference)");
  }
  return chosen;
}

Values numerical_floor(const std::vector<StudySetting>& settings, const std::vector<RunMetrics>& metrics) {
  Values ref_q{kNaN, kNaN, kNaN, kNaN, kNaN, kNaN};
  for (std::size_t i = 0; i < settings.size(); ++i)
    if (settings[i].axis == "reference") ref_q = metrics[i].q;
  Values floor{kNaN, kNaN, kNaN, kNaN, kNaN, kNaN};
  for (std::size_t i = 0; i < settings.size(); ++i) {
    if (settings[i].axis != "tighter" || !metrics[i].ok) continue;
    const Values d = relative_deviation(metrics[i].q, ref_q);
    for (int q = 0; q < kQuantities; ++q)
      if (std::isfinite(d[q]) && !(floor[q] >= d[q])) floor[q] = d[q];
  }
  return floor;
}

Tolerances effective_tolerances(const Tolerances& stated, const Values& floor) {
  Tolerances t = stated;
  for (int q = 0; q < kQuantities; ++q)
    if (std::isfinite(t.tol[q]) && std::isfinite(floor[q])) t.tol[q] = std::max(t.tol[q], floor[q]);
  return t;
}

namespace {

// Per box size (W, H): (sample grains, core-s per cycle) of each run.
using BoxCosts = std::map<std::pair<double, double>, std::vector<std::pair<double, double>>>;

// "seeds=n": the expected statistical error of an n-seed mean, the spread
// over all S seeds divided by √n, at n times the cost of one run. It is
// what more seeds buy; a deviation of one run from the reference smaller
// than this is noise.
void add_seed_rows(StudyResult& r, const std::vector<Values>& seed_q, const std::vector<double>& seed_cost,
                   const Tolerances& tol) {
  if (seed_q.size() >= 2) {
    double mean_cost = 0;
    for (double c : seed_cost) mean_cost += c;
    mean_cost /= seed_cost.size();
    for (std::size_t n = 1; n <= seed_q.size(); ++n) {
      StudyRow row;
      row.axis = "seeds";
      row.label = "n=" + std::to_string(n) + " (spread/√n)";
      row.m.ok = true;
      row.core_s = mean_cost * n;
      for (int q = 0; q < kQuantities; ++q) row.dev[q] = r.spread[q] / std::sqrt(static_cast<double>(n));
      row.verdict = verdict_of(row.dev, tol);
      r.rows.push_back(row);
    }
    StudyRow sp;
    sp.axis = "spread";
    sp.label = "seeds 1.." + std::to_string(seed_q.size()) + " at chosen (std/mean)";
    sp.dev = r.spread;
    sp.m.ok = true;
    r.rows.push_back(sp);
  }
}

// The cost law per cycle fitted over the box sizes (mean grains and core-s
// per cycle of each box), projected to the programme at the chosen settings
// and, scaled from the reference run, at the reference.
void project_costs(StudyResult& r, const BoxCosts& by_box, const StudyGrid& g, const RunMetrics* ref) {
  std::vector<std::pair<double, double>> scaling;  // (sample grains, core-s per cycle)
  for (const auto& [box, pts] : by_box) {
    double n = 0, c = 0;
    for (const auto& [pn, pc] : pts) n += pn, c += pc;
    scaling.emplace_back(n / pts.size(), c / pts.size());
  }
  r.per_cycle = fit_power_law(scaling);
  Programme p;
  const double delta = g.reference.value("polydispersity", 0.5);
  r.at_chosen = project(p, r.per_cycle, delta);
  if (ref && ref->ok && ref->cycles > 0 && ref->sample_grains > 0) {
    PowerLaw ref_law = r.per_cycle;
    ref_law.prefactor = (ref->core_s / ref->cycles) / std::pow(static_cast<double>(ref->sample_grains), ref_law.exponent);
    r.at_reference = project(p, ref_law, delta);
  }
}

}  // namespace

StudyResult assemble(const StudyGrid& g, const std::vector<StudySetting>& phase1, const std::vector<RunMetrics>& m1,
                     const std::vector<StudySetting>& phase2, const std::vector<RunMetrics>& m2, const json& chosen,
                     const Tolerances& tol, std::vector<std::string> why) {
  StudyResult r;
  r.chosen = chosen;
  r.why = std::move(why);
  Values ref_q{kNaN, kNaN, kNaN, kNaN, kNaN, kNaN};
  const RunMetrics* ref = nullptr;
  for (std::size_t i = 0; i < phase1.size(); ++i)
    if (phase1[i].axis == "reference") ref = &m1[i], ref_q = m1[i].q;
  auto row_for = [&](const StudySetting& s, const RunMetrics& m) {
    StudyRow row{s.axis, s.label, m, m.core_s, relative_deviation(m.q, ref_q), ""};
    if (s.axis != "reference" && m.ok) row.verdict = verdict_of(row.dev, tol, m.max_imbalance);
    if (m.ok && m.unconverged > 0 && s.axis != "reference" &&
        s.scene.value("loading", std::string("stepwise")) != "continuous")
      row.verdict += " (states not static)";
    return row;
  };
  for (std::size_t i = 0; i < phase1.size(); ++i) r.rows.push_back(row_for(phase1[i], m1[i]));

  // Phase 2: the chosen run(s) over seeds, and the boxes.
  std::vector<Values> seed_q;
  std::vector<double> seed_cost;
  // Per box size (W, H): mean sample grains and mean core-s per cycle. Seeds
  // of one box differ a little in grain count; fitting them as separate
  // points would turn cost noise into a nonsense exponent.
  BoxCosts by_box;
  for (std::size_t i = 0; i < phase2.size(); ++i) {
    const StudySetting& s = phase2[i];
    const RunMetrics& m = m2[i];
    if (s.axis == "chosen" || s.axis == "seed") {
      if (m.ok) seed_q.push_back(m.q), seed_cost.push_back(m.core_s);
    }
    if (m.ok && m.cycles > 0) {
      double n = static_cast<double>(m.sample_grains);
      if (n <= 0) {
        // A server run has no grain count in its rows: the scene's estimate
        // of the grains between the pistons.
        const auto sc = Scene::from_json(s.scene);
        if (sc.ok()) n = sc->estimated_grains() * (1.0 - 2.0 * sc->piston_rmax / sc->height_rmax);
      }
      by_box[{s.scene.value("width_rmax", 100.0), s.scene.value("height_rmax", 200.0)}].emplace_back(
          n, m.core_s / m.cycles);
    }
    if (s.axis != "seed") r.rows.push_back(row_for(s, m));
  }
  r.spread = relative_spread(seed_q);
  add_seed_rows(r, seed_q, seed_cost, tol);

  project_costs(r, by_box, g, ref);
  return r;
}

namespace {

std::string verdict_of_chosen(const StudyResult& r) {
  for (const StudyRow& row : r.rows)
    if (row.axis == "chosen") return row.m.ok ? row.verdict : "failed: " + row.m.error;
  return std::string("not run");
}

// The text under the table: tolerances and floor, the choice and its
// verdict, the cost law and the programme's projected cost.
std::string study_summary(const StudyResult& r, const Tolerances& tol, const Values& floor, const Tolerances& eff,
                          const json& chosen_ov, const std::string& chosen_verdict) {
  std::string summary;
  summary += "Tolerances (relative deviation from the reference): " + describe(tol) + "\n";
  {
    std::string f;
    for (int q = 0; q < kQuantities; ++q)
      if (std::isfinite(floor[q])) f += (f.empty() ? "" : ", ") + std::string(kQuantityTitles[q]) + " " + fmt("%.2g%%", floor[q] * 100);
    summary += "Numerical noise floor (largest deviation of the 'tighter' settings): " + (f.empty() ? "(none)" : f) + "\n";
    summary += "Verdicts use max(tolerance, floor): " + describe(eff) + "\n";
  }
  summary += "Chosen (cheapest within those, per axis):\n";
  for (const std::string& w : r.why) summary += "  " + w + "\n";
  summary += "Chosen combination: " + label_of(chosen_ov) + " -> " + chosen_verdict + "\n";
  Programme prog;
  summary += "Cost per cycle at the chosen settings: " + fmt("%.3g", r.per_cycle.prefactor) + " * N^" +
             fmt("%.2f", r.per_cycle.exponent) + " core-s (N = grains between the pistons; fitted to " +
             std::to_string(r.per_cycle.points) + " box sizes" +
             (r.per_cycle.points < 2 ? ", so the exponent is assumed 1: a lower bound" : "") + ")\n";
  summary += "Projection, " + describe(prog) + " (" + fmt("%.0f", r.at_chosen.jobs) + " jobs):\n";
  auto proj_line = [&](const char* what, const Projection& p) {
    return std::string("  ") + what + ": " + fmt("%.3g", p.core_s_per_cycle) + " core-s per cycle at " +
           fmt("%.0f", p.sample_grains) + " grains; " + fmt("%.3g", p.core_hours) + " core-hours; on " +
           std::to_string(prog.cores) + " cores " + fmt("%.3g", p.wall_hours) + " h wall (longest job " +
           fmt("%.3g", p.longest_job_hours) + " h)\n";
  };
  summary += proj_line("chosen   ", r.at_chosen);
  if (r.at_reference.core_hours > 0) {
    summary += proj_line("reference", r.at_reference);
    summary += "  (the reference is scaled with the chosen settings' exponent: a lower bound, since relaxations\n"
               "   to a tight tolerance lengthen with the box)\n";
  }
  return summary;
}

json projection_json(const Projection& p) {
  return json{{"sample_grains", p.sample_grains}, {"core_s_per_cycle", p.core_s_per_cycle}, {"jobs", p.jobs},
              {"core_hours", p.core_hours}, {"wall_hours", p.wall_hours}, {"longest_job_hours", p.longest_job_hours}};
}

json study_json(const StudyGrid& g, const StudyResult& r, const Tolerances& tol, const Tolerances& eff,
                const json& chosen_ov, const std::string& chosen_verdict) {
  return json{{"grid", grid_to_json(g)},
              {"tolerances", describe(tol)},
              {"effective_tolerances", describe(eff)},
              {"chosen", chosen_ov},
              {"chosen_verdict", chosen_verdict},
              {"cost_law",
               {{"prefactor", r.per_cycle.prefactor}, {"exponent", r.per_cycle.exponent}, {"points", r.per_cycle.points}}},
              {"projection_chosen", projection_json(r.at_chosen)},
              {"projection_reference", projection_json(r.at_reference)}};
}

}  // namespace

int run_study(const StudyOptions& o, const StudyRunner& runner, std::ostream& out, std::ostream& err) {
  const StudyGrid g = build_grid(o);
  const Tolerances tol = o.tol.empty() ? Tolerances{} : parse_tolerances(o.tol);
  const std::vector<StudySetting> phase1 = one_at_a_time(g);
  json given_chosen = json::object();
  for (const std::string& s : o.chosen) {
    auto [k, v] = parse_set("--chosen", s);
    given_chosen[k] = v;
  }
  if (o.dry_run) {
    out << grid_to_json(g).dump(2) << "\n";
    err << "study: phase 1 has " << phase1.size() << " runs; phase 2 " << g.seeds << " seeds and " << g.boxes.size()
        << " boxes at the chosen settings\n";
    for (const StudySetting& s : phase1) err << "  " << s.axis << "  " << s.label << "\n";
    return kExitOk;
  }
  err << "study: tolerances " << describe(tol) << " (raised to the numerical noise floor where it is larger)\nstudy: phase 1, " << phase1.size()
      << " runs (one setting at a time around the reference)\n";
  const std::vector<RunMetrics> m1 = runner(phase1);
  if (!m1.at(0).ok) {
    err << "study: the reference run failed: " << m1[0].error << "\n";
    return kExitServerError;
  }
  const Values floor = numerical_floor(phase1, m1);
  const Tolerances eff = effective_tolerances(tol, floor);
  std::vector<std::string> why;
  json chosen_ov = given_chosen;
  if (given_chosen.empty()) {
    chosen_ov = choose_overrides(phase1, m1, eff, &why);
  } else {
    why.push_back("given with --chosen: " + label_of(given_chosen));
  }
  const json chosen_scene = with_overrides(g.reference, chosen_ov);
  const std::vector<StudySetting> phase2 = phase_two(g, chosen_scene);
  err << "study: chosen " << label_of(chosen_ov) << "\nstudy: phase 2, " << phase2.size()
      << " runs (the chosen settings: seeds and box sizes)\n";
  const std::vector<RunMetrics> m2 = runner(phase2);
  const StudyResult r = assemble(g, phase1, m1, phase2, m2, chosen_ov, eff, why);

  const fs::path dir(o.out_dir);
  fs::create_directories(dir);
  const TextTable human = study_table(r.rows, true);
  const std::string text = format_text(human);
  const std::string chosen_verdict = verdict_of_chosen(r);
  const std::string summary = study_summary(r, tol, floor, eff, chosen_ov, chosen_verdict);
  out << text << "\n" << summary;
  std::ofstream(dir / "study.txt") << text << "\n" << summary;
  std::ofstream(dir / "study.csv") << format_csv(study_table(r.rows, false));
  std::ofstream(dir / "study.json") << study_json(g, r, tol, eff, chosen_ov, chosen_verdict).dump(2) << "\n";
  const Status st = write_plots(r.rows, tol, r.spread, floor, dir);
  if (!st.ok()) {
    err << "study: plots: " << st.message() << "\n";
    return kExitServerError;
  }
  err << "study: wrote " << (dir / "study.txt").string() << ", study.csv, study.json and error_vs_cost_*.png/svg\n";
  return kExitOk;
}

}  // namespace granlab::cli
