// The study's sliding-plane theory of the macroscopic friction
// (docs/physics.md, Theory; study's Eq. 9):
//   <mu_M>(phi_min) = integral_{phi_min}^{phi_max} P(phi)
//                         tan(2/3 [phi_m - phi + pi/4]) dphi,
//   tan phi_m = mu,  phi_max = phi_m + pi/4,
// with P the measured contact-angle density over [-pi/2, pi/2) (angle from
// the vertical, the convention of entropy.h), and the inverse problem: the
// phi_min at which the theory equals the simulated mu_M.
//
// P is given as histogram probabilities P_k over N equal bins of
// [-pi/2, pi/2) (bin k = [-pi/2 + k w, -pi/2 + (k+1) w), w = pi/N), i.e. the
// piecewise-constant density P_k / w. The integral is evaluated exactly, bin
// by bin, from the antiderivative (derivation in sliding_theory.cc)
//   F(phi) = (3/2) ln sin(2/3 (phi - phi_s)),  phi_s = phi_m - pi/2,
// which equals (3/2) ln cos(2/3 [phi_max - phi]) and is written with sin so
// that it stays accurate next to phi_s.
//
// Limits. The tangent's argument 2/3 (phi_max - phi) is 0 at phi_max and
// reaches pi/2 at phi = phi_s = phi_m - pi/2, where the integrand has a pole
// (the integral diverges logarithmically if P > 0 there; below phi_s the
// formula has no meaning). So phi_min must satisfy phi_s < phi_min <= phi_max.
// The upper limit is clipped to the histogram's domain: min(phi_max, pi/2)
// (phi_max > pi/2 when mu > 1); phi_s >= -pi/2 for mu >= 0, so the lower
// limit never needs clipping. On (phi_s, upper] the theory is continuous and
// non-increasing in phi_min (P >= 0 and tan > 0 there), from its supremum at
// phi_min -> phi_s (+inf when the bin just above phi_s is populated) down to
// 0 at phi_min = upper.
//
// Angles in radians; mu and the theory value are dimensionless.
#pragma once

#include <span>
#include <string>

#include "common/status.h"

namespace granlab {

struct SlidingTheoryLimits {
  double phi_m = 0;         // atan(mu)
  double phi_max = 0;       // phi_m + pi/4 (unclipped)
  double phi_singular = 0;  // phi_s = phi_m - pi/2: the pole; phi_min must exceed it
  double upper = 0;         // min(phi_max, pi/2): the integral's upper limit
};

// mu finite and >= 0, else InvalidArgument.
Result<SlidingTheoryLimits> sliding_theory_limits(double mu);

// <mu_M> for a given phi_min. Errors (InvalidArgument): mu < 0 or not finite;
// probabilities empty, negative, non-finite or not summing to 1 within 1e-9;
// phi_min not finite, <= phi_s, or > upper.
Result<double> sliding_theory(double mu, std::span<const double> probabilities, double phi_min);

struct PhiMinSolution {
  bool found = false;
  double phi_min = 0;          // valid when found
  std::string reason;          // why not, when !found
  double attainable_max = 0;   // sup over phi_min of the theory (+inf if unbounded)
  int iterations = 0;
};

// The phi_min with sliding_theory(mu, P, phi_min) = mu_m_target, by
// bisection on the bracket (phi_s, upper]: the theory is monotone there and
// evaluated exactly, so bisection cannot miss the root and converges to
// rounding (bracket width < 2 eps). Where P vanishes the theory is flat and
// the root is an interval; the answer is then its upper end (the largest
// phi_min with theory >= target), so it is deterministic. A target outside
// [0, attainable_max] — or one needing phi_min within rounding of phi_s — is
// found = false with a reason, not an error; bad inputs are errors as for
// sliding_theory, plus a non-finite target.
Result<PhiMinSolution> solve_phi_min(double mu, std::span<const double> probabilities, double mu_m_target);

}  // namespace granlab
