// Sweep pictures: a quantity of the jobs' summary cycles (the limit cycle, or
// the last) against mu or delta, mean ± standard deviation over seeds, one
// series per combination of the other parameters; for mu_M against mu also the
// sliding-plane theory (Eq. 9, docs/physics.md, Theory) with phi_min fitted to
// the series' jobs.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/gnuplot.h"
#include "client/plot_rows.h"

namespace granlab::plot {

// One finished job of a sweep, as the pictures need it.
struct SweepJob {
  double mu = 0, delta = 0, beta = 0;
  bool rotation = false;
  long long seed = 0;
  double mu_m = 0, k_final_mpa = 0, coordination = 0, porosity = 0;  // NaN when the fit failed
  // At the summary cycle's final loading state; NaN in rows of older workers.
  double a_c = NAN, a_n = NAN, a_t = NAN, q_over_p_sff = NAN;
  std::vector<double> angle_probs;  // of the summary cycle's final loading state
};

// From a job's canonical scene JSON and its rows; an error names what is
// missing (a job without cycles has nothing to show yet).
Result<SweepJob> sweep_job(const nlohmann::json& scene, const JobRows& rows);

enum class SweepQuantity { kMuM, kBulk, kCoordination, kPorosity, kAC, kAN, kAT, kSff };
enum class SweepAxis { kMu, kDelta };

struct SweepPlot {
  SweepQuantity y = SweepQuantity::kMuM;
  SweepAxis x = SweepAxis::kMu;
  bool theory = false;             // mu_M against mu only
  bool angularity_first = false;   // series named by beta first (the per-angularity picture)
  bool anisotropies = false;       // y: a_c, a_n, a_t and the stress-force-fabric estimate together
};

// The phi_min (radians) that minimises the squared misfit between the
// theory and the jobs' mu_M, each job with its own mu and P; NaN when no
// phi_min is valid for every job.
double fit_phi_min(const std::vector<SweepJob>& jobs);

Result<Figure> sweep_figure(const std::vector<SweepJob>& jobs, const SweepPlot& p);

}  // namespace granlab::plot
