// Sweeps and their jobs: submit, read, list, cancel. A job is shared by every
// sweep that asks for the same scene and physics version (de-duplication).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/job_state.h"
#include "common/status.h"
#include "common/version.h"
#include "server/store_db.h"

namespace granlab::server {

// Numbers equal granlab.v1.JobStatus; the store writes the lower-case names
// (common/job_state.h, shared with the CLI).
using granlab::JobState;
using granlab::job_state_name;
using granlab::parse_job_state;

// One job of a sweep as expanded and validated by the service.
struct NewJob {
  std::string scene_json;  // Scene::canonical()
  std::string scene_hash;  // Scene::hash()
  std::int64_t seed = 1;
  double mu = 0, polydispersity = 0, angularity = 0;
  bool rotation = true;
  int cycles_planned = 1;   // cycles, or max_cycles when until_stationary
  bool until_stationary = false;
  double states_per_cycle = 1;  // rough estimate, for the ETA only
};

struct SubmitResult {
  std::int64_t sweep_id = 0;
  int jobs = 0;
  int known = 0;    // identical job already queued, running or done: reused as is
  int revived = 0;  // identical job that had failed or been cancelled: reused and requeued
};

struct SweepRow {
  std::int64_t id = 0;
  std::string name, owner;
  std::int64_t owner_id = 0;
  std::string spec_json;  // the SweepSpec in protobuf JSON form
  std::string code_version, created_at;
  int jobs = 0, queued = 0, running = 0, done = 0, failed = 0, cancelled = 0;
};

struct JobRow {
  std::int64_t id = 0;
  std::int64_t sweep_id = 0;  // the sweep asked about, else the job's first sweep
  std::string scene_json, scene_hash;
  std::string physics_version;  // what determines its numbers: the de-duplication and lease key
  std::string code_version;     // provenance: the server build that queued it
  std::string worker_build;     // provenance: the build of the worker that holds or last held it
  std::int64_t seed = 0;
  double mu = 0, polydispersity = 0, angularity = 0;
  bool rotation = true;
  JobState status = JobState::kQueued;
  int attempts = 0;
  std::string worker_host;
  std::int64_t states_done = 0;
  int cycle = 0;  // cycle of the latest state
  int cycles_planned = 0;
  bool until_stationary = false;
  std::string error;
  std::optional<double> eps_yy, sigma_yy_mpa;  // latest state
  double wall_s = 0;   // job row's wall_s when done, else the sum over stored states
  double eta_s = -1;   // remaining wall time estimate, -1 if unknown (common/remaining_time.h)
  double states_per_cycle = 0;  // estimate, for the ETA
  std::int64_t changed_seq = 0;
};

struct JobFilter {
  std::int64_t sweep_id = 0;                // 0: any sweep
  std::optional<std::int64_t> owner_id;     // only jobs in sweeps of this user
  std::optional<JobState> status;
  std::int64_t changed_after = 0;           // only jobs whose changed_seq is larger
};

class SweepStore {
 public:
  explicit SweepStore(Database& db) : db_(db) {}

  // One transaction: the sweep, its new jobs, links to reused identical jobs
  // (same scene hash and physics version). The sweep and its new jobs
  // record `build` (the submitting server's) as their code_version.
  Result<SubmitResult> submit_sweep(std::int64_t owner_id, const std::string& name, const std::string& spec_json,
                                    const std::string& physics_version, const std::vector<NewJob>& jobs,
                                    const std::string& build = kGitDescribe);
  Result<std::optional<SweepRow>> get_sweep(std::int64_t id);
  Result<std::vector<SweepRow>> list_sweeps(std::optional<std::int64_t> owner_id, const PageRequest& page = {},
                                            PageEnd* end = nullptr);
  Result<std::optional<JobRow>> get_job(std::int64_t id, std::int64_t context_sweep = 0);
  Result<std::vector<JobRow>> list_jobs(const JobFilter& f, const PageRequest& page = {}, PageEnd* end = nullptr);
  // The sweeps that contain the job, as (sweep id, owner user id), by sweep id.
  Result<std::vector<std::pair<std::int64_t, std::int64_t>>> job_sweeps(std::int64_t job_id);
  // Withdraws the sweep's claim on its queued and running jobs; returns how
  // many claims were withdrawn. A job is marked cancelled only once no sweep
  // of anyone still claims it, so one user cannot stop another's shared
  // (de-duplicated) job. A running job's worker learns it from its next
  // Heartbeat.
  Result<int> cancel_sweep(std::int64_t sweep_id, const std::string& by);
  // The same for one job: the claims of `owner_id`'s sweeps, or of every
  // sweep when owner_id is empty (an admin's cancel).
  Result<int> cancel_job(std::int64_t job_id, std::optional<std::int64_t> owner_id, const std::string& by);

 private:
  Database& db_;
};

// The sweeps that contain the job, as (sweep id, owner user id), by sweep id,
// on any connection to the store (the dashboard's read-only ones too).
Result<std::vector<std::pair<std::int64_t, std::int64_t>>> sweeps_of_job(Db& db, std::int64_t job_id);

}  // namespace granlab::server
