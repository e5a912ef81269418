// The vectorised first pass of the force loop, compiled with
// -march=x86-64-v4 -mprefer-vector-width=512 (worker/CMakeLists.txt) when the
// compiler can; otherwise GRANLAB_AVX512_KERNEL is undefined and the scalar
// kernel is the only one.
#define GRANLAB_PASS1_NAME pair_forces_pass1_avx512
#if defined(GRANLAB_AVX512_KERNEL)
#define GRANLAB_PASS1_VECTOR 1
#endif
#include "dem/forces_pass1.inc"
