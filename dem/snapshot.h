// A picture's worth of one state: where every particle is, how big, which
// part of the box it belongs to, and the force on every contact. The
// protocol takes one at the deposit, at each cycle's final loading state and
// at each cycle's last state (the first of the next cycle), so the first and
// final loading states of the first and the last cycle are always there,
// whether the job stops at a fixed count or when it becomes stationary.
//
// Plain data, no I/O: records_json.h gives its JSON form (the "snapshot" row
// of the output contract), the worker streams it and the store keeps it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "dem/system.h"

namespace granlab {

struct SnapshotRecord {
  int cycle = 0;
  std::int64_t index = 0;      // the state's index across the job
  std::string label;           // "start" | "final_load" | "end"
  bool load = true;            // the state's phase is loading
  double width = 0;            // periodic width W, m
  double face_bottom = 0, face_top = 0;  // piston inner faces, m
  double r_max = 0;            // m, the unit the JSON form uses for lengths
  // Per particle (collision disk; a clump is three consecutive particles).
  std::vector<double> x, y, r;        // m; x wrapped into [0, W)
  std::vector<std::uint8_t> group;    // 0 sample, 1 bottom piston, 2 top piston
  int particles_per_body = 1;         // 3 for clumps
  // Per contact (overlapping neighbour pair, particle indices i < j).
  std::vector<std::int32_t> ci, cj;
  std::vector<double> fn, ft;         // N: normal force magnitude and tangential f (F_s on j = -f t)
};

SnapshotRecord take_snapshot(const System& sys, int cycle, std::int64_t index, bool load, std::string label);

}  // namespace granlab
