// The vectorised first pass of the force loop, compiled with
// -march=x86-64-v4 -mprefer-vector-width=512 (worker/CMakeLists.txt) when the
// compiler can; otherwise GRANLAB_AVX512_KERNEL is undefined and the scalar
// kernel is the only one.
#include "core/forces_args.h"

#if defined(GRANLAB_AVX512_KERNEL)
#include <utility>

#include "core/forces_simd.h"
#endif

namespace granlab {

#if defined(GRANLAB_AVX512_KERNEL)
unsigned pair_forces_pass1_avx512(unsigned bits, const PairKernelArgs& a) {
  return pass1_dispatch(bits, a, std::make_integer_sequence<unsigned, 16>{});
}
#else
unsigned pair_forces_pass1_avx512(unsigned, const PairKernelArgs&) { return 0; }
#endif

}  // namespace granlab
