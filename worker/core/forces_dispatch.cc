// CPU check for the AVX-512 force pass, compiled for baseline x86-64 (the
// pass itself is in forces_avx512.cc, compiled for x86-64-v4).
#include "core/forces_args.h"

namespace granlab {

bool avx512_kernel_usable() {
#if defined(GRANLAB_AVX512_KERNEL) && defined(__x86_64__)
  // x86-64-v4 = AVX512 F, BW, CD, DQ, VL; libgcc also checks that the OS
  // saves the ZMM state (XCR0).
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl");
#else
  return false;
#endif
}

}  // namespace granlab
