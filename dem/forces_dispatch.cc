// CPU checks for the vector force passes, compiled for baseline x86-64 (the
// passes are in forces_avx512.cc and forces_avx2.cc, compiled for x86-64-v4
// and x86-64-v3).
#include "dem/forces_args.h"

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

bool avx2_kernel_usable() {
#if defined(GRANLAB_AVX2_KERNEL) && defined(__x86_64__)
  // x86-64-v3 = AVX, AVX2, BMI1/2, F16C, FMA, LZCNT, MOVBE; the runtime also
  // checks that the OS saves the YMM state. F16C and MOVBE are not names
  // clang's builtin knows, and every CPU with AVX2 + FMA + BMI2 has them.
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi") &&
         __builtin_cpu_supports("bmi2");
#else
  return false;
#endif
}

}  // namespace granlab
