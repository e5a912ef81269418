// Mohr–Coulomb envelope of a cycle's loading states (docs/physics.md, Fits).
//
// Each state (sigma_yy, sigma_xx), compression positive, is a Mohr circle
//   centre C = (sigma_yy + sigma_xx)/2,  radius R = |sigma_yy - sigma_xx|/2
// (the absolute value because the envelope |tau| = c + mu_M sigma is
// symmetric; for loading states sigma_yy >= sigma_xx and it is the usual
// (sigma_yy - sigma_xx)/2). The line |tau| = c + mu_M sigma, mu_M = tan phi_M,
// is tangent to the circle iff the distance from (C, 0) to it equals R:
//   R = (c + mu_M C) / sqrt(1 + mu_M^2) = c cos phi_M + C sin phi_M.
// The fit is ordinary least squares of R on C,  R = A + B C, so
//   phi_M = asin(B)  (requires |B| < 1),  mu_M = tan phi_M = B / sqrt(1 - B^2),
//   c = A / cos phi_M = A / sqrt(1 - B^2).
// Least squares on R (not on the tangency angle) because the stresses are the
// measured quantities and R is linear in them; the residual is in stress
// units. Standard errors of B and A are the usual OLS ones
// (s^2 = SSR / (n - p)), carried to mu_M, phi_M and c by first-order (delta
// method) propagation including the A–B covariance. They describe scatter
// about the line, i.e. they are correct when the circles' radii carry
// independent errors of equal variance and the centres are exact.
//
// Variant with c fixed at 0 (non-cohesive): R = B C through the origin,
// labelled by MohrFit::cohesion_fixed_zero.
//
// Units: c, the residual and the standard error of c are in the unit of the
// input stresses (Pa inside granlab; any unit works); mu_M is dimensionless;
// phi_M in radians.
#pragma once

#include <optional>
#include <span>

#include "common/status.h"

namespace granlab {

struct MohrState {
  double sigma_yy = 0;  // compression positive
  double sigma_xx = 0;
};

struct MohrCircle {
  double center = 0;  // C
  double radius = 0;  // R >= 0
};

MohrCircle mohr_circle(const MohrState& s);

struct MohrFit {
  bool cohesion_fixed_zero = false;  // true: the c = 0 variant, R = B C
  double mu = 0;        // mu_M = tan(phi_M)
  double phi = 0;       // phi_M, radians, in (-pi/2, pi/2)
  double cohesion = 0;  // c (exactly 0 in the c = 0 variant)
  double slope = 0;     // B = sin(phi_M)
  double intercept = 0; // A = c cos(phi_M)
  // Empty when the fit has no residual degree of freedom (2 points, or 1 for
  // c = 0): an exact fit says nothing about its uncertainty. cohesion_stderr
  // is always empty in the c = 0 variant.
  std::optional<double> mu_stderr, phi_stderr, cohesion_stderr;
  // 1 - SSR / sum (R - mean R)^2; empty when all R are equal (undefined). In
  // the c = 0 variant it can be negative, which says the line through the
  // origin fits worse than a constant.
  std::optional<double> r_squared;
  double residual_rms = 0;  // sqrt(SSR / n), stress units
  int n_points = 0;
  int dof = 0;              // n - number of fitted parameters
};

// Needs >= 2 states with distinct centres. Errors: InvalidArgument (too few
// states, non-finite stress), FailedPrecondition (all centres equal; |B| >= 1,
// i.e. no real friction angle).
Result<MohrFit> fit_mohr_coulomb(std::span<const MohrState> states);

// c = 0 variant. Needs >= 1 state with C != 0; same failure cases.
Result<MohrFit> fit_mohr_coulomb_no_cohesion(std::span<const MohrState> states);

}  // namespace granlab
