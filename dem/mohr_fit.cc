#include "dem/mohr_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace granlab {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

Status check_states(std::span<const MohrState> states, std::size_t min_n, const char* what) {
  if (states.size() < min_n) {
    return Status::InvalidArgument(std::string(what) + ": need at least " + std::to_string(min_n) +
                                   " loading states, got " + std::to_string(states.size()));
  }
  for (std::size_t i = 0; i < states.size(); ++i) {
    if (!std::isfinite(states[i].sigma_yy) || !std::isfinite(states[i].sigma_xx)) {
      return Status::InvalidArgument(std::string(what) + ": state " + std::to_string(i) +
                                     " has a non-finite stress (sigma_yy=" + std::to_string(states[i].sigma_yy) +
                                     ", sigma_xx=" + std::to_string(states[i].sigma_xx) + ")");
    }
  }
  return Status::Ok();
}

Status check_slope(double b, const char* what) {
  if (!(std::abs(b) < 1.0)) {
    return Status::FailedPrecondition(std::string(what) + ": fitted slope dR/dC = sin(phi_M) = " +
                                      std::to_string(b) + " has |B| >= 1, so there is no real friction angle");
  }
  return Status::Ok();
}

}  // namespace

MohrCircle mohr_circle(const MohrState& s) {
  return {0.5 * (s.sigma_yy + s.sigma_xx), 0.5 * std::abs(s.sigma_yy - s.sigma_xx)};
}

Result<MohrFit> fit_mohr_coulomb(std::span<const MohrState> states) {
  const char* what = "Mohr-Coulomb fit";
  if (auto s = check_states(states, 2, what); !s.ok()) return s;
  const std::size_t n = states.size();
  std::vector<double> c(n), r(n);
  double c_mean = 0.0, r_mean = 0.0, c_scale = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const MohrCircle m = mohr_circle(states[i]);
    c[i] = m.center;
    r[i] = m.radius;
    c_mean += m.center;
    r_mean += m.radius;
    c_scale = std::max(c_scale, std::abs(m.center));
  }
  c_mean /= static_cast<double>(n);
  r_mean /= static_cast<double>(n);
  // Centred sums: stresses of order GPa with differences of order MPa would
  // lose digits in the raw sum-of-squares form.
  double sxx = 0.0, sxy = 0.0, syy = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = c[i] - c_mean, dy = r[i] - r_mean;
    sxx += dx * dx;
    sxy += dx * dy;
    syy += dy * dy;
  }
  // Equal centres differ after centring only by rounding (~n eps |C|).
  const double tiny = 64.0 * kEps * c_scale;
  if (sxx <= static_cast<double>(n) * tiny * tiny) {
    return Status::FailedPrecondition(std::string(what) +
                                      ": all Mohr circle centres are equal, the slope is undetermined");
  }
  const double b = sxy / sxx;
  const double a = r_mean - b * c_mean;
  if (auto s = check_slope(b, what); !s.ok()) return s;

  double ssr = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = r[i] - (a + b * c[i]);
    ssr += e * e;
  }
  MohrFit f;
  f.cohesion_fixed_zero = false;
  f.n_points = static_cast<int>(n);
  f.dof = static_cast<int>(n) - 2;
  f.slope = b;
  f.intercept = a;
  const double cosphi = std::sqrt((1.0 - b) * (1.0 + b));  // accurate near |B| = 1
  f.phi = std::asin(b);
  f.mu = b / cosphi;
  f.cohesion = a / cosphi;
  f.residual_rms = std::sqrt(ssr / static_cast<double>(n));
  if (syy > 0.0) f.r_squared = 1.0 - ssr / syy;
  if (f.dof > 0) {
    const double s2 = ssr / f.dof;
    const double var_b = s2 / sxx;
    const double var_a = s2 * (1.0 / static_cast<double>(n) + c_mean * c_mean / sxx);
    const double cov_ab = -c_mean * s2 / sxx;
    const double cos3 = cosphi * cosphi * cosphi;
    const double dmu_db = 1.0 / cos3;
    const double dc_da = 1.0 / cosphi;
    const double dc_db = a * b / cos3;
    f.mu_stderr = std::sqrt(dmu_db * dmu_db * var_b);
    f.phi_stderr = std::sqrt(var_b) / cosphi;
    const double var_c = dc_da * dc_da * var_a + dc_db * dc_db * var_b + 2.0 * dc_da * dc_db * cov_ab;
    f.cohesion_stderr = std::sqrt(std::max(var_c, 0.0));
  }
  return f;
}

Result<MohrFit> fit_mohr_coulomb_no_cohesion(std::span<const MohrState> states) {
  const char* what = "Mohr-Coulomb fit (c = 0)";
  if (auto s = check_states(states, 1, what); !s.ok()) return s;
  const std::size_t n = states.size();
  double scc = 0.0, scr = 0.0, r_mean = 0.0;
  std::vector<double> c(n), r(n);
  for (std::size_t i = 0; i < n; ++i) {
    const MohrCircle m = mohr_circle(states[i]);
    c[i] = m.center;
    r[i] = m.radius;
    scc += m.center * m.center;
    scr += m.center * m.radius;
    r_mean += m.radius;
  }
  r_mean /= static_cast<double>(n);
  if (scc == 0.0) {
    return Status::FailedPrecondition(std::string(what) +
                                      ": all Mohr circle centres are 0, the slope is undetermined");
  }
  const double b = scr / scc;
  if (auto s = check_slope(b, what); !s.ok()) return s;
  double ssr = 0.0, sst = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = r[i] - b * c[i];
    ssr += e * e;
    sst += (r[i] - r_mean) * (r[i] - r_mean);
  }
  MohrFit f;
  f.cohesion_fixed_zero = true;
  f.n_points = static_cast<int>(n);
  f.dof = static_cast<int>(n) - 1;
  f.slope = b;
  f.intercept = 0.0;
  const double cosphi = std::sqrt((1.0 - b) * (1.0 + b));
  f.phi = std::asin(b);
  f.mu = b / cosphi;
  f.cohesion = 0.0;
  f.residual_rms = std::sqrt(ssr / static_cast<double>(n));
  if (sst > 0.0) f.r_squared = 1.0 - ssr / sst;
  if (f.dof > 0) {
    const double se_b = std::sqrt(ssr / f.dof / scc);
    f.mu_stderr = se_b / (cosphi * cosphi * cosphi);
    f.phi_stderr = se_b / cosphi;
  }
  return f;
}

}  // namespace granlab
