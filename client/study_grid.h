// The accuracy study's grid: a tightly converged reference scene
// and, per numerical axis, values that each change one or a few scene keys
// away from it ("one setting at a time"). The grid is data (JSON), so a lab can
// run its own; default_grid() is the documented one of docs/accuracy.md.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace granlab::cli {

struct StudyAxis {
  std::string name;                   // "dt_safety", "relaxation", ...
  std::vector<nlohmann::json> values;  // each an object of scene-key overrides on the reference
};

struct StudyGrid {
  nlohmann::json reference = nlohmann::json::object();  // scene keys of the reference (others: defaults)
  std::vector<StudyAxis> axes;
  // Phase 2, at the chosen settings: seeds 1..seeds (seed-to-seed spread, and
  // the "number of seeds" rows) and the box sizes (finite-size deviation and
  // the cost-versus-grain-count scaling used for the projection).
  int seeds = 3;
  std::vector<std::pair<double, double>> boxes;  // (width_rmax, height_rmax)
};

// One run of the study: the reference, one axis value, or a phase-2 run.
struct StudySetting {
  std::string axis;           // "reference", an axis name, "chosen", "seed", "box"
  std::string label;          // "dt_safety=0.1", "relax_criterion=force_ratio relax_tol=0.001"
  nlohmann::json scene;       // complete scene JSON (reference + overrides)
  nlohmann::json overrides = nlohmann::json::object();  // the keys changed from the reference
};

// The documented grid: 20 x 40 Rmax, delta 0.5, mu 0.3, rotating disks, 2 cycles.
StudyGrid default_grid();

// A grid file {"reference": {...}, "axes": {"NAME": [{overrides}, ...], ...},
// "seeds": N, "boxes": [[W, H], ...]}; an axis value may also be a bare value,
// meaning {NAME: value}. Errors name `source` and the field.
StudyGrid grid_from_json(const nlohmann::json& j, std::string_view source);
nlohmann::json grid_to_json(const StudyGrid& g);

// "--axis KEY=V1,V2,...": one axis over one scene key. Values are JSON
// (numbers, true/false) or bare words (strings). Throws UsageError.
StudyAxis parse_axis_option(std::string_view text);

// "dt_safety=0.1 relax_tol=0.001": overrides in key order, numbers in %g.
std::string label_of(const nlohmann::json& overrides);

// Keys of `overrides` on top of `base` (shallow).
nlohmann::json with_overrides(const nlohmann::json& base, const nlohmann::json& overrides);

// Phase 1: the reference first, then every axis value in order, skipping
// values that leave the reference unchanged (they would be the reference
// again). Each scene is validated with the core's Scene rules; an error
// names the axis and the scene field.
std::vector<StudySetting> one_at_a_time(const StudyGrid& g);

// Phase 2 around `chosen` (a complete scene): "chosen" itself (seed of the
// reference), seeds 2..g.seeds, and one run per box of g.boxes.
std::vector<StudySetting> phase_two(const StudyGrid& g, const nlohmann::json& chosen);

}  // namespace granlab::cli
