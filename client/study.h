// `granlab study accuracy`: what accuracy costs in time (docs/accuracy.md).
//
// Phase 1 runs the grid one setting at a time around the reference
// (study_grid.h). From it each axis's cheapest value whose deviations stay
// within the tolerances is chosen (the reference's own value when none is),
// and the chosen values are combined. Phase 2 runs that combination — seeds
// 1..S for the seed-to-seed spread, and the box sizes for the finite-size
// deviation and the cost-versus-grain-count law of the projection — so the
// combination is verified, not assumed. The runner (this machine or the
// server) is a parameter, so the logic is the same for both.
#pragma once

#include <functional>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/study_grid.h"
#include "client/study_metrics.h"
#include "client/study_projection.h"
#include "client/study_report.h"

namespace granlab::cli {

struct StudyOptions {
  bool local = false;
  int jobs = 0;                        // --local: processes at once (0 = cores)
  std::string out_dir = "study-accuracy";
  std::string grid_file;               // replaces the default grid
  std::vector<std::string> sets;       // KEY=VALUE on the reference scene
  std::vector<std::string> axes;       // KEY=V1,V2: replace the grid's axes
  int seeds = 0;                       // 0: the grid's
  std::string boxes;                   // "28x56,40x80", "none", "" (the grid's)
  std::string tol;                     // "mu_m=0.02,k_final=0.02,..."
  std::vector<std::string> chosen;     // KEY=VALUE: use these instead of the automatic choice
  bool no_reuse = false;
  bool dry_run = false;                // print the grid (as a --grid file) and the runs; run nothing
  std::string worker;                  // --local: granlab-worker path
  double max_run_s = 1800;             // --local: stop a run after this long (a setting that barely relaxes)
};

using StudyRunner = std::function<std::vector<RunMetrics>(const std::vector<StudySetting>&)>;

// The grid after --grid, --set, --axis, --seeds, --boxes. Throws UsageError.
StudyGrid build_grid(const StudyOptions& o);

// Per axis (not "tighter"), the cheapest (core-seconds) of {the reference, each value that
// ran ok, had every state static and stayed within `tol`}; returns the
// overrides of the chosen values combined, and one line per axis in `why`.
nlohmann::json choose_overrides(const std::vector<StudySetting>& settings, const std::vector<RunMetrics>& metrics,
                                const Tolerances& tol, std::vector<std::string>* why);

// Per quantity, the largest deviation among the settings of axis "tighter"
// (NaN when there are none): the numerical noise floor.
Values numerical_floor(const std::vector<StudySetting>& settings, const std::vector<RunMetrics>& metrics);
// Each judged tolerance raised to the floor where the floor is larger.
Tolerances effective_tolerances(const Tolerances& stated, const Values& floor);

struct StudyResult {
  std::vector<StudyRow> rows;
  nlohmann::json chosen = nlohmann::json::object();  // overrides on the reference
  Values spread{kNaN, kNaN, kNaN, kNaN, kNaN, kNaN};
  PowerLaw per_cycle;                 // chosen settings: core-s per cycle vs sample grains
  Projection at_chosen, at_reference;
  std::vector<std::string> why;
};

// Rows of phase 1 and phase 2 with deviations and verdicts, the spread and
// the projection. `phase2_metrics` belongs to `phase2` (study_grid phase_two).
StudyResult assemble(const StudyGrid& g, const std::vector<StudySetting>& phase1, const std::vector<RunMetrics>& m1,
                     const std::vector<StudySetting>& phase2, const std::vector<RunMetrics>& m2,
                     const nlohmann::json& chosen, const Tolerances& tol, std::vector<std::string> why);

// Runs the study, prints the table and the choice, writes DIR/study.{txt,csv,json}
// and the plots. Returns the exit code.
int run_study(const StudyOptions& o, const StudyRunner& runner, std::ostream& out, std::ostream& err);

}  // namespace granlab::cli
