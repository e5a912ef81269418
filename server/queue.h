// The job queue: its lease policy, the reaper that enforces it and the
// checks of what a worker sends, over the store's Database (the lease SQL is
// in store_lease.cc; the rows go to ReportStore). Its clock is the store's
// (Database::now): a test that moves that clock moves lease expiry too.
//
// Lease: the oldest queued job (lowest id, so a requeued job goes before
// newer ones) becomes running under a random 63-bit lease id that expires
// after lease_seconds unless a Heartbeat extends it. Every later call for the
// job must carry that lease id; a stale one (the lease expired and the job was
// given to someone else, or the job finished) gets FAILED_PRECONDITION and
// changes nothing.
//
// Expiry: a background thread looks for expired leases every second. An
// expired job is requeued with attempts + 1 after deleting the rows its next
// run will reproduce (states at or past the checkpoint's next_index, rows
// stored after the checkpoint), so the resumed run's rows land exactly where
// the lost run's would have. At max_attempts it is FAILED with the reason.
//
// Release: a worker that stops after uploading a checkpoint (SIGTERM,
// scancel, preemption) hands the job back; it is requeued at once like an
// expired lease, but without counting an attempt: stopping is not a fault.
//
// Fail: a job the worker reports as failed is FAILED at once: the physics is
// deterministic, so a retry would fail the same way. Resubmitting an
// identical job requeues it (SweepStore::submit_sweep).
//
// Cancel (SweepStore::cancel_*): withdraws a sweep's claim on its queued and
// running jobs; a job no sweep claims any more becomes CANCELLED and its
// running worker learns it from its next Heartbeat. A job shared by two
// users' sweeps keeps running while either still wants it.
#pragma once

#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "server/store.h"

namespace granlab::server {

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

enum class ReportKind { kState = 1, kCycle = 2, kSnapshot = 3 };

struct QueueOptions {
  int lease_seconds = 30;   // --lease-seconds
  int max_attempts = 3;     // --max-attempts
  double reap_interval_s = 1.0;
  size_t max_report_bytes = 1 << 20;          // report json, job json, profile json
  size_t max_snapshot_bytes = 32u << 20;      // snapshot rows (~50 bytes per grain)
  size_t max_batch_rows = 4096;               // rows in one ReportBatch (granlab-worker sends at most 256)
  // A larger checkpoint is not in the lease reply: the worker downloads it
  // in chunks, under a deadline that grows with its size.
  size_t inline_checkpoint_bytes = 4u << 20;
  size_t max_checkpoint_bytes = 512u << 20;   // checkpoint data
  size_t max_error_bytes = 64 << 10;
  size_t max_host_bytes = 256;
};

class Queue {
 public:
  Queue(Store& store, QueueOptions opt) : db_(store.db()), reports_(store.reports()), opt_(opt) {}
  ~Queue();
  Queue(const Queue&) = delete;
  Queue& operator=(const Queue&) = delete;

  void start_reaper();
  void stop_reaper();

  // Leases the oldest job queued for `physics_version` (the worker's
  // kPhysicsVersion); `worker_build` (its git describe) is recorded with it.
  // A worker that holds a job it never confirmed (no heartbeat, no row) gets
  // that grant again.
  Result<LeaseGrant> lease(const std::string& worker_host, const std::string& worker_id, const std::string& leased_by,
                           const std::string& physics_version, const std::string& worker_build = "");
  // Extends the lease; true when the job was cancelled: the worker stops at
  // the next state.
  Result<bool> heartbeat(std::int64_t job_id, std::int64_t lease_id);
  Status report(std::int64_t job_id, std::int64_t lease_id, ReportKind kind, std::int64_t index,
                const std::string& json);
  // Rows of one job, each checked as report() checks one, then stored in one
  // transaction (ReportStore::report_batch). At most max_batch_rows rows.
  struct BatchRow {
    ReportKind kind;
    std::int64_t index;
    const std::string* json;
  };
  Status report_batch(std::int64_t job_id, std::int64_t lease_id, const std::vector<BatchRow>& rows);
  Status checkpoint(std::int64_t job_id, std::int64_t lease_id, std::int64_t next_index, const std::string& data);
  Status complete(std::int64_t job_id, std::int64_t lease_id, const std::string& job_json,
                  const std::string& profile_json);
  Status fail(std::int64_t job_id, std::int64_t lease_id, const std::string& error);
  // The worker stopped after a checkpoint: queued again now, no attempt
  // counted; rows past the checkpoint are deleted as on expiry. A lease that
  // is not the job's: FAILED_PRECONDITION.
  Status release(std::int64_t job_id, std::int64_t lease_id);
  // The checkpoint of a job under this lease (too large for the lease reply).
  Result<std::string> leased_checkpoint(std::int64_t job_id, std::int64_t lease_id);
  // Deletes the running job's checkpoint and every row (its worker could not
  // resume and starts again under the same lease) and keeps the reason as
  // the job's error until it completes. A lease that is not the job's:
  // FAILED_PRECONDITION.
  Status drop_checkpoint(std::int64_t job_id, std::int64_t lease_id, const std::string& reason);
  // One expiry pass now (the reaper's work; tests call it with a moved clock):
  // requeues running jobs whose lease expired (attempts + 1, rows past the
  // last checkpoint deleted), or fails them after max_attempts.
  Result<ExpiryResult> expire_now();
  // Requeues, without counting an attempt, the running jobs leased by the
  // given credential (the local pool on a clean shutdown: its workers have
  // checkpointed and exited).
  Result<int> release_leases(const std::string& leased_by);
  // Gives every running job at least one lease period from now. At start the
  // server gives workers that outlived its restart that long to get their
  // heartbeats through, instead of requeueing their jobs at once.
  Result<int> extend_running_leases();

  const QueueOptions& options() const { return opt_; }

 private:
  // Who asks for a job.
  struct Ask {
    std::string worker_host, worker_id, leased_by;
    std::string physics_version;  // only jobs queued for it are leased
    std::string worker_build;     // recorded with the job
  };
  Result<std::int64_t> new_lease_id();
  void reaper_loop();
  // The lease SQL (store_lease.cc). The helpers that take a Writer& run
  // inside their caller's write transaction.
  Result<LeaseGrant> grant(const Ask& ask, std::int64_t lease_id);
  Result<ExpiryResult> expire(double now);
  std::optional<bool> any_lease_expired(double now);
  static Result<std::string> no_work_for(Db& db, const std::string& physics_version);
  static Result<bool> lost_grant(Database::Writer& w, const Ask& ask, LeaseGrant& g);
  static Status attach_checkpoint(Database::Writer& w, LeaseGrant& g, std::size_t inline_bytes);
  // A running job queued again from its checkpoint without counting an
  // attempt (a clean stop).
  static Status requeue_clean(Database::Writer& w, std::int64_t job_id);

  Database& db_;
  ReportStore& reports_;
  QueueOptions opt_;
  std::mutex reaper_mu_;
  std::condition_variable reaper_cv_;
  bool stop_ = false;
  std::thread reaper_;
};

}  // namespace granlab::server
