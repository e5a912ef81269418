// `granlab-worker serve`: the worker's service adapter (proto/CONTRACT.md,
// "Worker protocol"). It leases jobs from granlab-server over gRPC, runs the
// DEM protocol of the core (docs/architecture.md, The core knows nothing of
// the service), streams every state and cycle row as it is produced,
// heartbeats, checkpoints and completes or fails the job.
//
// This header is free of gRPC so main.cc stays cheap to compile.
#pragma once

#include <string>

namespace granlab::serve {

struct ServeOptions {
  std::string server = "127.0.0.1:50551";  // host:port of granlab-server
  std::string token;                       // worker token; empty = none (loopback admin)
  bool tls = false;                        // TLS channel (implied by ca_cert)
  std::string ca_cert;                     // PEM file of the CA; empty = system roots
  bool once = false;                       // exit after one job
  double max_idle_s = 0;                   // exit after this long without work; 0 = never
  double checkpoint_every_s = 300;         // wall-time checkpoint interval (also after every cycle)
  // Rows leave in batches (ReportBatch): everything of the last batch_s
  // seconds, at most batch_rows rows or 1 MiB, and always at a cycle's end,
  // before a checkpoint and before Complete. batch_rows 1 sends every row
  // alone, as workers before batches did.
  double batch_s = 1.0;
  int batch_rows = 256;
  double stop_grace_s = 20;                // after SIGTERM: how long to keep retrying the last uploads
  bool quiet = false;                      // no per-state progress lines
  // Send the token without TLS to a server that is not on this machine.
  // Off by default: anyone on the path could read the token and use it.
  bool insecure = false;
};

// Runs the lease loop until told to stop. Exit codes: 0 normal end (idle
// limit, --once with a completed or cancelled job, SIGTERM/SIGINT after the
// checkpoint is stored); 1 the --once job failed or was lost, or the stop
// checkpoint could not be delivered; 2 bad options (a token in clear text to
// a remote server without --insecure among them); 3 the server rejected the
// worker's credentials.
int run_serve(const ServeOptions& opt);

}  // namespace granlab::serve
