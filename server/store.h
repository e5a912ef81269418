// The SQLite store: every sweep, job, reported row, checkpoint and token.
//
// One file in WAL mode (readers never block the writer), synchronous=FULL (an
// acknowledged report survives a power cut: docs/architecture.md, Nothing is
// lost), busy_timeout for other processes (`granlab-server token add` while
// the server runs). The schema is versioned (table schema_version) and migrated
// forward at open; see schema.cc for the tables and views.
//
// Concurrency: one writer connection behind a mutex (SQLite has one writer
// anyway) and a small pool of reader connections for queries, so a big
// GetTable or a Watch poll never delays a worker's Report.
//
// Every mutation is one transaction: a report is stored, or nothing is. The
// store returns granlab::Status, a store fault classed by store_fault.h; the
// services map it to gRPC codes at the edge (rpc_core.cc to_grpc: a busy
// store UNAVAILABLE, a full one RESOURCE_EXHAUSTED, a damaged one DATA_LOSS,
// invalid input INVALID_ARGUMENT, a lost lease FAILED_PRECONDITION, the rest
// INTERNAL).
//
// Times are unix seconds (double) passed in by the caller, so tests can move
// the clock instead of sleeping.
#pragma once

#include <chrono>
#include <cstdint>
#include <limits>
#include <functional>
#include <map>
#include <memory>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <variant>
#include <string>
#include <vector>

#include "common/job_state.h"
#include "common/status.h"
#include "common/version.h"
#include "server/auth.h"
#include "server/records.h"

namespace granlab::server {

class Db;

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

// Who asks for a job, and how much of a checkpoint the reply may carry.
struct LeaseAsk {
  std::string worker_host, worker_id, leased_by;
  std::string physics_version;  // only jobs queued for it are leased
  std::string worker_build;     // recorded with the job

  std::size_t inline_checkpoint_bytes = 4u << 20;
};

// What group commit did since the store opened (for the operator's view).
struct GroupCommitStats {
  std::int64_t commits = 0, batches = 0, rows = 0;
  double commit_s = 0;       // wall time inside the write transactions
  double max_commit_s = 0;   // the slowest one
};

// A parsed reported row (records.h) and its JSON text, for Store::report_batch.
struct ReportRow {
  std::variant<StateColumns, CycleColumns, SnapshotColumns> columns;
  const std::string* json = nullptr;  // not owned: the request's
  std::int64_t key() const;           // state index, cycle number or pictured state index
  std::string what() const;           // "state 41", "cycle 3", "snapshot of state 40"
};

struct LeaseGrant {
  bool has_job = false;
  bool again = false;  // the same grant as before: the worker lost the first reply
  std::int64_t job_id = 0, lease_id = 0;
  std::string scene_json;
  std::string checkpoint;            // empty: start from scratch, or download it (checkpoint_bytes)
  std::int64_t checkpoint_bytes = 0;  // the stored checkpoint's size, 0 without one
  std::int64_t next_index = 0;
  int attempts = 0;
  std::string no_work;  // without a job: why, when jobs of other code versions are queued
};

// A job fails after this many leases per allowed attempt that expired
// before their first heartbeat (a worker that dies on every reply).
constexpr int kUnheardLeasesPerAttempt = 3;

struct ExpiryResult {
  int requeued = 0, failed = 0;
};

struct TokenInfo {
  std::int64_t id = 0;
  std::string name;
  Role role = Role::kUser;
  std::string created_at, last_used_at;
  std::string sha256_prefix;  // first 12 hex digits of the hash, to tell tokens apart
};

// A query result as text cells; NULL becomes "".
// One page of a listing, by key (keyset paging: stable while rows are
// added): rows whose key (k1, k2) comes after `after`, at most max_rows of
// them and, past the first, no more than about max_bytes. The default is
// everything (internal callers); the RPCs pass the server's page limits.
struct PageRequest {
  static constexpr std::int64_t kStart = std::numeric_limits<std::int64_t>::min();
  std::int64_t after1 = kStart, after2 = kStart;
  std::size_t max_rows = std::numeric_limits<std::size_t>::max();
  std::size_t max_bytes = std::numeric_limits<std::size_t>::max();
};
// Where a page ended: `more` when rows are left, from after (last1, last2).
struct PageEnd {
  bool more = false;
  std::int64_t last1 = 0, last2 = 0;
};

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

class Store {
 public:
  struct Options {
    int busy_timeout_ms = 5000;
  };
  static Result<std::unique_ptr<Store>> open(const std::string& path, Options opt);
  static Result<std::unique_ptr<Store>> open(const std::string& path) { return open(path, Options{}); }
  ~Store();

