// Sequential ballistic deposition (docs/physics.md, Packing and pistons;
// Visscher–Bolsterli): geometric, frictionless, no dynamics. Each disk starts
// at a random x above the pile,
// falls vertically until it touches a disk or the floor (y = 0), then rolls
// downhill over what it touches until it rests supported by two disks, a disk
// and the floor, or the floor. x is periodic with period `width`.
// Deterministic for a given Rng state.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "dem/rng.h"
#include "common/status.h"

namespace granlab {

struct DepositionInput {
  double width = 0;        // periodic period in x, m
  double height = 0;       // stop when the pile reaches this height, m
  std::int64_t max_grains = 1000000;  // fail (not truncate) beyond this count
  // Draws the next disk radius (m). Called once per attempted disk, in order.
  std::function<double(Rng&)> next_radius;
};

struct Deposit {
  std::vector<double> x, y, r;  // centres in [0, width) x [r, ...), radii
  // Per disk: indices of its supports (-1 = floor, -2 = none); a resting disk
  // has two supports, or one support that is the floor.
  std::vector<std::int32_t> support_a, support_b;
};

// Deposits until the first disk that comes to rest with its top (y + r) above
// `height`; that disk is not kept.
Result<Deposit> deposit(const DepositionInput& in, Rng& rng);

}  // namespace granlab
