// What a leased worker sends: state, cycle and snapshot rows, checkpoints,
// and the job's end (complete or fail). Every call checks the job's lease
// first (store_internal.h check_lease); the queue (queue.h) validates the
// request before it gets here.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <variant>
#include <vector>

#include "common/status.h"
#include "server/records.h"
#include "server/store_db.h"
#include "server/store_sweeps.h"

namespace granlab::server {

// What group commit did since the store opened (for the operator's view).
struct GroupCommitStats {
  std::int64_t commits = 0, batches = 0, rows = 0;
  double commit_s = 0;       // wall time inside the write transactions
  double max_commit_s = 0;   // the slowest one
};

// A parsed reported row (records.h) and its JSON text, for ReportStore::report_batch.
struct ReportRow {
  std::variant<StateColumns, CycleColumns, SnapshotColumns> columns;
  const std::string* json = nullptr;  // not owned: the request's
  std::int64_t key() const;           // state index, cycle number or pictured state index
  std::string what() const;           // "state 41", "cycle 3", "snapshot of state 40"
};

class ReportStore {
 public:
  explicit ReportStore(Database& db) : db_(db) {}

  // Rows of one job in one transaction, in order: all stored or none. A row
  // already stored (same kind and key) is skipped, so a resent or
  // overlapping batch is acknowledged and stores only its new rows. A
  // snapshot's state must be stored already or come earlier in the batch
  // (FailedPrecondition otherwise). An error names the row: "rows[3] ...".
  // Concurrent calls are committed together (group commit, below).
  Status report_batch(std::int64_t job_id, std::int64_t lease_id, const std::vector<ReportRow>& rows);
  GroupCommitStats group_commit_stats();
  Status store_checkpoint(std::int64_t job_id, std::int64_t lease_id, std::int64_t next_index, const std::string& data);
  Status complete(std::int64_t job_id, std::int64_t lease_id, const JobColumns& c, const std::string& job_json,
                  const std::string& profile_json);
  Status fail(std::int64_t job_id, std::int64_t lease_id, const std::string& error);

 private:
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
  Status store_batch(Database::Writer& w, const PendingBatch& b);
  // What a batch's new rows change in their job's row (update_job).
  struct JobDelta {
    bool changed = false;  // a new state or cycle: confirmed, changed_seq
    std::int64_t seq = 0, states = 0;
    double wall_s = 0;
    const StateColumns* last = nullptr;  // the new state of the highest index
  };
  // One row of a batch, inside its write transaction: skipped when stored
  // already; refused when new and the job no longer runs.
  static Status store_row(Database::Writer& w, std::int64_t job_id, JobState status, const ReportRow& row,
                          JobDelta& delta);
  static Status insert_state(Database::Writer& w, std::int64_t job_id, const StateColumns& c, const std::string& json,
                             JobDelta& delta);
  static Status insert_cycle(Database::Writer& w, std::int64_t job_id, const CycleColumns& c, const std::string& json,
                             JobDelta& delta);
  static Status insert_snapshot(Database::Writer& w, std::int64_t job_id, const SnapshotColumns& c,
                                const std::string& json);
  static Status update_job(Database::Writer& w, std::int64_t job_id, const JobDelta& delta);

  Database& db_;
  std::mutex group_mu_;
  std::condition_variable group_cv_;
  std::vector<PendingBatch*> group_queue_;
  bool group_leader_ = false;
  GroupCommitStats group_stats_;  // under group_mu_
};

}  // namespace granlab::server
