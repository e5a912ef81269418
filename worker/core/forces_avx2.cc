// The vectorised first pass of the force loop for CPUs without AVX-512,
// compiled with -march=x86-64-v3 (worker/CMakeLists.txt) when the compiler
// can; otherwise GRANLAB_AVX2_KERNEL is undefined and this kernel is absent.
// FMA is available at v3 but -ffp-contract=off keeps the scalar loop's bits.
#include "core/forces_args.h"

#if defined(GRANLAB_AVX2_KERNEL)
#include <utility>

#include "core/forces_simd.h"
#endif

namespace granlab {

#if defined(GRANLAB_AVX2_KERNEL)
unsigned pair_forces_pass1_avx2(unsigned bits, const PairKernelArgs& a) {
  return pass1_dispatch(bits, a, std::make_integer_sequence<unsigned, 16>{});
}
#else
unsigned pair_forces_pass1_avx2(unsigned, const PairKernelArgs&) { return 0; }
#endif

}  // namespace granlab
