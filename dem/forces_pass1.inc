// The body of the vectorised first pass of the force loop, included once by
// forces_avx512.cc and once by forces_avx2.cc, each compiled for its ISA
// (worker/CMakeLists.txt). The includer defines GRANLAB_PASS1_NAME, the
// entry's name, and GRANLAB_PASS1_VECTOR when the compiler can target the
// ISA; otherwise the entry returns 0 and the dispatch never picks it.
#include "dem/forces_args.h"

#if defined(GRANLAB_PASS1_VECTOR)
#include "dem/forces_simd.h"
#endif

namespace granlab {

#if defined(GRANLAB_PASS1_VECTOR)
unsigned GRANLAB_PASS1_NAME(unsigned bits, const PairKernelArgs& a) {
  return pass1_dispatch(bits, a);
}
#else
unsigned GRANLAB_PASS1_NAME(unsigned, const PairKernelArgs&) { return 0; }
#endif

}  // namespace granlab
