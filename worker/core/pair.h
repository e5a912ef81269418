// One entry of the neighbour list, shared by the list, the force kernels and
// the measurements.
#pragma once

#include <cstdint>

namespace granlab {

// One neighbour pair (i < j), valid between list rebuilds. `shift` is the
// periodic image offset added to x_j - x_i, fixed at build time because
// positions are only wrapped at rebuilds.
struct Pair {
  std::int32_t i, j;
  double shift;
  double sumr;       // R_i + R_j
  double sqrt_reff;  // sqrt(R_i R_j / (R_i + R_j))
};

}  // namespace granlab
