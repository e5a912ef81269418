// One entry of the neighbour list, shared by the list, the force kernels and
// the measurements.
#pragma once

#include <cmath>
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

// The separation d = r_j - r_i of a listed pair (j's image) and its overlap
// R_i + R_j - |d|, from any arrays with x, y (particles of the list).
struct PairSeparation {
  double dx, dy;
  double d2() const { return dx * dx + dy * dy; }
  double overlap(double sumr) const { return sumr - std::sqrt(d2()); }
};
template <class Particles>
PairSeparation separation(const Particles& p, const Pair& pr) {
  return {p.x[pr.j] - p.x[pr.i] + pr.shift, p.y[pr.j] - p.y[pr.i]};
}

}  // namespace granlab
