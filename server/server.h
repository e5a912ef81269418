// The gRPC server: services granlab.v1.Granlab (users) and granlab.v1.Worker
// (workers), plus the standard grpc.health.v1 health service, on one port.
// The generated gRPC headers stay inside the edge's own files (rpc_core.h) so this
// header is cheap to include (main.cc, tests).
#pragma once

#include "common/version.h"
#include <memory>
#include <string>

#include "common/status.h"
#include "server/auth.h"
#include "server/queue.h"
#include "server/store.h"
#include "server/activity.h"
#include "server/sweep.h"

namespace granlab::server {

struct ServerOptions {
  std::string listen = "127.0.0.1:50551";  // host:port; port 0 picks a free one (see Server::port)
  AuthMode auth = AuthMode::kAuto;
  std::string tls_cert_file, tls_key_file;  // PEM; both or neither
  QueueOptions queue;
  SweepLimits limits;
  // Queued jobs are keyed by it (de-duplication, leases): workers of this
  // physics version run them. The server's own by default; --physics-version.
  std::string physics_version = granlab::kPhysicsVersion;
  double watch_poll_s = 0.5;
  // A "load:" log line this often while workers call or rows arrive
  // (workers, rows/s, store write time, queue depth); 0: never. --stats-every-s.
  double stats_every_s = 60;                // Watch polls the store this often
  // Concurrent Watch streams (each holds a server thread for its lifetime).
  // One more is refused with RESOURCE_EXHAUSTED (clients retry with backoff
  // or poll), so watchers cannot starve the workers' reports. --max-watches.
  int max_watch_streams = 256;
  // Of which one user may hold at most this many (--max-watches-per-user), so
  // that one user's scripts cannot take every slot from the lab.
  int max_watch_streams_per_user = 32;
  // The server pings a connection every keepalive_s and closes it when a ping
  // is not answered within keepalive_timeout_s: a Watch whose client vanished
  // (no FIN: a laptop closed, a cable pulled) frees its slot in seconds.
  double keepalive_s = 20, keepalive_timeout_s = 10;
  // Connections are closed after this age (plus a grace for calls under way);
  // clients reconnect. 0 = never.
  double max_connection_age_s = 3600, max_connection_age_grace_s = 300;
  // Failed authentications from one address are logged once per window,
  // then summed up in one line (server/auth_failures.h).
  double auth_failure_window_s = 60;
  // The largest page of a listing (ListSweeps, ListJobs, GetTable of cycles
  // or states, GetRows): rows, and bytes past the first row. Bounds what one
  // call makes the server hold, whatever the job's size.
  std::size_t page_rows = 1000;
  std::size_t page_bytes = 4u << 20;
  // With TLS, also listen on a plaintext 127.0.0.1 port for the local pool's
  // workers (tokens are still required there). Without TLS the main port is
  // used and local_port() == port().
  bool local_plaintext_port = false;
  // On a plaintext `unix:` socket, the OS uid whose tokenless calls are the
  // admin "local"; -1 means the server's own uid. Other uids need a token.
  long long local_admin_uid = -1;
  // Memory the gRPC transport may hold for all calls together (--max-memory-mib):
  // beyond it gRPC slows reading and refuses calls. On plaintext ports it is
  // what bounds callers that send huge bodies without a valid token.
  std::size_t memory_quota_bytes = std::size_t{1} << 30;
  // Threads serving calls (--max-threads); 0 = max_watch_streams + 128, so
  // watches cannot take every thread. One call more is RESOURCE_EXHAUSTED.
  int max_threads = 0;
};

// The receive limit of one message: the largest row (a snapshot) plus
// framing. Checkpoints are uploaded in chunks below it.
std::size_t message_limit(const ServerOptions& opt);
int max_threads(const ServerOptions& opt);

class Server {
 public:
  // Checks the listen policy (non-loopback needs TLS; then tokens are
  // required), binds, starts serving and starts the lease reaper. Errors:
  // FailedPrecondition for the policy, InvalidArgument for bad options,
  // Io for unreadable TLS files or a port that cannot be bound.
  static Result<std::unique_ptr<Server>> start(Store& store, ServerOptions opt);
  ~Server();

  int port() const;            // the bound port (the chosen one when listen asked for 0)
  int local_port() const;      // where the local pool's workers connect (127.0.0.1)
  bool tokens_required() const;
  Queue& queue();
  Activity& activity();  // the operator's view (server/activity.h)
  // Stops accepting calls, ends Watch streams, waits up to `grace_s` for
  // in-flight calls, stops the reaper. Idempotent.
  void shutdown(double grace_s = 5.0);
  void wait();

  struct Impl;

 private:
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace granlab::server
