// A picture's worth of one state: where every particle is, how big, which
// part of the box it belongs to, and the force on every contact. The
// protocol takes one at the deposit, at each cycle's final loading state and
// at each cycle's last state (the first of the next cycle), so the first and
// final loading states of the first and the last cycle are always there,
// whether the job stops at a fixed count or when it becomes stationary.
//
// Plain data, no I/O: snapshot_json.h gives its JSON form (the "snapshot" row
// of the output contract), the worker streams it and the store keeps it.
// Format 2 carries what an export to ParaView or OVITO needs beside the
// picture: positions, forces and overlaps to float precision, velocities,
// spins, each contact's overlap and sliding flag (decided at full precision
// here, where the rounding cannot blur |f_t| = mu f_n), and each grain's
// contact count and rattler flag as measure() counts them. Format 1 rows
// (older workers) hold the picture only: the extra vectors are empty.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "dem/measure.h"
#include "dem/system.h"

namespace granlab {

struct SnapshotRecord {
  int format = 2;              // 1: picture only (positions 1e-4 Rmax, forces 4 digits)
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
  std::vector<double> vx, vy;         // m/s (format 2)
  std::vector<double> spin;           // rad/s, the body's; 0 without rotation (format 2)
  // Per sample grain (body; pistons have none), format 2.
  std::vector<std::int32_t> grain_contacts;  // as Z counts them (piston contacts included)
  std::vector<std::uint8_t> grain_rattler;   // 1: fewer than 2 contacts after rattler removal
  // Per contact (touching neighbour pair, particle indices i < j).
  std::vector<std::int32_t> ci, cj;
  std::vector<double> fn, ft;         // N: normal force magnitude and tangential f (F_s on j = -f t)
  std::vector<double> overlap;        // m, R_i + R_j - d; 0 for a tangency (format 2)
  std::vector<std::uint8_t> sliding;  // 1: at_coulomb_limit(f_n, f_t, mu), fabric.h (format 2)
};

// `m` is the measure of the same state: its per-grain contact counts and
// rattler flags.
SnapshotRecord take_snapshot(const System& sys, const StateMeasure& m, int cycle, std::int64_t index, bool load,
                             std::string label);

}  // namespace granlab
