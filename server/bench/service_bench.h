// granlab-service-bench: measures granlab-server on loopback with real
// processes. See README.md in this directory.
#pragma once

#include <string>

namespace granlab::bench {

struct Options {
  int clients = 32;              // concurrent user threads (SubmitSweep, GetSweep, ListJobs, GetTable)
  int workers = 16;              // fake worker threads (Lease, Heartbeat, Report, UploadCheckpoint, Complete)
  double seconds = 20;           // load phase; workers then finish the job they hold
  int states_per_job = 50;       // state reports per leased job (plus one cycle report)
  int batch_rows = 64;           // states per ReportBatch (1: one Report per row, as before batches)
  int preload_jobs = 0;          // jobs submitted before the timed phase (for a --clients 0 run)
  std::string server_bin;        // default: granlab-server next to this executable
  std::string worker_bin;        // default: granlab-worker next to this executable
  std::string tmp_dir;           // where the run directory goes (default $TMPDIR or /tmp)
  bool keep = false;             // keep the run directory (database, logs)
};

// Runs the benchmark, prints key=value lines on stdout. Returns the exit code:
// 0 ok, 1 an acknowledged row is missing or the run failed.
int run(const Options& opt);

}  // namespace granlab::bench
