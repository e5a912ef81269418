// The study's packing (docs/physics.md, Packing and pistons), built over
// System's public interface: System::build composes these.
#pragma once

#include "common/status.h"
#include "dem/scene.h"
#include "dem/system.h"

namespace granlab {

// A ballistic deposit in the scene's box, trimmed at the lowest point of its
// surface, with a bottom and a top piston slab (group 1 and 2). Clumps are
// deposited as their circumscribed disks, each with a random orientation.
Result<Layout> deposit_layout(const Scene& scene);

// Closes the voids a deposit of circumscribed disks leaves between clumps,
// frictionless, until both pistons carry sigma_unload; all at rest at the end,
// with the scene's law back in force.
Status close_clump_voids(System& sys);

}  // namespace granlab
