// The accuracy study's outputs: one row per setting (cost, deviation of each
// quantity from the reference, verdict against the tolerances), rendered as
// an aligned table or CSV, and one error-versus-cost plot per quantity with
// the Pareto front, the tolerance and the seed-to-seed spread marked.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "client/study_metrics.h"
#include "client/table_format.h"
#include "common/status.h"

namespace granlab::cli {

struct StudyRow {
  std::string axis;   // reference, an axis name, chosen, seeds, box, spread
  std::string label;  // the changed keys
  RunMetrics m;       // for "seeds" rows: the mean over the seeds in m.q
  double core_s = kNaN;  // what the row costs (seeds rows: all its runs)
  Values dev{kNaN, kNaN, kNaN, kNaN, kNaN, kNaN};  // relative deviation from the reference (spread row: the spread)
  std::string verdict;   // "within", "OUT: K_final", "" (not judged: reference, spread, failed)
};

// Axes whose rows are numerical settings, i.e. compete on the Pareto plots
// (not the reference itself, seeds, boxes or the spread row).
bool is_numerical_axis(const std::string& axis);

// "within" or "OUT: μ_M, K_final, imbalance" (what is beyond tolerance).
std::string verdict_of(const Values& dev, const Tolerances& t, double max_imbalance = kNaN);

// human: deviations in % (2 significant digits), costs shortened, absolute
// values left out; otherwise every column and digit (CSV).
TextTable study_table(const std::vector<StudyRow>& rows, bool human);

// DIR/error_vs_cost_<quantity>.{png,svg,gp} for each quantity. `spread` is
// the seed-to-seed relative spread (NaN: not drawn).
// `floor` is the numerical noise floor (NaN: not drawn).
Status write_plots(const std::vector<StudyRow>& rows, const Tolerances& tol, const Values& spread, const Values& floor,
                   const std::filesystem::path& dir);

}  // namespace granlab::cli
