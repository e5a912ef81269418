#include "client/study_projection.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace granlab::cli {

double PowerLaw::at(double x) const { return prefactor * std::pow(x, exponent); }

PowerLaw fit_power_law(const std::vector<std::pair<double, double>>& xy) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (const auto& [x, y] : xy) {
    if (!(x > 0 && y > 0 && std::isfinite(x) && std::isfinite(y))) continue;
    const double lx = std::log(x), ly = std::log(y);
    sx += lx, sy += ly, sxx += lx * lx, sxy += lx * ly, ++n;
  }
  PowerLaw p;
  p.points = n;
  if (n == 0) return p;
  const double den = n * sxx - sx * sx;
  if (n == 1 || std::fabs(den) < 1e-12 * (1 + sxx)) {
    // One box size cannot give an exponent: assume linear (a lower bound,
    // since relaxations lengthen with the box).
    p.exponent = 1.0;
    p.prefactor = std::exp(sy / n - sx / n);
    return p;
  }
  p.exponent = (n * sxy - sx * sy) / den;
  p.prefactor = std::exp((sy - p.exponent * sx) / n);
  return p;
}

Projection project(const Programme& p, const PowerLaw& per_cycle, double study_delta) {
  Projection r;
  r.sample_grains = p.grains * p.sample_fraction;
  r.core_s_per_cycle = per_cycle.at(r.sample_grains);
  double weight = 0, worst = 0;
  for (double d : p.deltas) {
    const double fd = (1.0 - study_delta) / (1.0 - d);
    for (double b : p.betas) {
      const double fb = b > 0 ? p.clump_cost_factor : 1.0;
      weight += fd * fb;
      worst = std::max(worst, fd * fb);
    }
  }
  const double per_job_s = r.core_s_per_cycle * p.cycles;
  r.jobs = static_cast<double>(p.mu_values) * p.deltas.size() * p.betas.size() * p.seeds;
  r.core_hours = per_job_s * weight * p.mu_values * p.seeds / 3600.0;
  r.longest_job_hours = per_job_s * worst / 3600.0;
  r.wall_hours = std::max(r.core_hours / p.cores, r.longest_job_hours);
  return r;
}

std::string describe(const Programme& p) {
  char b[256];
  std::snprintf(b, sizeof b, "%.0f grains (%.0f%% between the pistons), %d cycles, %d mu x %zu delta x %zu beta x %d seeds",
                p.grains, p.sample_fraction * 100, p.cycles, p.mu_values, p.deltas.size(), p.betas.size(), p.seeds);
  return b;
}

}  // namespace granlab::cli
