// Bulk modulus of a cycle's loading branch (docs/physics.md, Fits).
//
// Curve (study's Eq. 6), one value per pair of successive loading states:
//   K_i = (dsigma_yy + 2 dsigma_xx) / (3 deps_yy),
//   d = state i+1 minus state i.
// K_i is a secant (finite-difference) slope, which is a second-order accurate
// derivative at the midpoint of the increment, so it is placed at the
// midpoint stress sigma_yy = (sigma_yy,i + sigma_yy,i+1)/2; the later state's
// stress is stored too. "K at the final loading state" is the K of the last
// increment (the one that ends at the final state).
//
// Power law (study's Eq. 7), fitted by least squares to the curve:
//   K(sigma) = K0 + a (sigma/sigma0 - 1)^alpha,
// sigma0 = the cycle's smallest loading stress sigma_yy (over the states, not
// the midpoints), so x = sigma/sigma0 - 1 >= 0; at x = 0 the term is 0 for
// every alpha > 0 and its alpha-derivative x^alpha ln x -> 0 is taken as 0.
//
// Fit method: variable projection. For fixed alpha the model is linear in
// (K0, a), solved exactly; the residual is then a function of alpha alone,
// scanned on a log grid of alpha in [kBulkAlphaMin, kBulkAlphaMax] and
// minimised by Brent's method around the best grid point, then polished by
// Gauss–Newton on all three parameters (analytic Jacobian, column-scaled QR,
// backtracking). This needs no starting guess, cannot diverge in (K0, a), and
// the grid guards against a poor local minimum; plain Levenberg–Marquardt
// from a guess would need a good alpha start and struggles where the alpha
// column is nearly collinear with the constant one (alpha -> 0).
// A best alpha on the edge of the range is a failure (the data do not pick
// an exponent inside it), not a result.
//
// Units: stresses and K in one unit (Pa inside granlab; any unit works);
// strain dimensionless; alpha dimensionless.
#pragma once

#include <optional>
#include <span>
#include <vector>

#include "common/status.h"

namespace granlab {

inline constexpr double kBulkAlphaMin = 0.01;
inline constexpr double kBulkAlphaMax = 10.0;

struct BulkLoadingState {
  double eps_yy = 0;    // (H0 - H) / H0
  double sigma_yy = 0;  // compression positive
  double sigma_xx = 0;
};

struct BulkModulusPoint {
  double sigma_yy = 0;      // midpoint stress of the increment (the abscissa)
  double sigma_yy_end = 0;  // stress of the later state of the increment
  double k = 0;
};

// One point per increment; needs >= 2 states. Errors (InvalidArgument): too
// few states, a non-finite value, deps_yy = 0 within rounding (names the pair).
Result<std::vector<BulkModulusPoint>> bulk_modulus_curve(std::span<const BulkLoadingState> states);

struct BulkPowerLawFit {
  double k0 = 0;
  double a = 0;
  double alpha = 0;
  double sigma0 = 0;
  // From the linearised model at the solution, s^2 (J^T J)^-1 with
  // s^2 = SSR/(n - 3); empty if J^T J is singular.
  std::optional<double> k0_stderr, a_stderr, alpha_stderr;
  double residual_rms = 0;  // sqrt(SSR / n), unit of K
  int n_points = 0;
  // True when the first-order optimality condition holds at the returned
  // point (every Jacobian column orthogonal to the residual to 1e-6, or the
  // residual below 1e-12 of |K|). False: the values are the alpha search's
  // optimum (alpha good to ~1e-7 relative) but the polish could not confirm
  // it; treat as suspect.
  bool converged = false;
  int iterations = 0;  // Brent + Gauss–Newton iterations
};

// Fits Eq. 7 to points (sigma_i, k_i), sigma_i >= sigma0 > 0.
// Errors: InvalidArgument (sizes differ, < 4 points, non-finite value,
// sigma0 <= 0, a sigma below sigma0), FailedPrecondition (fewer than 3
// distinct stresses; K constant so alpha is not identifiable),
// NumericalFailure (best alpha on the edge of [kBulkAlphaMin,
// kBulkAlphaMax], or the alpha search did not converge).
Result<BulkPowerLawFit> fit_bulk_power_law(std::span<const double> sigma, std::span<const double> k,
                                           double sigma0);

struct BulkModulusAnalysis {
  std::vector<BulkModulusPoint> curve;
  double k_final = 0;  // K of the last increment
  double sigma0 = 0;   // smallest sigma_yy of the loading states
  std::optional<BulkPowerLawFit> fit;  // empty when the fit failed:
  Status fit_status;                   // then this says why
};

// Curve, final K and Eq. 7 fit of one cycle's loading states, in loading
// order. Fails only if the curve cannot be formed; a failed fit is reported
// in fit_status so the curve is still available.
Result<BulkModulusAnalysis> analyze_bulk_modulus(std::span<const BulkLoadingState> loading_states);

}  // namespace granlab
