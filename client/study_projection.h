// Projection of the full programme's cost from the study's measurements:
// a power law cost-per-cycle ∝ N^b fitted to the box-size runs (N = grains
// between the pistons), scaled to the programme's grain count, times cycles
// and jobs, with two documented per-job factors the small study cannot
// measure itself: clumps cost `clump_cost_factor` per body (β > 0; from
// granlab-bench), and the time step shrinks with the smallest grain, so the
// steps of a relaxation scale as (1 − δ_study)/(1 − δ) at a fixed grain count.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace granlab::cli {

struct PowerLaw {
  double prefactor = 0, exponent = 0;  // y = prefactor * x^exponent
  int points = 0;
  double at(double x) const;
};

// Least squares of log y on log x over the points with x, y > 0. With one
// point the exponent is 1 (cost linear in N) and says so via points == 1.
PowerLaw fit_power_law(const std::vector<std::pair<double, double>>& xy);

struct Programme {
  double grains = 10900;         // all grains of the box, pistons included
  double sample_fraction = 0.9;  // 10-Rmax pistons in a 200-Rmax box
  int cycles = 15;
  int mu_values = 10;
  std::vector<double> deltas = {0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7};
  std::vector<double> betas = {0, 0.25, 0.62, 0.9};
  int seeds = 3;
  double clump_cost_factor = 3.3;  // time per body-step of a 3-disk clump vs a disk (docs/benchmarks.md)
  int cores = 64;
};

struct Projection {
  double sample_grains = 0;
  double core_s_per_cycle = 0;   // one disk job at the study's δ
  double jobs = 0;
  double core_hours = 0;
  double wall_hours = 0;         // core_hours / cores, or the longest job if that is longer
  double longest_job_hours = 0;  // δ = max, β > 0
};

// `per_cycle` maps sample grains to core-seconds per cycle at the study's
// polydispersity `study_delta`.
Projection project(const Programme& p, const PowerLaw& per_cycle, double study_delta);

std::string describe(const Programme& p);

}  // namespace granlab::cli
