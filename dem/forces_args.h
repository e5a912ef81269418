// What the ISA-specific force pass sees: raw pointers and scalars only (see
// forces_simd.h for why), and the scene's Features as bits (feature_bits).
#pragma once

#include <cstddef>
#include <cstdint>

#include "dem/contact_model.h"

namespace granlab {

enum ForceFlags : unsigned {
  kOverlapExceeded = 1u,
  kCoincidentCentres = 2u,
};

struct PairKernelArgs {
  const double *x, *y, *vx, *vy, *r, *omega;  // omega: rotation only
  double* history;                            // tangential only
  const double *eta, *pair_w;                 // tsuji / weighted only
  const std::int32_t *pair_i, *pair_j;  // State::pairs' columns
  const double *pair_shift, *pair_sumr, *pair_sqrt_reff;
  std::size_t pair_count;
  double* out_fx;  // per pair: force on j
  double* out_fy;
  double* out_ft;  // per pair: tangential force f (rotation with tangential only)
  ContactLaw law;
  double dt, overlap_limit;
};

// Pass 1 compiled for x86-64-v4 with 512-bit vectors (forces_avx512.cc).
// Only call it when avx512_kernel_usable() is true. Returns ForceFlags.
unsigned pair_forces_pass1_avx512(unsigned bits, const PairKernelArgs& a);
// Built into this binary and supported by this CPU and OS.
bool avx512_kernel_usable();
// The same pass compiled for x86-64-v3 (AVX2, 256-bit; forces_avx2.cc), for
// CPUs without AVX-512. Only call it when avx2_kernel_usable() is true.
unsigned pair_forces_pass1_avx2(unsigned bits, const PairKernelArgs& a);
bool avx2_kernel_usable();

}  // namespace granlab
