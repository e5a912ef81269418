// granlab-service-bench command line (the only user of CLI11 here).
#include <CLI/CLI.hpp>

#include "service_bench.h"

int main(int argc, char** argv) {
  granlab::bench::Options o;
  CLI::App app{"granlab-service-bench: load test of granlab-server on loopback (real server process, "
               "fake workers on the real Worker RPCs, user clients); prints key=value lines"};
  app.add_option("--clients", o.clients, "concurrent client threads")->check(CLI::Range(0, 4096))->capture_default_str();
  app.add_option("--workers", o.workers, "fake worker threads")->check(CLI::Range(1, 4096))->capture_default_str();
  app.add_option("--seconds", o.seconds, "duration of the load phase")->check(CLI::Range(0.1, 86400.0))->capture_default_str();
  app.add_option("--states-per-job", o.states_per_job, "state reports per leased job")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--batch-rows", o.batch_rows,
                 "states per ReportBatch call (1: one Report call per row, the protocol before batches)")
      ->check(CLI::Range(1, 4096))->capture_default_str();
  app.add_option("--preload-jobs", o.preload_jobs, "jobs queued before the timed phase (e.g. with --clients 0)")
      ->check(CLI::Range(0, 10000000))->capture_default_str();
  app.add_option("--server-bin", o.server_bin, "granlab-server executable (default: next to this one)");
  app.add_option("--worker-bin", o.worker_bin, "granlab-worker executable (default: next to this one)");
  app.add_option("--tmp-dir", o.tmp_dir, "parent of the run directory (default: $TMPDIR or /tmp)");
  app.add_flag("--keep", o.keep, "keep the run directory (database, server log)");
  CLI11_PARSE(app, argc, argv);
  return granlab::bench::run(o);
}
