// The "snapshot" row of the output contract (see snapshot.h for which states
// have one). Columnar arrays keep a 10^4-grain row near 1.5 MB:
//
//   {"type":"snapshot","format":2,"cycle":c,"index":i,"phase":"load"|"unload",
//    "label":"start"|"final_load"|"end","length_unit_m":Rmax,"width":W,"face_bottom":…,"face_top":…,
//    "particles_per_body":1|3,"x":[…],"y":[…],"r":[…],"group":[0|1|2,…],"vx":[…],"vy":[…],"spin":[…],
//    "grain_contacts":[…],"grain_rattler":[0|1,…],
//    "force_unit_n":F,"ci":[…],"cj":[…],"fn":[…],"ft":[…],"overlap":[…],"sliding":[0|1,…]}
//
// Format 2: lengths (x, y, r, overlap) in units of Rmax and forces in units
// of force_unit_n (the mean |F_n|), both to 9 significant digits (a float's
// precision); vx, vy (m/s) and spin (rad/s) to 7. Format 1 (no "format"
// key; older workers) has no velocities, spins, overlaps, sliding flags or
// grain counts, lengths rounded to 1e-4 Rmax and forces to 4 digits. Either
// is for looking at and exporting, not for restarting: the checkpoint holds
// the exact state.
#pragma once

#include <nlohmann/json.hpp>

#include "dem/snapshot.h"
#include "common/status.h"

namespace granlab {

// In the record's format (1 rounds as format 1 rows were rounded).
nlohmann::json to_json(const SnapshotRecord& s);

// The inverse, in SI units again. Checks shapes (every per-particle and
// per-contact array the same length, indices in range, groups 0..2, finite
// numbers) and names the first bad key.
Result<SnapshotRecord> snapshot_from_json(const nlohmann::json& j);

}  // namespace granlab
