// What the server sees of a cluster run, for its operator: which workers
// called lately, how many rows the store takes per second and how long its
// write transactions take, and how deep the queue is. Fed by the worker
// service (who called) and sampled from the store's group-commit counters
// (Store::group_commit_stats); read by the periodic log line and the
// dashboard's /server page. Thread-safe.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <string>

#include "common/status.h"

namespace granlab::server {

class Store;
struct GroupCommitStats;

// The operator's view over the last `window_s` seconds.
struct OperatorView {
  double window_s = 0;
  int workers = 0;  // distinct workers that leased, heartbeated or reported in the window
  std::int64_t queued = 0, running = 0;
  double rows_per_s = 0, batches_per_s = 0, commits_per_s = 0;
  double rows_per_commit = 0;
  double commit_mean_ms = 0, commit_max_ms = 0;  // the store's write transactions (group commits)
  // The share of the window the single writer spent in transactions: near
  // 1 means the store, not the workers, sets the pace.
  double writer_busy = 0;
  std::int64_t rows_total = 0;  // since the server started
};

class Activity {
 public:
  // A Lease call from `worker_id`; `job_id` > 0 when it was granted a job.
  void leased(const std::string& worker_id, std::int64_t job_id, double now);
  // A Heartbeat, report or checkpoint for a leased job.
  void job_call(std::int64_t job_id, double now);
  // Records the store's counters at `now` (every few seconds).
  void sample(const GroupCommitStats& s, double now);
  // Over the samples of the last window_s seconds; queue depth from the store.
  Result<OperatorView> view(Store& store, double now, double window_s = 60) const;
  // One line for the server log, e.g. "12 workers, 10342 rows/s in 512
  // commits/s (20 rows each, mean 1.2 ms, max 8.0 ms, writer busy 61%),
  // queue 120 queued / 12 running (last 60 s)".
  static std::string line(const OperatorView& v);

 private:
  struct Sample {
    double t;
    std::int64_t rows, batches, commits;
    double commit_s, max_commit_s;
  };
  mutable std::mutex mu_;
  std::map<std::string, double> worker_seen_;      // worker id -> last call
  std::map<std::int64_t, std::string> job_worker_;  // leased job -> its worker
  std::deque<Sample> samples_;
};

}  // namespace granlab::server