  // The clock a lease's expiry is checked against on every call that carries
  // it (the queue's, so that tests can move it; wall time until set).
  void set_lease_clock(std::function<double()> clock) { lease_clock_ = std::move(clock); }

  static int latest_schema_version();
  Result<int> schema_version();

  // --- users and tokens ---
  // Creates the user if needed and a new token for it; returns the token text
  // (shown once, never stored).
  Result<std::string> create_token(const std::string& name, Role role);
  // The identity of a token, or nullopt when it is unknown.
  Result<std::optional<Identity>> identify(std::string_view token);
  // The built-in admin "local" (loopback requests without a token).
  Result<Identity> local_admin();
  Result<int> delete_tokens_of(const std::string& name);
  Result<std::vector<TokenInfo>> list_tokens();

  // --- sweeps and jobs ---
  // One transaction: the sweep, its new jobs, links to reused identical jobs
  // (same scene hash and physics version). The sweep and its new jobs
  // record `build` (the submitting server's) as their code_version.
  Result<SubmitResult> submit_sweep(std::int64_t owner_id, const std::string& name, const std::string& spec_json,
                                    const std::string& physics_version, const std::vector<NewJob>& jobs, double now,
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
  Result<int> cancel_sweep(std::int64_t sweep_id, const std::string& by, double now);
  // The same for one job: the claims of `owner_id`'s sweeps, or of every
  // sweep when owner_id is empty (an admin's cancel).
  Result<int> cancel_job(std::int64_t job_id, std::optional<std::int64_t> owner_id, const std::string& by,
                         double now);

  // --- the queue's operations (see queue.h for the policy) ---
  // Leases the oldest queued job of the worker's physics version;
  // a worker that holds a job it never confirmed (no heartbeat, no row) gets
  // that grant again.
  Result<LeaseGrant> lease(const LeaseAsk& ask, std::int64_t lease_id, int lease_seconds, double now);
  // The checkpoint of a job under this lease (too large for the lease reply).
  Result<std::string> leased_checkpoint(std::int64_t job_id, std::int64_t lease_id);
  // Extends the lease; returns true when the job has been cancelled.
  Result<bool> heartbeat(std::int64_t job_id, std::int64_t lease_id, int lease_seconds, double now);
  // Rows of one job in one transaction, in order: all stored or none. A row
  // already stored (same kind and key) is skipped, so a resent or
  // overlapping batch is acknowledged and stores only its new rows. A
  // snapshot's state must be stored already or come earlier in the batch
  // (FailedPrecondition otherwise). An error names the row: "rows[3] ...".
  // Concurrent calls are committed together (group commit, below).
  Status report_batch(std::int64_t job_id, std::int64_t lease_id, const std::vector<ReportRow>& rows);
  GroupCommitStats group_commit_stats();
  // One-row batches.
  Status report_state(std::int64_t job_id, std::int64_t lease_id, const StateColumns& c, const std::string& json);
  Status report_cycle(std::int64_t job_id, std::int64_t lease_id, const CycleColumns& c, const std::string& json);
  Status report_snapshot(std::int64_t job_id, std::int64_t lease_id, const SnapshotColumns& c,
                         const std::string& json);
  Status store_checkpoint(std::int64_t job_id, std::int64_t lease_id, std::int64_t next_index, const std::string& data,
                          double now);
  Status complete(std::int64_t job_id, std::int64_t lease_id, const JobColumns& c, const std::string& job_json,
                  const std::string& profile_json, double now);
  Status fail(std::int64_t job_id, std::int64_t lease_id, const std::string& error, double now);
  // Requeues running jobs whose lease expired before `now` (attempts + 1,
  // rows past the last checkpoint deleted), or fails them after max_attempts.
  Result<ExpiryResult> expire_leases(double now, int max_attempts);
  // Requeues, without counting an attempt, the running jobs leased by the
  // given credential (the local pool on a clean shutdown: its workers have
  // checkpointed and exited).
  Result<int> release_leases(const std::string& leased_by);
  // Requeues one running job whose worker stopped after its last checkpoint
  // (Release RPC), without counting an attempt; rows past the checkpoint are
  // deleted as on expiry. A lease that is not the job's: FAILED_PRECONDITION.
  Status release(std::int64_t job_id, std::int64_t lease_id);
  // Deletes the running job's checkpoint and every row (its worker could not
  // resume and starts again under the same lease) and keeps `why` as the
  // job's error until it completes. A lease that is not the job's:
  // FAILED_PRECONDITION.
  Status drop_checkpoint(std::int64_t job_id, std::int64_t lease_id, const std::string& why);
  // Moves every running job's lease expiry to at least `until`. At start the
  // server gives workers that outlived its restart one lease period to get
  // their heartbeats through, instead of requeueing their jobs at once.
  Result<int> extend_running_leases(double until);

  // --- queries for tables and tests ---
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
  Store() = default;
  class ReaderLease;
  Result<std::unique_ptr<Db>> acquire_reader();
  void release_reader(std::unique_ptr<Db> db);
  std::int64_t next_seq() { return ++seq_; }
  std::optional<bool> any_lease_expired(double now);
  // The job's state if `lease_id` is its current lease, else FailedPrecondition.
  Result<JobState> check_lease(std::int64_t job_id, std::int64_t lease_id);
  // Group commit: concurrent report_batch calls queue here; one of them (the
  // leader) stores every queued batch in one transaction, each under its own
  // savepoint (a refused batch is rolled back alone), commits once and
  // answers all. One fsync then serves many workers.
  struct PendingBatch {
    std::int64_t job_id, lease_id;
    const std::vector<ReportRow>* rows;
    Status result;
    bool done = false;
  };
  void commit_group(const std::vector<PendingBatch*>& group);
  Status store_batch(const PendingBatch& b);
  // One row of a batch, inside its write transaction: skipped when stored
  // already; refused when new and the job no longer runs.
  // What a batch's new rows change in their job's row (update_job).
  struct JobDelta {
    bool changed = false;  // a new state or cycle: confirmed, changed_seq
    std::int64_t seq = 0, states = 0;
    double wall_s = 0;
    const StateColumns* last = nullptr;  // the new state of the highest index
  };
  Status store_row(std::int64_t job_id, JobState status, const ReportRow& row, JobDelta& delta);
  Status insert_state(std::int64_t job_id, const StateColumns& c, const std::string& json, JobDelta& delta);
  Status insert_cycle(std::int64_t job_id, const CycleColumns& c, const std::string& json, JobDelta& delta);
  Status update_job(std::int64_t job_id, const JobDelta& delta);
  Status insert_snapshot(std::int64_t job_id, const SnapshotColumns& c, const std::string& json);
  Result<std::string> no_work_for(Db& db, const std::string& physics_version);
  Result<bool> lost_grant(const std::string& worker_id, const std::string& leased_by, const std::string& physics_version,
                          LeaseGrant& g);
  Status attach_checkpoint(LeaseGrant& g, std::size_t inline_bytes);
  Status rewind_to_checkpoint(std::int64_t job_id);
  // A running job queued again from its checkpoint without counting an
  // attempt (a clean stop), inside the caller's write transaction.
  Status requeue_clean(std::int64_t job_id);
  Status mark_changed(std::int64_t job_id);

  std::string path_;
  Options opt_;
  std::mutex write_mu_;
  std::unique_ptr<Db> writer_;
  std::mutex group_mu_;
  std::condition_variable group_cv_;
  std::vector<PendingBatch*> group_queue_;
  bool group_leader_ = false;
  GroupCommitStats group_stats_;  // under group_mu_
  std::mutex readers_mu_;
  std::vector<std::unique_ptr<Db>> readers_;
  // A store-wide change counter (held under write_mu_): stamped on every row
  // and checkpoint so "stored after the checkpoint" is exact, and on jobs so
  // Watch can ask "what changed since I last looked".
  std::int64_t seq_ = 0;
  std::function<double()> lease_clock_ = [] {
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  };
  std::map<std::int64_t, double> token_last_used_;  // token id -> unix s of the last last_used_at write
};

// The sweeps that contain the job, as (sweep id, owner user id), by sweep id,
// on any connection to the store (the dashboard's read-only ones too).
Result<std::vector<std::pair<std::int64_t, std::int64_t>>> sweeps_of_job(Db& db, std::int64_t job_id);

}  // namespace granlab::server
