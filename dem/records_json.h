// JSON forms of the protocol's records: the contract the worker streams, the
// store keeps and scripts read. Stresses in MPa, angles in degrees.
// A fit that failed is null with a "<name>_error" reason, never a number.
// Wall-time fields are named wall_s so comparisons can drop them.
// Every key is one of dem/row_fields.h's table, which says what it means.
#pragma once

#include <nlohmann/json.hpp>

#include "dem/protocol.h"

namespace granlab {

nlohmann::json to_json(const StateRecord& r);
nlohmann::json to_json(const CycleRecord& r);
nlohmann::json to_json(const JobRecord& r);
// The first row of `granlab-worker run --json`: the canonical scene and its
// hash, so that a file of rows says what it is the rows of.
nlohmann::json scene_row(const Scene& sc);

}  // namespace granlab
