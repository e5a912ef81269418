// The force loop split in two passes for wide SIMD (AVX-512 here):
//
//   pass 1 (pair_forces_pass1, this header): the contact law for every listed
//     pair independently — gathers, no scatter, touching is a mask — which
//     the compiler vectorises under `#pragma omp simd`;
//   pass 2 (pair_forces_pass2, forces.h): per-pair forces added to the grains
//     row by row in exactly the order of the fused loop.
//
// The contact law is the model's (contact_model.h), as in compute_pair_forces,
// with the same summation order and no FMA contraction (-ffp-contract=off), so both kernels give the same bits
// (tests/dem/test_force_kernels.cc). This header is included only by the
// ISA-specific translation units (forces_avx512.cc, forces_avx2.cc); its template sits in an
// anonymous namespace so no instantiation compiled for a wider ISA can be
// merged by the linker into code that runs on any x86-64. It therefore sees
// raw pointers only, never std::vector (whose out-of-line members could be).
#pragma once

#include <cmath>
#include <cstdint>

#include "dem/contact_model.h"
#include "dem/forces_args.h"

namespace granlab {
namespace {

template <Features F>
unsigned pair_forces_pass1(const PairKernelArgs& a) {
  using M = ModelFor<F, CoulombSelect>;  // no lane may branch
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
  const ContactLaw law = a.law;
  const double dt = a.dt;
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
    const ContactKinematics kin{nx, ny, xi, std::sqrt(xi) * psqrt_reff[k], vx[j] - vx[i], vy[j] - vy[i],
                                F.rotation ? om[i] * r[i] + om[j] * r[j] : 0.0};
    double xs = F.tangential ? hist[k] : 0.0;
    const PairForce pf = M::evaluate(law, dt, kin, xs, F.tsuji ? eta[k] : 0.0, F.weighted ? pw[k] : 1.0);
    if constexpr (F.tangential) hist[k] = touch ? xs : 0.0;  // contact open: history is removed
    if constexpr (F.rotation && F.tangential) oft[k] = touch ? pf.f : 0.0;
    ofx[k] = touch ? pf.fx : 0.0;
    ofy[k] = touch ? pf.fy : 0.0;
  }
  return (over ? 1u : 0u) | (coincident ? 2u : 0u);
}

// The entry for a scene's Features as bits (feature_bits), so that the
// dispatch needs no inline function of a type shared with other translation
// units.
inline unsigned pass1_dispatch(unsigned bits, const PairKernelArgs& a) {
  return visit_feature_bits(bits, [&]<Features F>() { return pair_forces_pass1<F>(a); });
}

}  // namespace
}  // namespace granlab
