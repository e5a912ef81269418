// The "snapshot" row of the output contract (see snapshot.h for which states
// have one). Columnar arrays keep a 10^4-grain row near 0.5 MB:
//
//   {"type":"snapshot","cycle":c,"index":i,"phase":"load"|"unload","label":"start"|"final_load"|"end",
//    "length_unit_m":Rmax,"width":W,"face_bottom":…,"face_top":…,"particles_per_body":1|3,
//    "x":[…],"y":[…],"r":[…],"group":[0|1|2,…],
//    "force_unit_n":F,"ci":[…],"cj":[…],"fn":[…],"ft":[…]}
//
// Lengths are in units of Rmax rounded to 1e-4 Rmax (far below a pixel of
// any picture); forces are in units of force_unit_n (the mean |F_n|) with 4
// significant digits. The row is for looking at, not for restarting: the
// checkpoint holds the exact state.
#pragma once

#include <nlohmann/json.hpp>

#include "dem/snapshot.h"
#include "common/status.h"

namespace granlab {

nlohmann::json to_json(const SnapshotRecord& s);

// The inverse, in SI units again. Checks shapes (every per-particle and
// per-contact array the same length, indices in range, groups 0..2, finite
// numbers) and names the first bad key.
Result<SnapshotRecord> snapshot_from_json(const nlohmann::json& j);

}  // namespace granlab
