// Verlet pair list built from a cell grid, O(N) also at the size ratio 5.7 of
// delta = 0.7 (docs/physics.md, Numerically hard cases). Pairs carry everything
// the force loop needs that is constant between rebuilds; the tangential
// history of every pair still in contact is carried across rebuilds and across
// the spatial re-sorting of particles.
#pragma once

#include <cstdint>
#include <vector>

#include "dem/state.h"

namespace granlab {

struct PairListParams {
  double width = 0;        // periodic period in x
  double skin = 0;         // list cutoff is R_i + R_j + skin
  double max_radius = 0;   // largest particle radius (sets the cell size)
  bool clumps = false;     // skip pairs of the same body
  bool tangential = false; // carry history
  bool reorder = true;     // re-sort sample particles/bodies by cell at rebuilds
};

// Buffers reused from one rebuild to the next (no allocation per rebuild once
// they have grown); their contents never outlive a call.
struct PairListScratch {
  struct OldContact {
    std::int32_t i, j;
    double xs;
  };
  std::vector<OldContact> old;
  std::vector<int> key, cell, start, fill;
  std::vector<std::int32_t> order, inverse, items;
  std::vector<double> tmp;
  std::vector<std::int64_t> tmp_id;
  std::vector<Pair> row;
};

// Rebuilds s.pairs (and s.history) for the current positions. Wraps x into
// [0, width) first, optionally re-sorts the sample range along the cell
// order, and carries over the history of pairs that exist before and after.
void rebuild_pairs(State& s, const PairListParams& prm, PairListScratch& scratch);

// Recomputes s.row_start from s.pairs (after a restore).
void index_rows(State& s);

}  // namespace granlab
