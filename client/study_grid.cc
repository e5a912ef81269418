#include "client/study_grid.h"

#include <cmath>
#include <cstdio>

#include "client/args.h"
#include "dem/scene.h"

namespace granlab::cli {

using nlohmann::json;

namespace {

std::string value_text(const json& v) {
  if (v.is_number_float()) {
    // %g keeps labels short and reads "10" for 10.0 (format_double would say 1e+01).
    char b[32];
    std::snprintf(b, sizeof b, "%.6g", v.get<double>());
    return b;
  }
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

void check_scene(const json& scene, const std::string& where) {
  auto sc = Scene::from_json(scene);
  if (!sc.ok()) throw UsageError(where + ": " + sc.status().message());
}

}  // namespace

StudyGrid default_grid() {
  StudyGrid g;
  // Small enough that the whole study runs on a 2-core machine in well under
  // an hour, large enough to have a sample between the 10-Rmax pistons
  // (20 Rmax tall, ~220 grains). Tight numerics: half the dt safety factor
  // and half the strain step of the old defaults, and a force-ratio tolerance
  // of 1e-5. A kinetic/elastic ratio is not used for the reference because
  // it has a floor: at the first loading state it stalls near 3e-7 (creeping
  // contacts keep a little kinetic energy), so 1e-7 or 1e-8 never converge,
  // while the force ratio keeps falling. Its slowest state took 57,000
  // steps; the cap of 1e6 only stops a setting that does not relax at all.
  g.reference = {{"mu", 0.3},
                 {"polydispersity", 0.5},
                 {"angularity", 0.0},
                 {"rotation", true},
                 {"cycles", 2},
                 {"width_rmax", 20.0},
                 {"height_rmax", 40.0},
                 {"seed", 1},
                 {"damping", "cundall"},
                 {"cundall_alpha", 0.7},
                 {"dt_safety", 0.025},
                 {"relax_criterion", "force_ratio"},
                 {"relax_tol", 1e-5},
                 {"strain_step", 0.00125},
                 {"relax_max_steps", 1000000},
                 // The reference is damped dynamics, the conventional
                 // quasi-static DEM, so FIRE (the default) is judged against it.
                 {"relaxation", "damped"},
                 {"relax_check_every", 200}};
  // "tighter": one value beyond the reference on each convergence axis. They
  // are never chosen (they cost more); their deviations from the reference
  // measure the numerical noise floor — how far a result moves when the
  // numerics change at all, even towards convergence, because any change
  // perturbs the grains' trajectories (a small box is chaotic like a change
  // of seed, only less). A deviation below that floor cannot be blamed on
  // the setting, so the verdicts use max(tolerance, floor).
  g.axes = {
      {"tighter", {{{"dt_safety", 0.0125}}, {{"relax_tol", 1e-6}}, {{"strain_step", 0.000625}}}},
      {"dt_safety", {{{"dt_safety", 0.05}}, {{"dt_safety", 0.1}}, {{"dt_safety", 0.2}}}},
      {"relaxation",
       {{{"relax_tol", 1e-4}},
        {{"relax_tol", 1e-3}},
        {{"relax_tol", 1e-2}},
        {{"relax_criterion", "kinetic_ratio"}, {"relax_tol", 1e-6}},
        {{"relax_criterion", "kinetic_ratio"}, {"relax_tol", 1e-5}}}},
      {"strain_step", {{{"strain_step", 0.0025}}, {{"strain_step", 0.005}}}},
      {"damping",
       {{{"cundall_alpha", 0.3}},
        {{"cundall_alpha", 0.9}},
        {{"damping", "viscous"}, {"viscous_coeff", 0.05}},
        {{"damping", "viscous"}, {"viscous_coeff", 0.5}},
        {{"damping", "restitution"}, {"restitution", 0.3}}}},
      {"loading",
       {{{"loading", "continuous"}, {"inertial_number", 1e-3}},
        {{"loading", "continuous"}, {"inertial_number", 1e-4}}}},
      // Quasi-static accelerators (docs/accuracy.md, Relaxation methods):
      // FIRE instead of damped dynamics, a finer or coarser check of the
      // criterion, dt sized from the overlaps present.
      {"accelerators",
       {{{"relaxation", "fire"}, {"relax_check_every", 50}},
        {{"relaxation", "fire"}, {"relax_check_every", 50}, {"fire_dt_max", 0.05}},
        {{"relaxation", "fire"}, {"relax_check_every", 50}, {"fire_dt_max", 0.3}},
        {{"relax_check_every", 50}},
        {{"relax_check_every", 1000}},
        {{"dt_adapt", true}}}},
  };
  g.seeds = 3;
  g.boxes = {{28.0, 56.0}, {40.0, 80.0}};
  return g;
}

StudyGrid grid_from_json(const json& j, std::string_view source) {
  const std::string src(source);
  if (!j.is_object()) throw UsageError(src + ": a grid must be a JSON object");
  StudyGrid g;
  g.axes.clear();
  g.boxes.clear();
  for (const auto& [k, v] : j.items()) {
    if (k == "reference") {
      if (!v.is_object()) throw UsageError(src + ": reference: must be an object of scene keys");
      g.reference = v;
    } else if (k == "axes") {
      if (!v.is_object()) throw UsageError(src + ": axes: must be an object {name: [values]}");
      for (const auto& [name, vals] : v.items()) {
        if (!vals.is_array() || vals.empty())
          throw UsageError(src + ": axes." + name + ": must be a non-empty array");
        StudyAxis a{name, {}};
        for (const json& x : vals) a.values.push_back(x.is_object() ? x : json{{name, x}});
        g.axes.push_back(std::move(a));
      }
    } else if (k == "seeds") {
      if (!v.is_number_integer() || v.get<int>() < 1 || v.get<int>() > 100)
        throw UsageError(src + ": seeds: must be an integer in [1, 100]");
      g.seeds = v.get<int>();
    } else if (k == "boxes") {
      if (!v.is_array()) throw UsageError(src + ": boxes: must be an array of [width_rmax, height_rmax]");
      for (const json& b : v) {
        if (!b.is_array() || b.size() != 2 || !b[0].is_number() || !b[1].is_number())
          throw UsageError(src + ": boxes: each entry must be [width_rmax, height_rmax], got " + b.dump());
        g.boxes.emplace_back(b[0].get<double>(), b[1].get<double>());
      }
    } else {
      throw UsageError(src + ": unknown field '" + k + "' (reference, axes, seeds, boxes)");
    }
  }
  return g;
}

json grid_to_json(const StudyGrid& g) {
  json axes = json::object();
  for (const StudyAxis& a : g.axes) axes[a.name] = a.values;
  json boxes = json::array();
  for (const auto& [w, h] : g.boxes) boxes.push_back({w, h});
  return {{"reference", g.reference}, {"axes", axes}, {"seeds", g.seeds}, {"boxes", boxes}};
}

StudyAxis parse_axis_option(std::string_view text) {
  const auto eq = text.find('=');
  if (eq == std::string_view::npos || eq == 0 || eq + 1 >= text.size())
    throw UsageError("--axis: '" + std::string(text) + "' is not KEY=V1,V2,...");
  const std::string key(trim(text.substr(0, eq)));
  StudyAxis a{key, {}};
  std::string_view rest = text.substr(eq + 1);
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    const std::string_view item = trim(rest.substr(0, comma));
    if (item.empty()) throw UsageError("--axis " + key + ": empty value in '" + std::string(text) + "'");
    a.values.push_back(json{{key, parse_set("--axis", key + "=" + std::string(item)).second}});
    if (comma == std::string_view::npos) break;
    rest = rest.substr(comma + 1);
  }
  return a;
}

std::string label_of(const json& overrides) {
  std::string out;
  for (const auto& [k, v] : overrides.items()) out += (out.empty() ? "" : " ") + k + "=" + value_text(v);
  return out.empty() ? "(none)" : out;
}

json with_overrides(const json& base, const json& overrides) {
  json out = base;
  for (const auto& [k, v] : overrides.items()) out[k] = v;
  return out;
}

std::vector<StudySetting> one_at_a_time(const StudyGrid& g) {
  check_scene(g.reference, "study reference scene");
  const std::string ref_hash = Scene::from_json(g.reference)->hash();
  std::vector<StudySetting> out;
  out.push_back({"reference", "reference", g.reference, json::object()});
  for (const StudyAxis& a : g.axes) {
    for (const json& ov : a.values) {
      if (!ov.is_object() || ov.empty()) throw UsageError("study axis '" + a.name + "': a value must set some key");
      const json scene = with_overrides(g.reference, ov);
      check_scene(scene, "study axis '" + a.name + "' value " + label_of(ov));
      if (Scene::from_json(scene)->hash() == ref_hash) continue;  // the reference again
      out.push_back({a.name, label_of(ov), scene, ov});
    }
  }
  return out;
}

std::vector<StudySetting> phase_two(const StudyGrid& g, const json& chosen) {
  check_scene(chosen, "study chosen settings");
  std::vector<StudySetting> out;
  json ov = json::object();
  for (const auto& [k, v] : chosen.items())
    if (!g.reference.contains(k) || g.reference[k] != v) ov[k] = v;
  out.push_back({"chosen", label_of(ov), chosen, ov});
  const std::int64_t seed0 = chosen.value("seed", std::int64_t{1});
  for (int s = 1; s < g.seeds; ++s) {
    const json o = {{"seed", seed0 + s}};
    out.push_back({"seed", label_of(o), with_overrides(chosen, o), o});
  }
  for (const auto& [w, h] : g.boxes) {
    const json o = {{"width_rmax", w}, {"height_rmax", h}};
    const json scene = with_overrides(chosen, o);
    check_scene(scene, "study box " + label_of(o));
    out.push_back({"box", label_of(o), scene, o});
  }
  return out;
}

}  // namespace granlab::cli
