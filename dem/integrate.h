// Velocity Verlet in two half kicks around the force evaluation
// (docs/physics.md, Integrator):
//   kick_drift: v += dt/2 a(F_n, v_n); x += dt v          (then forces at x_{n+1})
//   kick:       v += dt/2 a(F_{n+1}, v_{n+1/2})
// so x, v and F are synchronised after every step and energies are exact
// Verlet energies. Body dissipation (Cundall local damping, background drag)
// is folded into the acceleration, a template choice made once per scene:
// when off it is not in the loop at all. Only the sample range is integrated;
// pistons are moved rigidly by the caller (or at their set velocity here).
#pragma once

#include <algorithm>
#include <cmath>

#include "dem/state.h"

namespace granlab {

enum class BodyDamping { kNone, kCundall, kViscous };

struct IntegrateCtx {
  double dt = 0;
  double cundall_alpha = 0;
  double viscous_eta = 0;  // 1/s
};

template <BodyDamping D>
inline double damped_accel(double f, double v, double inv_m, const IntegrateCtx& c) {
  if constexpr (D == BodyDamping::kCundall) {
    // F - alpha |F| sign(v): opposes motion, independent of speed (PFC, YADE).
    // Written with copysign and a select, not sign(v) as a number: the same
    // bits for every finite v (x * +-1 is exact), and no int conversion, so
    // the loops vectorise.
    const double damp = c.cundall_alpha * std::fabs(f);
    const double d = v != 0.0 ? std::copysign(damp, v) : 0.0;
    return (f - d) * inv_m;
  } else if constexpr (D == BodyDamping::kViscous) {
    return f * inv_m - c.viscous_eta * v;
  } else {
    return f * inv_m;
  }
}

// Moves piston particles by their set velocities over dt.
inline void drift_pistons(State& s, double dt) {
  for (int k = 0; k < 2; ++k) {
    const double v = s.piston_v[k];
    if (v == 0.0) continue;
    const std::size_t b = k == 0 ? s.n_sample : s.n_bottom, e = k == 0 ? s.n_bottom : s.p.size();
    for (std::size_t i = b; i < e; ++i) s.p.y[i] += v * dt;
    if (!s.b.x.empty()) {
      const std::size_t bb = k == 0 ? s.nb_sample : s.nb_bottom, be = k == 0 ? s.nb_bottom : s.b.size();
      for (std::size_t i = bb; i < be; ++i) s.b.y[i] += v * dt;
    }
    s.piston_y[k] += v * dt;
  }
}

// --- plain disks: particles are the bodies -------------------------------

inline double piston_displacement(const State& s) {
  return std::max(std::fabs(s.piston_y[0] - s.piston_ref[0]), std::fabs(s.piston_y[1] - s.piston_ref[1]));
}

// The actual displacement since the last rebuild, not a velocity bound:
// grains in a packing oscillate, and a bound would trigger rebuilds for
// motion that never accumulates.
inline double disks_displacement(const State& s) {
  const ParticleArrays& p = s.p;
  double d2 = 0.0;
  for (std::size_t i = 0; i < s.n_sample; ++i) {
    const double dx = p.x[i] - s.x_ref[i], dy = p.y[i] - s.y_ref[i];
    d2 = std::max(d2, dx * dx + dy * dy);
  }
  return std::sqrt(d2) + piston_displacement(s);
}

inline double clumps_displacement(const State& s, double lever) {
  const BodyArrays& B = s.b;
  double d = 0.0;
  for (std::size_t b = 0; b < s.nb_sample; ++b) {
    const double dx = B.x[b] - s.x_ref[b], dy = B.y[b] - s.y_ref[b];
    d = std::max(d, std::sqrt(dx * dx + dy * dy) + std::fabs(B.theta[b] - s.theta_ref[b]) * lever);
  }
  return d + piston_displacement(s);
}

// One half kick (v += dt/2 a), then with kDrift the drift (x += dt v);
// returns the largest squared displacement from the reference positions
// (kDrift only). Raw restrict pointers and a local copy of the context: with
// std::vector indexing the compiler must assume the arrays (and the context)
// alias, and leaves the loop scalar.
template <bool kRot, BodyDamping D, bool kDrift>
double disks_half_step(State& s, const IntegrateCtx& ctx) {
  const IntegrateCtx c = ctx;
  ParticleArrays& p = s.p;
  const double h = 0.5 * c.dt, dt = c.dt;
  double d2 = 0.0;
  [[maybe_unused]] double* __restrict x = p.x.data();
  [[maybe_unused]] double* __restrict y = p.y.data();
  double* __restrict vx = p.vx.data();
  double* __restrict vy = p.vy.data();
  const double* __restrict fx = p.fx.data();
  const double* __restrict fy = p.fy.data();
  const double* __restrict im = p.inv_mass.data();
  [[maybe_unused]] const double* __restrict xr = s.x_ref.data();
  [[maybe_unused]] const double* __restrict yr = s.y_ref.data();
  [[maybe_unused]] double* __restrict om = kRot ? p.omega.data() : nullptr;
  [[maybe_unused]] const double* __restrict tq = kRot ? p.torque.data() : nullptr;
  [[maybe_unused]] const double* __restrict ii = kRot ? p.inv_inertia.data() : nullptr;
  const std::size_t n = s.n_sample;
  for (std::size_t i = 0; i < n; ++i) {
    vx[i] += h * damped_accel<D>(fx[i], vx[i], im[i], c);
    vy[i] += h * damped_accel<D>(fy[i], vy[i], im[i], c);
    if constexpr (kDrift) {
      x[i] += dt * vx[i];
      y[i] += dt * vy[i];
      const double dx = x[i] - xr[i], dy = y[i] - yr[i];
      d2 = std::max(d2, dx * dx + dy * dy);
    }
    if constexpr (kRot) om[i] += h * damped_accel<D>(tq[i], om[i], ii[i], c);
  }
  return d2;
}

template <bool kRot, BodyDamping D>
void disks_kick_drift(State& s, const IntegrateCtx& c) {
  const double d2 = disks_half_step<kRot, D, true>(s, c);
  drift_pistons(s, c.dt);
  s.disp_since_build = std::sqrt(d2) + piston_displacement(s);
}

template <bool kRot, BodyDamping D>
void disks_kick(State& s, const IntegrateCtx& c) {
  (void)disks_half_step<kRot, D, false>(s, c);
}

// --- clumps: three disks per rigid body ----------------------------------

// Disk positions and velocities from the body state (exact shape every step).
// kCached: velocities only, with the angles' cos and sin of the last position
// scatter (the half kick after the forces: the angles have not moved since).
template <bool kCached = false>
inline void clumps_scatter(State& s, std::size_t b0, std::size_t b1, bool positions) {
  BodyArrays& B = s.b;
  ParticleArrays& p = s.p;
  if (!kCached && positions && s.body_cos.size() < b1) {
    s.body_cos.resize(B.size());
    s.body_sin.resize(B.size());
  }
  for (std::size_t b = b0; b < b1; ++b) {
    double cth, sth;
    if constexpr (kCached) {
      cth = s.body_cos[b];
      sth = s.body_sin[b];
    } else {
      cth = std::cos(B.theta[b]);
      sth = std::sin(B.theta[b]);
      if (positions) {
        s.body_cos[b] = cth;
        s.body_sin[b] = sth;
      }
    }
    for (std::size_t m = 0; m < 3; ++m) {
      const std::size_t d = 3 * b + m;
      const double ox = cth * p.lx[d] - sth * p.ly[d], oy = sth * p.lx[d] + cth * p.ly[d];
      if (positions) {
        p.x[d] = B.x[b] + ox;
        p.y[d] = B.y[b] + oy;
      }
      p.vx[d] = B.vx[b] - B.omega[b] * oy;
      p.vy[d] = B.vy[b] + B.omega[b] * ox;
      p.omega[d] = B.omega[b];
    }
  }
}

// Body force and torque from its disks: F = sum F_d, tau = sum (o_d x F_d + tau_d).
inline void clumps_gather(State& s) {
  BodyArrays& B = s.b;
  const ParticleArrays& p = s.p;
  for (std::size_t b = 0; b < s.nb_sample; ++b) {
    double fx = 0, fy = 0, tq = 0;
    for (std::size_t m = 0; m < 3; ++m) {
      const std::size_t d = 3 * b + m;
      const double ox = p.x[d] - B.x[b], oy = p.y[d] - B.y[b];
      fx += p.fx[d];
      fy += p.fy[d];
      tq += ox * p.fy[d] - oy * p.fx[d] + p.torque[d];
    }
    B.fx[b] = fx;
    B.fy[b] = fy;
    B.torque[b] = tq;
  }
}

template <BodyDamping D>
void clumps_kick_drift(State& s, const IntegrateCtx& c, double lever) {
  BodyArrays& B = s.b;
  const double h = 0.5 * c.dt, dt = c.dt;
  for (std::size_t b = 0; b < s.nb_sample; ++b) {
    B.vx[b] += h * damped_accel<D>(B.fx[b], B.vx[b], B.inv_mass[b], c);
    B.vy[b] += h * damped_accel<D>(B.fy[b], B.vy[b], B.inv_mass[b], c);
    B.omega[b] += h * damped_accel<D>(B.torque[b], B.omega[b], B.inv_inertia[b], c);
    B.x[b] += dt * B.vx[b];
    B.y[b] += dt * B.vy[b];
    B.theta[b] += dt * B.omega[b];
  }
  clumps_scatter(s, 0, s.nb_sample, true);
  drift_pistons(s, dt);
  s.disp_since_build = clumps_displacement(s, lever);
}

template <BodyDamping D>
void clumps_kick(State& s, const IntegrateCtx& c) {
  BodyArrays& B = s.b;
  const double h = 0.5 * c.dt;
  for (std::size_t b = 0; b < s.nb_sample; ++b) {
    B.vx[b] += h * damped_accel<D>(B.fx[b], B.vx[b], B.inv_mass[b], c);
    B.vy[b] += h * damped_accel<D>(B.fy[b], B.vy[b], B.inv_mass[b], c);
    B.omega[b] += h * damped_accel<D>(B.torque[b], B.omega[b], B.inv_inertia[b], c);
  }
  clumps_scatter<true>(s, 0, s.nb_sample, false);
}

}  // namespace granlab
