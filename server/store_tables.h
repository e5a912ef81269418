// Read-only queries: the tables (GetTable, the dashboard's summaries), a
// job's JSON rows (GetRows) and, for tests and diagnostics, any SELECT.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/status.h"
#include "server/store_db.h"
#include "server/store_sweeps.h"

namespace granlab::server {

// A query result as text cells; NULL becomes "".
struct TableData {
  std::vector<std::string> columns;
  std::vector<std::vector<std::string>> rows;
  PageEnd end;
};

// One row of v_job_summary.
struct JobSummary {
  std::int64_t job_id = 0;
  JobState status = JobState::kQueued;
  double mu = 0, polydispersity = 0, angularity = 0;
  bool rotation = true;
  std::int64_t seed = 0;
  std::optional<double> mu_m, cohesion_mpa, k_final_mpa, alpha, coordination, porosity, entropy, limit_cycle;
  std::optional<double> a_c, a_n, a_t;  // at the summary cycle's final loading state
};

class TableStore {
 public:
  explicit TableStore(Database& db) : db_(db) {}

  Result<std::vector<JobSummary>> job_summaries(std::int64_t sweep_id, std::int64_t job_id);
  // "states" or "cycles" raw rows (with the job's parameters) of a sweep or job.
  // Keyed by (job_id, idx or cycle).
  Result<TableData> raw_rows(const std::string& kind, std::int64_t sweep_id, std::int64_t job_id,
                             const PageRequest& page = {});
  // A job's reported JSON rows (GetRows): kind "state" | "cycle" |
  // "snapshot" | "job"; index -1 = all (snapshots then without json).
  struct JsonRow {
    std::int64_t index = 0;
    int cycle = 0;
    std::string label, json;
  };
  // Keyed by the row's index (after1).
  Result<std::vector<JsonRow>> json_rows(std::int64_t job_id, const std::string& kind, std::int64_t index,
                                         const PageRequest& page = {}, PageEnd* end = nullptr);
  // Any read-only SELECT, as text (tests, diagnostics).
  Result<TableData> query(const std::string& sql);
  // The stored checkpoint of a job (tests, diagnostics).
  Result<std::optional<std::pair<std::int64_t, std::string>>> checkpoint_of(std::int64_t job_id);

 private:
  Database& db_;
};

}  // namespace granlab::server
