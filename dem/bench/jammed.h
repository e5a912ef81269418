// A jammed reference configuration for benchmarks and the LAMMPS comparison:
// deposition (docs/physics.md, Packing and pistons), then homogeneous uniaxial
// compression steps with Cundall damping until the mean overlap reaches a
// target fraction of R_i + R_j (about 1-2%; granlab-bench's default is 1.5%).
#pragma once

#include <functional>
#include <string>

#include "dem/system.h"

namespace granlab::bench {

struct JamResult {
  Layout layout;  // positions, radii, groups; zero velocities
  double mean_overlap = 0, max_overlap = 0;
  std::int64_t steps = 0;
  double seconds = 0;
};

Result<JamResult> jam(const Scene& scene, double target_mean_overlap,
                      const std::function<void(const std::string&)>& progress = {});

}  // namespace granlab::bench
