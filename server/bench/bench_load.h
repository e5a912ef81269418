// The load of granlab-service-bench: the rows fake workers report, and the
// client and worker threads with what they measured.
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "bench_process.h"
#include "granlab.pb.h"

namespace granlab::bench {

// Latencies of one call, ms.
struct Lat {
  std::vector<double> ms;
  void add(Clock::time_point t0) { ms.push_back(since(t0) * 1e3); }
  void merge(const Lat& o) { ms.insert(ms.end(), o.ms.begin(), o.ms.end()); }
  double pct(double q);
};

struct Rows {
  nlohmann::json state;             // one real state row
  nlohmann::json cycle;             // the real cycle row
  nlohmann::json job;               // the real job row
  std::string checkpoint;           // a real checkpoint
  std::vector<std::string> states;  // the state row with index 0..N-1
  std::string cycle_json;           // cycle 1
  std::string job_json;             // "states" = N
  double tiny_cpu_per_state_s = 0;  // what the tiny scene cost the real worker
  int tiny_states = 0;
};

// Runs the real worker on a tiny scene in dir and derives n state rows from it.
bool make_rows(const std::string& worker_bin, const std::filesystem::path& dir, int n, Rows& r);

// A sweep of the tiny scene: one cycle, mu 0.3, seeds first_seed.. first_seed + seeds - 1.
granlab::v1::SubmitSweepRequest tiny_sweep(const std::string& name, int seeds, int64_t first_seed);

std::shared_ptr<grpc::Channel> channel(const std::string& addr);
void deadline(grpc::ClientContext& c, double s = 30);

struct Shared {
  std::atomic<bool> stop{false};
  std::atomic<int64_t> seed_counter{0};
  std::mutex err_mu;
  int errors_printed = 0;
  void error(const std::string& what, const grpc::Status& s);
};

struct ClientStats {
  Lat submit, get_sweep, list_jobs, get_table, watch;
  int64_t sweeps = 0, jobs = 0, known = 0, errors = 0, watch_refused = 0;
  void merge(const ClientStats& x);
};

struct Ack {
  int64_t job;
  int32_t kind;  // 1 state, 2 cycle
  int64_t idx;
};

struct WorkerStats {
  Lat lease, report, checkpoint, complete;  // report: per call (one row, or one batch)
  int64_t leases_empty = 0, jobs = 0, completed = 0, abandoned = 0, errors = 0, retries = 0;
  int64_t acked_states = 0, acked_cycles = 0;
  std::vector<Ack> acks;
  void merge(const WorkerStats& x);
};

// A user until sh.stop: submits small sweeps with unique seeds and reads them back.
void client_loop(const std::string& addr, int id, Shared& sh, ClientStats& st);

// A fake worker until sh.stop: leases jobs and reports rows' states, cycle,
// checkpoint and completion; finishes the job it holds at the stop.
// States go in ReportBatch calls of batch_rows rows (1: one Report per row).
void worker_loop(const std::string& addr, int id, const Rows& rows, int batch_rows, Shared& sh, WorkerStats& st);

}  // namespace granlab::bench
