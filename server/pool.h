// The local worker pool: N `granlab-worker serve --server ADDR` processes on
// the server's machine, each with GRANLAB_TOKEN set to a worker token the
// server created at start (so they go through the same auth as any remote
// worker). A worker that dies is restarted after a backoff (1 s, doubling up
// to 30 s while it keeps dying within a minute of its start). On stop every
// worker gets SIGTERM (it finishes its state, checkpoints and exits) and,
// after stop_timeout_s, SIGKILL. Workers also get SIGTERM if the server
// process dies (PR_SET_PDEATHSIG), so a crashed server leaves no orphans.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/status.h"

namespace granlab::server {

struct PoolOptions {
  int workers = 1;
  std::string worker_bin;      // path of granlab-worker
  std::string server_address;  // e.g. 127.0.0.1:50551
  std::string token;           // worker token, passed as GRANLAB_TOKEN (never on the command line: ps shows it)
  double stop_timeout_s = 60;
  double backoff_min_s = 1, backoff_max_s = 30;
};

// The granlab-worker next to the running executable (/proc/self/exe).
std::string default_worker_bin();

class Pool {
 public:
  static Result<std::unique_ptr<Pool>> start(PoolOptions opt);
  ~Pool();
  Pool(const Pool&) = delete;
  Pool& operator=(const Pool&) = delete;

  // SIGTERM to every worker, wait for them (SIGKILL after the timeout).
  // Idempotent.
  void stop();
  std::vector<pid_t> pids() const;
  int restarts() const { return restarts_.load(); }

 private:
  explicit Pool(PoolOptions opt) : opt_(std::move(opt)) {}
  struct Slot {
    pid_t pid = 0;
    double started = 0, restart_at = 0, backoff = 0;
  };
  void monitor();
  pid_t spawn(int slot);

  PoolOptions opt_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::vector<Slot> slots_;
  std::atomic<int> restarts_{0};
  std::thread thread_;
};

}  // namespace granlab::server
