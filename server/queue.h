// The job queue with leases, on top of the store.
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
// identical job requeues it (Store::submit_sweep).
//
// Cancel (Store::cancel_*): withdraws a sweep's claim on its queued and
// running jobs; a job no sweep claims any more becomes CANCELLED and its
// running worker learns it from its next Heartbeat. A job shared by two
// users' sweeps keeps running while either still wants it.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "server/store.h"

namespace granlab::server {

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

// Unix seconds now.
double wall_clock();

class Queue {
 public:
  Queue(Store& store, QueueOptions opt, std::function<double()> clock = wall_clock);
  ~Queue();
  Queue(const Queue&) = delete;
  Queue& operator=(const Queue&) = delete;

  void start_reaper();
  void stop_reaper();

  // Leases a job queued for `physics_version` (the worker's
  // kPhysicsVersion); `worker_build` (its git describe) is recorded with it.
  Result<LeaseGrant> lease(const std::string& worker_host, const std::string& worker_id, const std::string& leased_by,
                           const std::string& physics_version, const std::string& worker_build = "");
  // True when the job was cancelled: the worker stops at the next state.
  Result<bool> heartbeat(std::int64_t job_id, std::int64_t lease_id);
  Status report(std::int64_t job_id, std::int64_t lease_id, ReportKind kind, std::int64_t index,
                const std::string& json);
  // Rows of one job, each checked as report() checks one, then stored in one
  // transaction (Store::report_batch). At most max_batch_rows rows.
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
  // The worker stopped after a checkpoint: queued again now, no attempt counted.
  Status release(std::int64_t job_id, std::int64_t lease_id) { return store_.release(job_id, lease_id); }
  Result<std::string> leased_checkpoint(std::int64_t job_id, std::int64_t lease_id) {
    return store_.leased_checkpoint(job_id, lease_id);
  }
  Status drop_checkpoint(std::int64_t job_id, std::int64_t lease_id, const std::string& reason) {
    return store_.drop_checkpoint(job_id, lease_id, "restarted from the start: " + reason);
  }
  // One expiry pass now (the reaper's work; tests call it with a moved clock).
  Result<ExpiryResult> expire_now();

  const QueueOptions& options() const { return opt_; }
  Store& store() { return store_; }

 private:
  Result<std::int64_t> new_lease_id();
  void reaper_loop();

  Store& store_;
  QueueOptions opt_;
  std::function<double()> clock_;
  std::mutex reaper_mu_;
  std::condition_variable reaper_cv_;
  bool stop_ = false;
  std::thread reaper_;
};

}  // namespace granlab::server
