// The pair-force loop, written once and instantiated per Features so that
// effects a scene lacks have no loads, no arithmetic and no branches in it
// (docs/architecture.md, Pay only for what a scene asks). Forces and torques
// accumulate into s.p.fx/fy/torque, which the caller zeroes.
#pragma once

#include <cmath>
#include <cstdint>

#include "dem/contact_model.h"
#include "dem/forces_args.h"
#include "dem/state.h"

namespace granlab {

// The kernels' arguments: the law, the step the springs advance by (0:
// evaluate without advancing) and the overlap the step is sized for (a guard).
struct ForceCtx : ContactLaw {
  double dt = 0;
  double overlap_limit = 0;  // guard: xi/(R_i+R_j) the step is sized for
};

template <Features F>
unsigned compute_pair_forces(State& s, const ForceCtx& c) {
  using M = ModelFor<F>;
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
  const std::int32_t* __restrict pj = s.pairs.j_data();
  const double* __restrict pshift = s.pairs.shift_data();
  const double* __restrict psumr = s.pairs.sumr_data();
  const double* __restrict psqrt_reff = s.pairs.sqrt_reff_data();
  const double lim_ratio = c.overlap_limit;
  const ForceCtx cc = c;  // a local copy, which stores to fx/fy cannot alias
  unsigned flags = 0;

  // Row by row: i's force and torque accumulate in registers and are stored
  // once per row, which keeps the loop free of store-to-load chains on i.
  const std::int32_t* __restrict row = s.row_start.data();
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t b = row[i], e = row[i + 1];
    if (b == e) continue;
    const double xi_ = x[i], yi = y[i], vxi = vx[i], vyi = vy[i];
    [[maybe_unused]] const double ri = F.rotation ? r[i] : 0.0, spin_i = F.rotation ? om[i] * ri : 0.0;
    double fxi = 0, fyi = 0;
    [[maybe_unused]] double tqi = 0;
    for (std::int32_t k = b; k < e; ++k) {
      const std::int32_t j = pj[k];
      const double sumr = psumr[k];
      const double dx = x[j] - xi_ + pshift[k];
      const double dy = y[j] - yi;
      const double d2 = dx * dx + dy * dy;
      if (d2 >= sumr * sumr) {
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
      const double xi = sumr - d;
      if (xi > lim_ratio * sumr) [[unlikely]] flags |= kOverlapExceeded;
      const ContactKinematics kin{nx, ny, xi, std::sqrt(xi) * psqrt_reff[k], vx[j] - vxi, vy[j] - vyi,
                                  F.rotation ? spin_i + om[j] * r[j] : 0.0};
      [[maybe_unused]] double xs_none = 0.0;
      const PairForce pf = M::evaluate(cc, cc.dt, kin, F.tangential ? hist[k] : xs_none, F.tsuji ? eta[k] : 0.0,
                                       F.weighted ? pw[k] : 1.0);
      const double Fx = pf.fx, Fy = pf.fy;
      if constexpr (F.rotation && F.tangential) {
        tqi += pf.f * ri;
        tq[j] += pf.f * r[j];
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

// Pass 2 of the two-pass kernel (forces_simd.h): adds the per-pair forces in
// the order of compute_pair_forces above, so the sums are bitwise the same.
template <Features F>
void pair_forces_pass2(State& s, const double* __restrict ofx, const double* __restrict ofy,
                       [[maybe_unused]] const double* __restrict oft) {
  ParticleArrays& p = s.p;
  double* __restrict fx = p.fx.data();
  double* __restrict fy = p.fy.data();
  [[maybe_unused]] const double* __restrict r = p.r.data();
  [[maybe_unused]] double* __restrict tq = F.rotation ? p.torque.data() : nullptr;
  const std::int32_t* __restrict pj = s.pairs.j_data();
  const std::int32_t* __restrict row = s.row_start.data();
  constexpr bool kTorque = F.rotation && F.tangential;
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t b = row[i], e = row[i + 1];
    if (b == e) continue;
    double fxi = 0, fyi = 0;
    [[maybe_unused]] double tqi = 0;
    [[maybe_unused]] const double ri = kTorque ? r[i] : 0.0;
    for (std::int32_t k = b; k < e; ++k) {
      const std::int32_t j = pj[k];
      fx[j] += ofx[k];
      fy[j] += ofy[k];
      fxi -= ofx[k];
      fyi -= ofy[k];
      if constexpr (kTorque) {
        tqi += oft[k] * ri;
        tq[j] += oft[k] * r[j];
      }
    }
    fx[i] += fxi;
    fy[i] += fyi;
    if constexpr (kTorque) tq[i] += tqi;
  }
}

// The two-pass kernel with an ISA-specific pass 1 (forces_args.h).
template <Features F>
unsigned compute_pair_forces_two_pass(State& s, const ForceCtx& c, unsigned (*pass1)(unsigned, const PairKernelArgs&)) {
  const std::size_t m = s.pairs.size();
  constexpr bool kTorque = F.rotation && F.tangential;
  if (s.pair_fx.size() < m) {
    s.pair_fx.resize(m);
    s.pair_fy.resize(m);
    if (kTorque) s.pair_ft.resize(m);
  }
  const ParticleArrays& p = s.p;
  PairKernelArgs a{};
  a.x = p.x.data();
  a.y = p.y.data();
  a.vx = p.vx.data();
  a.vy = p.vy.data();
  a.r = p.r.data();
  a.omega = F.rotation ? p.omega.data() : nullptr;
  a.history = F.tangential ? s.history.data() : nullptr;
  a.eta = F.tsuji ? s.eta.data() : nullptr;
  a.pair_w = F.weighted ? s.pair_w.data() : nullptr;
  a.pair_i = s.pairs.i_data();
  a.pair_j = s.pairs.j_data();
  a.pair_shift = s.pairs.shift_data();
  a.pair_sumr = s.pairs.sumr_data();
  a.pair_sqrt_reff = s.pairs.sqrt_reff_data();
  a.pair_count = m;
  a.out_fx = s.pair_fx.data();
  a.out_fy = s.pair_fy.data();
  a.out_ft = kTorque ? s.pair_ft.data() : nullptr;
  a.law = c;
  a.dt = c.dt;
  a.overlap_limit = c.overlap_limit;
  const unsigned flags = pass1(feature_bits(F), a);
  pair_forces_pass2<F>(s, a.out_fx, a.out_fy, a.out_ft);
  return flags;
}

}  // namespace granlab
