// The rows a picture is drawn from: one job's state, cycle, snapshot and job
// rows (the output contract of dem/records_json.h and
// snapshot_json.h), read from a `granlab-worker run --json` file or fetched
// from the server (commands.cc). Pictures never depend on where rows came
// from.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dem/snapshot.h"
#include "common/status.h"

namespace granlab::plot {

struct JobRows {
  std::vector<nlohmann::json> states;   // by index
  std::vector<nlohmann::json> cycles;   // by cycle
  std::optional<nlohmann::json> job;    // the final "job" row, once the job is done
  std::vector<SnapshotRecord> snapshots;  // by state index
  std::optional<nlohmann::json> scene;  // canonical scene: the "scene" row of a standalone run
};

// One row per line; a line that is not a JSON object of a known type is an
// error naming the file and line.
Result<JobRows> read_run_file(const std::string& path);
// Sorts and files one row (as read from anywhere) into `rows`.
Status add_row(JobRows& rows, const nlohmann::json& row, const std::string& where);
void sort_rows(JobRows& rows);

// The cycle whose numbers stand for the job: the limit cycle if the job
// reached one, else the last stored cycle (as the server's v_job_summary).
const nlohmann::json* summary_cycle(const JobRows& rows);

// A number from a row, NaN when missing or null (a failed fit).
double num(const nlohmann::json& row, const char* key);

}  // namespace granlab::plot
