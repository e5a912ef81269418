// The vectorised first pass of the force loop for CPUs without AVX-512,
// compiled with -march=x86-64-v3 (worker/CMakeLists.txt) when the compiler
// can; otherwise GRANLAB_AVX2_KERNEL is undefined and this kernel is absent.
// FMA is available at v3 but -ffp-contract=off keeps the scalar loop's bits.
#define GRANLAB_PASS1_NAME pair_forces_pass1_avx2
#if defined(GRANLAB_AVX2_KERNEL)
#define GRANLAB_PASS1_VECTOR 1
#endif
#include "dem/forces_pass1.inc"
