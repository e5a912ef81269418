// The GetTable tables.
//
// "mohr" and "bulk": one row per parameter point (mu, polydispersity,
// angularity, rotation), sorted by it, with jobs_done / jobs_total and the
// mean and sample standard deviation over the point's finished seeds of
// mu_m, cohesion_mpa, k_final_mpa, alpha, coordination, porosity, entropy,
// limit_cycle and the anisotropies a_c, a_n, a_t (each job contributes its limit cycle's values, or its last
// cycle's when no limit was reached; see v_job_summary). Both tables have the
// same columns; "mohr" lists the Mohr quantities first, "bulk" the bulk
// modulus ones. A std of fewer than two values, or a mean of none, is "".
//
// "cycles" and "states": the raw rows of a sweep or a job with the job's
// parameters, in job and index order.
#pragma once

#include <string>

#include "server/store.h"

namespace granlab::server {

// Names accepted by build_table, for error messages.
constexpr const char* kTableNames = "mohr, bulk, cycles, states";

// The shortest text that reads back as the same double (table cells).
std::string fmt_double(double v);

// `page` pages the raw tables (cycles, states); the summaries come whole.
Result<TableData> build_table(Store& store, const std::string& table, std::int64_t sweep_id, std::int64_t job_id,
                              const PageRequest& page = {});

}  // namespace granlab::server
