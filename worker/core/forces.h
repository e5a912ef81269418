// The pair-force loop, written once and instantiated per Features so that
// effects a scene lacks have no loads, no arithmetic and no branches in it
// (ARCHITECTURE principle 2). Forces and torques accumulate into s.p.fx/fy/
// torque, which the caller zeroes.
#pragma once

#include <cmath>
#include <cstdint>

#include "core/contact_kernel.h"
#include "core/state.h"

namespace granlab {

struct ForceCtx {
  ContactParams cp;
  double dt = 0;
  double tsuji_tangential_ratio = 1.0;  // eta_s / eta_n
  double overlap_limit = 0;             // guard: xi/(R_i+R_j) the step is sized for
};

enum ForceFlags : unsigned {
  kOverlapExceeded = 1u,
  kCoincidentCentres = 2u,
};

template <Features F>
unsigned compute_pair_forces(State& s, const ForceCtx& c) {
  ParticleArrays& p = s.p;
  const double* __restrict x = p.x.data();
  const double* __restrict y = p.y.data();
  const double* __restrict vx = p.vx.data();
  const double* __restrict vy = p.vy.data();
  double* __restrict fx = p.fx.data();
  double* __restrict fy = p.fy.data();
  [[maybe_unused]] const double* __restrict r = p.r.data();
  [[maybe_unused]] const double* __restrict om = F.rotation ? p.omega.data() : nullptr;
  [[maybe_unused]] double* __restrict tq = F.rotation ? p.torque.data() : nullptr;
  [[maybe_unused]] double* __restrict hist = F.tangential ? s.history.data() : nullptr;
  [[maybe_unused]] const double* __restrict eta = F.tsuji ? s.eta.data() : nullptr;
  [[maybe_unused]] const double* __restrict pw = F.weighted ? s.pair_w.data() : nullptr;
  const Pair* __restrict pairs = s.pairs.data();
  const double kn = c.cp.kn, gn = c.cp.gamma_n;
  [[maybe_unused]] const double ks = c.cp.ks, gs = c.cp.gamma_s, mu = c.cp.mu, dt = c.dt;
  [[maybe_unused]] const double ts_ratio = c.tsuji_tangential_ratio;
  const double lim_ratio = c.overlap_limit;
  unsigned flags = 0;

  // Row by row: i's force and torque accumulate in registers and are stored
  // once per row, which keeps the loop free of store-to-load chains on i.
  const std::int32_t* __restrict row = s.row_start.data();
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t b = row[i], e = row[i + 1];
    if (b == e) continue;
    const double xi_ = x[i], yi = y[i], vxi = vx[i], vyi = vy[i];
    [[maybe_unused]] double omi = 0, ri = 0;
    if constexpr (F.rotation) {
      omi = om[i];
      ri = r[i];
    }
    double fxi = 0, fyi = 0;
    [[maybe_unused]] double tqi = 0;
    for (std::int32_t k = b; k < e; ++k) {
      const Pair pr = pairs[k];
      const std::int32_t j = pr.j;
      const double dx = x[j] - xi_ + pr.shift;
      const double dy = y[j] - yi;
      const double d2 = dx * dx + dy * dy;
      if (d2 >= pr.sumr * pr.sumr) {
        if constexpr (F.tangential) hist[k] = 0.0;  // contact open: history is removed
        continue;
      }
      if (d2 == 0.0) [[unlikely]] {
        flags |= kCoincidentCentres;
        continue;
      }
      const double d = std::sqrt(d2);
      const double inv_d = 1.0 / d;
      const double nx = dx * inv_d, ny = dy * inv_d;
      const double xi = pr.sumr - d;
      if (xi > lim_ratio * pr.sumr) [[unlikely]] flags |= kOverlapExceeded;
      const double dvx = vx[j] - vxi, dvy = vy[j] - vyi;
      const double xidot = -(dvx * nx + dvy * ny);
      const double sq = std::sqrt(xi) * pr.sqrt_reff;  // sqrt(xi R_eff)
      double fn;
      [[maybe_unused]] double q = 0.0;  // xi^(1/4), Tsuji only
      if constexpr (F.tsuji) {
        q = std::sqrt(std::sqrt(xi));
        fn = sq * kn * xi + eta[k] * q * xidot;
        fn = fn > 0.0 ? fn : 0.0;
      } else {
        fn = sq * (kn * xi + gn * xidot);
        fn = fn > 0.0 ? fn : 0.0;
      }
      [[maybe_unused]] double wk = 1.0;
      if constexpr (F.weighted) wk = pw[k];
      double Fx = fn * nx, Fy = fn * ny;  // on j
      if constexpr (F.weighted) {
        Fx *= wk;
        Fy *= wk;
      }
      if constexpr (F.tangential) {
        const double tx = -ny, ty = nx;
        double xsdot = dvx * tx + dvy * ty;
        if constexpr (F.rotation) xsdot -= omi * ri + om[j] * r[j];
        const double damp = F.tsuji ? ts_ratio * eta[k] * q * xsdot : sq * gs * xsdot;
        double f = tangential_force(hist[k], xsdot, dt, sq, damp, fn, ks, mu);
        if constexpr (F.weighted) f *= wk;
        Fx -= f * tx;
        Fy -= f * ty;
        if constexpr (F.rotation) {
          tqi += f * ri;
          tq[j] += f * r[j];
        }
      }
      fx[j] += Fx;
      fy[j] += Fy;
      fxi -= Fx;
      fyi -= Fy;
    }
    fx[i] += fxi;
    fy[i] += fyi;
    if constexpr (F.rotation) tq[i] += tqi;
  }
  return flags;
}

}  // namespace granlab
