// Grain radius distribution (docs/physics.md, Grains): Gaussian with mean
// R_av and standard deviation sigma = delta R_av, truncated to
// [R_av - sigma, R_av + sigma] by rejection, so
// delta = (Rmax - Rmin)/(Rmax + Rmin). delta = 0 is monodisperse and draws no
// random numbers.
#pragma once

#include "dem/rng.h"

namespace granlab {

inline double sample_radius(double r_av, double delta, Rng& rng) {
  if (delta <= 0.0) return r_av;
  for (;;) {
    const double z = rng.normal();
    if (z >= -1.0 && z <= 1.0) return r_av * (1.0 + delta * z);
  }
}

}  // namespace granlab
