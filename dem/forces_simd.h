// The force loop split in two passes for wide SIMD (AVX-512 here):
//
//   pass 1 (pair_forces_pass1, this header): the contact law for every listed
//     pair independently — gathers, no scatter, touching is a mask — which
//     the compiler vectorises under `#pragma omp simd`;
//   pass 2 (pair_forces_pass2, forces.h): per-pair forces added to the grains
//     row by row in exactly the order of the fused loop.
//
// The contact law comes from contact_kernel.h, as in compute_pair_forces,
// with the same summation order and no FMA contraction (-ffp-contract=off), so both kernels give the same bits
// (tests/dem/test_force_kernels.cc). This header is included only by the
// ISA-specific translation units (forces_avx512.cc, forces_avx2.cc); its template sits in an
// anonymous namespace so no instantiation compiled for a wider ISA can be
// merged by the linker into code that runs on any x86-64. It therefore sees
// raw pointers only, never std::vector (whose out-of-line members could be).
#pragma once

#include <cmath>
#include <cstdint>

#include "dem/contact_kernel.h"
#include "dem/forces_args.h"

namespace granlab {
namespace {

template <bool kRot, bool kTan, bool kTsuji, bool kWeighted>
unsigned pair_forces_pass1(const PairKernelArgs& a) {
  const double* __restrict x = a.x;
  const double* __restrict y = a.y;
  const double* __restrict vx = a.vx;
  const double* __restrict vy = a.vy;
  [[maybe_unused]] const double* __restrict r = a.r;
  [[maybe_unused]] const double* __restrict om = a.omega;
  [[maybe_unused]] double* __restrict hist = a.history;
  [[maybe_unused]] const double* __restrict eta = a.eta;
  [[maybe_unused]] const double* __restrict pw = a.pair_w;
  const std::int32_t* __restrict pi = a.pair_i;
  const std::int32_t* __restrict pj = a.pair_j;
  const double* __restrict pshift = a.pair_shift;
  const double* __restrict psumr = a.pair_sumr;
  const double* __restrict psqrt_reff = a.pair_sqrt_reff;
  double* __restrict ofx = a.out_fx;
  double* __restrict ofy = a.out_fy;
  [[maybe_unused]] double* __restrict oft = a.out_ft;
  const double kn = a.kn, gn = a.gamma_n;
  [[maybe_unused]] const double ks = a.ks, gs = a.gamma_s, mu = a.mu, dt = a.dt;
  [[maybe_unused]] const double ts_ratio = a.tsuji_tangential_ratio;
  const double lim_ratio = a.overlap_limit;
  const std::size_t m = a.pair_count;
  unsigned over = 0, coincident = 0;
#pragma omp simd reduction(| : over, coincident)
  for (std::size_t k = 0; k < m; ++k) {
    const std::int32_t i = pi[k], j = pj[k];
    const double sumr = psumr[k];
    const double dx = x[j] - x[i] + pshift[k];
    const double dy = y[j] - y[i];
    const double d2 = dx * dx + dy * dy;
    coincident |= d2 == 0.0 ? 1u : 0u;
    const bool touch = d2 < sumr * sumr && d2 != 0.0;
    // Lanes that do not touch compute with d = sumr (xi = 0) and are zeroed.
    const double d = touch ? std::sqrt(d2) : sumr;
    const double inv_d = 1.0 / d;
    const double nx = dx * inv_d, ny = dy * inv_d;
    const double xi = sumr - d;
    over |= xi > lim_ratio * sumr ? 1u : 0u;
    const double dvx = vx[j] - vx[i], dvy = vy[j] - vy[i];
    const double xidot = -(dvx * nx + dvy * ny);
    const double sq = std::sqrt(xi) * psqrt_reff[k];  // sqrt(xi R_eff)
    [[maybe_unused]] double q = 0.0;  // xi^(1/4), Tsuji only
    const double fn = normal_force_of<kTsuji>(sq, xi, xidot, kTsuji ? eta[k] : 0.0, kn, gn, q);
    [[maybe_unused]] const double wk = kWeighted ? pw[k] : 1.0;
    double Fx = fn * nx, Fy = fn * ny;  // on j
    if constexpr (kWeighted) {
      Fx *= wk;
      Fy *= wk;
    }
    if constexpr (kTan) {
      const double tx = -ny, ty = nx;
      double xsdot = dvx * tx + dvy * ty;
      if constexpr (kRot) xsdot -= om[i] * r[i] + om[j] * r[j];
      const double damp = tangential_damping_of<kTsuji>(sq, gs, ts_ratio, kTsuji ? eta[k] : 0.0, q, xsdot);
      double xs = hist[k];
      double f = tangential_force_select(xs, xsdot, dt, sq, damp, fn, ks, mu);
      hist[k] = touch ? xs : 0.0;  // contact open: history is removed
      if constexpr (kWeighted) f *= wk;
      Fx -= f * tx;
      Fy -= f * ty;
      if constexpr (kRot) oft[k] = touch ? f : 0.0;
    }
    ofx[k] = touch ? Fx : 0.0;
    ofy[k] = touch ? Fy : 0.0;
  }
  return (over ? 1u : 0u) | (coincident ? 2u : 0u);
}

// Features as bits (forces_args.h), so the dispatch below needs no inline
// member function of a type shared with other translation units.
template <unsigned kBits>
unsigned pass1_entry(const PairKernelArgs& a) {
  return pair_forces_pass1<(kBits & kKernelRotation) != 0, (kBits & kKernelTangential) != 0,
                           (kBits & kKernelTsuji) != 0, (kBits & kKernelWeighted) != 0>(a);
}

template <unsigned... kBits>
unsigned pass1_dispatch(unsigned bits, const PairKernelArgs& a, std::integer_sequence<unsigned, kBits...>) {
  unsigned flags = 0;
  ((bits == kBits ? (flags = pass1_entry<kBits>(a), true) : false) || ...);
  return flags;
}

}  // namespace
}  // namespace granlab
