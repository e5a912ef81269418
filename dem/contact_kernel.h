// The study's contact law (docs/physics.md, Contact law; Eqs. 1–3) as stateless
// inline arithmetic: the one place where its terms are written. The model
// types of contact_model.h compose them into one evaluator, which the scalar
// force loop (forces.h), the vector pass (forces_simd.h) and the measurements
// call, so every path evaluates the same expressions in the same order and
// gives the same bits (tests/dem/test_force_kernels.cc); the guards and
// energies call the elastic terms directly.
//
// Every function is always inlined: the vector pass is compiled for a wider
// ISA (AVX-512) than the rest, and an out-of-line copy of an inline function
// emitted there could be picked by the linker for code that runs anywhere.
//
// Sign conventions (docs/physics.md, Conventions): n points from i to j;
// forces are those on j (i gets the opposite); t = n rotated by +90 degrees;
// F_s = -f t; torques tau_i = +f R_i, tau_j = +f R_j.
#pragma once

#include <algorithm>
#include <cmath>

namespace granlab {

#define GRANLAB_KERNEL [[gnu::always_inline]] inline

// Per-scene constants of the contact law, fixed when the scene is composed.
struct ContactParams {
  double kn = 0;        // Pa
  double ks = 0;        // Pa
  double gamma_n = 0;   // Pa s, study's viscous term (unused with restitution damping)
  double gamma_s = 0;
  double mu = 0;
};

// Normal force magnitude on j along n (docs/physics.md, Contact law):
// sqrt(xi R_eff)(k_n xi + gamma_n xidot), clamped at zero (never attractive).
// `sq` = sqrt(xi R_eff).
GRANLAB_KERNEL double normal_force_study(double sq, double xi, double xidot, double kn, double gamma_n) {
  const double f = sq * (kn * xi + gamma_n * xidot);
  return f > 0.0 ? f : 0.0;
}

// Same elastic term with restitution damping of Tsuji form, eta xi^(1/4) xidot,
// whose coefficient of restitution is independent of impact speed for Hertz
// contacts (see restitution.h); `eta` = c(e) sqrt(m_eff k_n sqrt(R_eff)),
// `q` = xi^(1/4) (tsuji_q), which the tangential damping shares.
GRANLAB_KERNEL double tsuji_q(double xi) { return std::sqrt(std::sqrt(xi)); }
GRANLAB_KERNEL double normal_force_tsuji(double sq, double xi, double q, double xidot, double eta, double kn) {
  const double f = sq * kn * xi + eta * q * xidot;
  return f > 0.0 ? f : 0.0;
}

// The elastic (Hertz) part alone, k_n sqrt(R_eff) xi^(3/2) = sq k_n xi.
GRANLAB_KERNEL double hertz_force(double sq, double xi, double kn) { return sq * kn * xi; }

// Tangential damping force, the study's viscous term or Tsuji's form with
// eta_s = ratio eta_n.
GRANLAB_KERNEL double tangential_damping_study(double sq, double gamma_s, double xsdot) { return sq * gamma_s * xsdot; }
GRANLAB_KERNEL double tangential_damping_tsuji(double ratio, double eta, double q, double xsdot) {
  return ratio * eta * q * xsdot;
}

// Tangential update (docs/physics.md, Contact law): advances the spring `xs`
// by xsdot*dt, evaluates f = spring + damping, and applies the Coulomb limit
// mu |F_n| with truncation of the spring so that sq k_s |xs| = mu |F_n|.
// Returns f (signed, along -t on j). `damp` is the tangential damping force
// (already multiplied out).
GRANLAB_KERNEL double tangential_force(double& xs, double xsdot, double dt, double sq, double damp, double fn,
                                      double ks, double mu) {
  xs += xsdot * dt;
  const double ksq = sq * ks;
  double f = ksq * xs + damp;
  const double lim = mu * fn;
  if (std::fabs(f) > lim) {
    f = std::copysign(lim, f);
    xs = ksq > 0.0 ? f / ksq : 0.0;
  }
  return f;
}

// The same update with its branch as selects, for the vector pass (a lane
// per pair, so no lane may branch); the same arithmetic, so the same bits.
GRANLAB_KERNEL double tangential_force_select(double& xs, double xsdot, double dt, double sq, double damp, double fn,
                                             double ks, double mu) {
  const double x = xs + xsdot * dt;
  const double ksq = sq * ks;
  const double f = ksq * x + damp;
  const double lim = mu * fn;
  const bool slide = std::fabs(f) > lim;
  const double fl = slide ? std::copysign(lim, f) : f;
  xs = slide ? (ksq > 0.0 ? fl / ksq : 0.0) : x;
  return fl;
}

// The spring after a relative move made outside the integrator (an affine
// strain step, a piston jump): the separation goes along a straight line from
// d0 to d1 (same periodic image) while the pair's surfaces turn by
// `spin` = R_i dtheta_i + R_j dtheta_j. Dynamics would have integrated
// xsdot dt = (n x dd) - d(spin) over that path (a x b = a_x b_y - a_y b_x);
// n x dd = (d x dd)/|d| and d x dd = d0 x d1 is the same all along the line,
// so the increment is (d0 x d1) * integral of 1/|d| over the part of the path
// in contact (Simpson's rule: the error is O(|d1 - d0|^4 / |d|^4)). The pair
// is in contact on one interval of the path (the overlap R_i + R_j - |d| is
// concave along a line), so a pair that closes during the move starts from a
// zero spring where it touches, and one open at the end has none.
// The same concavity makes the Coulomb limit exact at the end: with
// L = mu k_n xi / k_s (the spring at mu |F_n|, elastic F_n), a spring that
// slides during the move ends at L(end) as in dynamics, and one that stays
// below it is not truncated. `xs` is the spring before the move (zero if the
// pair was open). Returns the spring after it.
GRANLAB_KERNEL double spring_after_move(double xs, double d0x, double d0y, double d1x, double d1y, double sumr, double spin,
                                double mu_kn_over_ks) {
  const double r1sq = d1x * d1x + d1y * d1y, s2 = sumr * sumr;
  if (r1sq >= s2) return 0.0;
  const double ex = d1x - d0x, ey = d1y - d0y;
  const double r0sq = d0x * d0x + d0y * d0y;
  double la = 0.0;  // where on the path the contact closed
  if (r0sq >= s2) {
    xs = 0.0;
    const double a = ex * ex + ey * ey, b = d0x * ex + d0y * ey;
    const double disc = std::max(0.0, b * b - a * (r0sq - s2));
    la = std::clamp((r0sq - s2) / (std::sqrt(disc) - b), 0.0, 1.0);  // the smaller root, without cancellation
  }
  auto inv_len = [&](double l) { return 1.0 / std::hypot(d0x + l * ex, d0y + l * ey); };
  const double integral = (1.0 - la) / 6.0 * (inv_len(la) + 4.0 * inv_len(0.5 * (la + 1.0)) + inv_len(1.0));
  double x = xs + (d0x * d1y - d0y * d1x) * integral - (1.0 - la) * spin;
  const double lim = mu_kn_over_ks * (sumr - std::sqrt(r1sq));
  if (std::fabs(x) > lim) x = std::copysign(lim, x);
  return x;
}

// Elastic energies (for guards and relaxation criteria).
// Hertz: F = k_n sqrt(R_eff) xi^(3/2)  =>  U = (2/5) k_n sqrt(R_eff) xi^(5/2).
GRANLAB_KERNEL double hertz_energy(double sqrt_reff, double xi, double kn) {
  return 0.4 * kn * sqrt_reff * xi * xi * std::sqrt(xi);
}
// Mindlin spring at the current stiffness k_s sqrt(xi R_eff).
GRANLAB_KERNEL double spring_energy(double sq, double xs, double ks) { return 0.5 * sq * ks * xs * xs; }

#undef GRANLAB_KERNEL

}  // namespace granlab
