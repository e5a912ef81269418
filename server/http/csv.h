// CSV lines for the API's ?format=csv: a header of column names, then one
// line per row. RFC 4180 quoting; null is an empty cell, booleans
// true/false, numbers in their shortest round-trip form, nested objects
// (a sweep's spec, a job's scene) as their JSON text.
#pragma once

#include <string>
#include <vector>

#include "server/http/queries.h"

namespace granlab::server::http {

std::string csv_line(const std::vector<std::string>& cells);
std::string csv_row(const std::vector<std::string>& columns, const Json& row);

}  // namespace granlab::server::http
