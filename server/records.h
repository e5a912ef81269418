// Messages name the key ("key 'eps_yy' is missing"); callers prefix the
// request field ("json: ", "job_json: ").
//
// Worker reports arrive as the JSON rows of the protocol's output contract
// (dem/records_json.h). Before anything is stored, each row is parsed
// and checked here: the right "type", an index matching the request, every
// column the store keeps (dem/row_fields.h's kColumn keys) present with the
// right JSON type. A malformed or
// truncated row is rejected with a message naming the key, so it can never
// half-land in the store.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "common/status.h"

namespace granlab::server {

// The columns of table `states` (plus its histograms), taken from a state row.
struct StateColumns {
  std::int64_t idx = 0;
  int cycle = 0;
  std::string phase;  // "load" | "unload"
  std::optional<double> eps_yy, sigma_yy_mpa, sigma_xx_mpa, sigma_xx_lw_mpa, coordination, coordination_no_rattlers,
      porosity, entropy, mean_overlap, max_overlap;
  std::int64_t steps = 0;
  bool converged = false;
  double wall_s = 0;
  std::string angle_counts_json;    // JSON array of counts
  std::string overlap_counts_json;  // JSON array of counts
};

// The columns of table `cycles`.
struct CycleColumns {
  int cycle = 0;
  std::optional<double> mu_m, cohesion_mpa, mu_m_c0, k_final_mpa, k0_mpa, a_mpa, alpha, coordination, porosity,
      entropy;
  bool complete = false, stationary = false;
};

// What the store keeps of the final "job" row.
struct JobColumns {
  int cycles = 0;
  std::optional<std::int64_t> limit_cycle;
  std::int64_t states = 0;
  double wall_s = 0;
};

// What the store keeps apart from a snapshot row's JSON.
struct SnapshotColumns {
  std::int64_t idx = 0;
  int cycle = 0;
  std::string label;
};

// `expected_index` is ReportRequest.index: it must equal the row's "index"
// (states) or "cycle" (cycles).
Result<StateColumns> parse_state_row(std::string_view json, std::int64_t expected_index);
Result<CycleColumns> parse_cycle_row(std::string_view json, std::int64_t expected_index);
Result<JobColumns> parse_job_row(std::string_view json);
// The whole row is checked (dem/snapshot_json.h), index = the state's index.
Result<SnapshotColumns> parse_snapshot_row(std::string_view json, std::int64_t expected_index);

// The inverse of parse_state_row for the columns (used by tests and tables):
// the stored columns rendered as a JSON object with the row's key names.
std::string state_columns_json(const StateColumns& c);

}  // namespace granlab::server
