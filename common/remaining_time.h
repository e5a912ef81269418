// Remaining wall time of a protocol run, from the wall time of its states.
//
// A cycle's cost is U-shaped over its states: the states near zero stress, at
// the start of loading and the end of unloading, relax slowest (at full size
// the first and last tenth of a cycle take ~half its steps). A mean over the
// states so far therefore over-estimates by several times early in a cycle.
// So: once a cycle is complete, it is the model — the rest of the current
// cycle costs what the previous cycle cost from the same state on, and each
// later cycle what the whole previous one cost. In the first cycle there is
// no model yet: the lower of the mean of the last ten states and the mean
// since the start (the first is right early on, the second in the slow
// unloading tail), times the states left.
// Used by `granlab-worker run` (progress line) and the server (job ETA).
#pragma once

#include <cstdint>
#include <vector>

namespace granlab {

struct RunWalls {
  int cycles_planned = 0;         // <= 0: length unknown (until_stationary)
  double states_per_cycle = 0;    // estimate: 2 eps_max / strain_step
  int cycle = 0;                  // cycle of the last state (1-based)
  std::vector<double> current;    // wall time of each state of that cycle so far
  std::vector<double> previous;   // of each state of the cycle before; empty if unknown
};

// Seconds left, or a negative number when it cannot be told yet.
double remaining_wall_s(const RunWalls& w);

}  // namespace granlab
