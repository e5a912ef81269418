// Antiderivative of the integrand's tangent (P is constant within a bin):
//   u(phi) = 2/3 (phi_max - phi),  du = -2/3 dphi,
//   integral tan(u(phi)) dphi = -3/2 integral tan u du = -3/2 (-ln|cos u|)
//                             = (3/2) ln cos(2/3 (phi_max - phi)),
// cos > 0 for phi in (phi_s, phi_max], phi_s = phi_max - 3 pi/4 = phi_m - pi/2.
// Check: d/dphi (3/2) ln cos u = (3/2)(-tan u)(-2/3) = tan u.
// With pi/2 - u = 2/3 (phi - phi_s): cos u = sin(2/3 (phi - phi_s)), so
//   F(phi) = (3/2) ln sin(2/3 (phi - phi_s)),
// whose argument is formed from the small difference phi - phi_s directly
// (the cos form would take the cosine of a number rounded near pi/2).
#include "dem/sliding_theory.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "dem/math_constants.h"

namespace granlab {

namespace {

constexpr double kHalfPi = kPi / 2.0;
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

Status check_probabilities(std::span<const double> p) {
  if (p.empty()) return Status::InvalidArgument("sliding theory: empty contact-angle probabilities");
  double sum = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (!std::isfinite(p[k]) || p[k] < 0.0) {
      return Status::InvalidArgument("sliding theory: probability " + std::to_string(k) + " is " + num(p[k]) +
                                     " (must be finite and >= 0)");
    }
    sum += p[k];
  }
  if (std::abs(sum - 1.0) > 1e-9) {
    return Status::InvalidArgument("sliding theory: probabilities sum to " + num(sum) +
                                   ", not 1 (pass normalised histogram probabilities)");
  }
  return Status::Ok();
}

// The integral for phi_min >= phi_s (inputs already validated). +inf when a
// populated bin reaches down to phi_s.
double integrate(const SlidingTheoryLimits& lim, std::span<const double> p, double phi_min) {
  const int n = static_cast<int>(p.size());
  const double w = kPi / n;
  double sum = 0.0;
  for (int k = 0; k < n; ++k) {
    const double pk = p[static_cast<std::size_t>(k)];
    if (pk == 0.0) continue;  // also keeps an empty bin at the pole out of the logs
    const double lo = -kHalfPi + k * w;
    const double hi = (k == n - 1) ? kHalfPi : -kHalfPi + (k + 1) * w;
    const double a = std::max(lo, phi_min);
    const double b = std::min(hi, lim.upper);
    if (!(a < b)) continue;
    const double da = a - lim.phi_singular;
    if (!(da > 0.0)) return kInf;
    const double sa = std::sin((2.0 / 3.0) * da);
    const double sb = std::sin((2.0 / 3.0) * (b - lim.phi_singular));
    if (!(sa > 0.0)) return kInf;
    sum += (pk / w) * 1.5 * (std::log(sb) - std::log(sa));
  }
  return sum;
}

}  // namespace

Result<SlidingTheoryLimits> sliding_theory_limits(double mu) {
  if (!std::isfinite(mu) || mu < 0.0) {
    return Status::InvalidArgument("sliding theory: friction coefficient mu must be finite and >= 0, got " +
                                   num(mu));
  }
  SlidingTheoryLimits l;
  l.phi_m = std::atan(mu);
  l.phi_max = l.phi_m + kPi / 4.0;
  l.phi_singular = l.phi_m - kHalfPi;
  l.upper = std::min(l.phi_max, kHalfPi);
  return l;
}

Result<double> sliding_theory(double mu, std::span<const double> probabilities, double phi_min) {
  auto lim = sliding_theory_limits(mu);
  if (!lim.ok()) return lim.status();
  if (auto s = check_probabilities(probabilities); !s.ok()) return s;
  if (!std::isfinite(phi_min)) return Status::InvalidArgument("sliding theory: phi_min is not finite");
  if (!(phi_min > lim->phi_singular)) {
    return Status::InvalidArgument("sliding theory: phi_min = " + num(phi_min) +
                                   " rad is not above phi_m - pi/2 = " + num(lim->phi_singular) +
                                   " rad, where tan(2/3 [phi_m - phi + pi/4]) has its pole");
  }
  if (phi_min > lim->upper) {
    return Status::InvalidArgument("sliding theory: phi_min = " + num(phi_min) +
                                   " rad is above the upper limit min(phi_m + pi/4, pi/2) = " +
                                   num(lim->upper) + " rad");
  }
  return integrate(*lim, probabilities, phi_min);
}

Result<PhiMinSolution> solve_phi_min(double mu, std::span<const double> probabilities, double mu_m_target) {
  auto lim = sliding_theory_limits(mu);
  if (!lim.ok()) return lim.status();
  if (auto s = check_probabilities(probabilities); !s.ok()) return s;
  if (!std::isfinite(mu_m_target)) return Status::InvalidArgument("sliding theory: target mu_M is not finite");

  PhiMinSolution sol;
  double lo = std::max(lim->phi_singular, -kHalfPi);
  double hi = lim->upper;
  sol.attainable_max = integrate(*lim, probabilities, lo);
  if (mu_m_target < 0.0) {
    sol.reason = "target mu_M = " + num(mu_m_target) + " is negative; the theory is >= 0 (0 at phi_min = " +
                 num(hi) + " rad)";
    return sol;
  }
  if (mu_m_target == 0.0) {
    sol.found = true;
    sol.phi_min = hi;
    return sol;
  }
  if (mu_m_target > sol.attainable_max) {
    sol.reason = "target mu_M = " + num(mu_m_target) + " exceeds the largest value the theory reaches, " +
                 num(sol.attainable_max) + " (as phi_min -> phi_m - pi/2 = " + num(lim->phi_singular) +
                 " rad), for this contact-angle distribution";
    return sol;
  }
  // Invariant: theory(lo) >= target > theory(hi) (theory(upper) = 0).
  double f_lo = sol.attainable_max, f_hi = 0.0;
  while (hi - lo > 2.0 * std::numeric_limits<double>::epsilon() && sol.iterations < 200) {
    ++sol.iterations;
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    const double f = integrate(*lim, probabilities, mid);
    if (f >= mu_m_target) {
      lo = mid;
      f_lo = f;
    } else {
      hi = mid;
      f_hi = f;
    }
  }
  // lo never left the pole: every probe fell short, so the root is within
  // the last bracket (< 2 eps) above phi_s.
  const bool lo_valid = lo > lim->phi_singular;
  if (!lo_valid) {
    sol.reason = "target mu_M = " + num(mu_m_target) + " needs phi_min within rounding of the pole at " +
                 num(lim->phi_singular) + " rad";
    return sol;
  }
  sol.found = true;
  sol.phi_min = (lo_valid && std::abs(f_lo - mu_m_target) <= std::abs(mu_m_target - f_hi)) ? lo : hi;
  return sol;
}

}  // namespace granlab
