// `granlab-worker serve`: the lease loop (proto/CONTRACT.md, "Worker
// protocol"): lease a job, run it (job_run.cc), and back off while the queue
// is empty or the server unreachable. SIGTERM/SIGINT are blocked in every
// thread and taken by a sigwait thread (serve_control.cc), which wakes any
// backoff sleep.
#include "serve.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>

#include "common/address.h"
#include "common/version.h"
#include "job_run.h"
#include "rpc_client.h"
#include "serve_control.h"

namespace granlab::serve {
namespace {

bool options_ok(const ServeOptions& opt) {
  if (!std::isfinite(opt.checkpoint_every_s) || opt.checkpoint_every_s <= 0) {
    logf("--checkpoint-every-s must be a positive number of seconds");
    return false;
  }
  if (!std::isfinite(opt.max_idle_s) || opt.max_idle_s < 0) {
    logf("--max-idle-s must be >= 0 (0 = never)");
    return false;
  }
  return true;
}

// One leased job: run it (or release it unstarted when a stop came first).
// The exit code when the worker should exit now, else nullopt.
std::optional<int> serve_lease(WorkerClient& client, const ServeOptions& opt, const v1::LeaseResponse& lease,
                               const std::string& host, const std::string& worker_id) {
  Control& ctl = Control::get();
  if (ctl.stopping()) {
    const auto rel = release_request(lease, "the worker was asked to stop before starting the job");
    const bool ok = client.release(rel, kCallTimeout).ok();
    logf("stopping: job %lld not started; %s", static_cast<long long>(lease.job_id()),
         ok ? "released: the server queues it again now"
            : "not released: the server queues it again when its lease expires");
    return 0;
  }
  const JobEnd end = run_leased_job(client, opt, lease, host, worker_id);
  switch (end) {
    case JobEnd::kAuth: return 3;
    case JobEnd::kStopped: return 0;
    case JobEnd::kStopFailed: return 1;
    default: break;
  }
  if (ctl.stopping()) {
    logf("stopping after job %lld", static_cast<long long>(lease.job_id()));
    return 0;
  }
  if (opt.once) return end == JobEnd::kCompleted || end == JobEnd::kCancelled ? 0 : 1;
  return std::nullopt;
}

// The token goes in clear text only to this machine, or where the user
// said the network is trusted.
bool transport_ok(const ServeOptions& opt, bool tls) {
  if (opt.token.empty() || tls || is_loopback_address(opt.server)) return true;
  if (!opt.insecure) {
    logf("refusing to send the token in clear text to %s, which is not on this machine: use --tls (and "
         "--ca-cert FILE), or --insecure if the network is trusted",
         opt.server.c_str());
    return false;
  }
  logf("warning: --insecure: the token is sent in clear text to %s", opt.server.c_str());
  return true;
}

// How often a worker asks again while only jobs of other builds are queued.
constexpr double kNoWorkPollS = 30.0;

// The lease loop's memory: what it last said, so that each change of the
// connection or the queue is logged once.
struct LeaseLoop {
  LeaseLoop(const ServeOptions& o, WorkerClient& c, std::string h)
      : opt(o), client(c), host(h), worker_id(h + ":" + std::to_string(::getpid())) {}

  const ServeOptions& opt;
  WorkerClient& client;
  std::string host, worker_id;
  enum class Conn { kUnknown, kUp, kDown } conn = Conn::kUnknown;
  bool idle_logged = false;
  std::string no_work_logged;
  Backoff backoff;
  Clock::time_point idle_since = Clock::now();

  // Sleeps at most `s`, and never past --max-idle-s.
  void sleep(double s) {
    Control& ctl = Control::get();
    if (opt.max_idle_s > 0) s = std::min(s, std::max(0.01, opt.max_idle_s - secs_since(idle_since)));
    ctl.sleep(s, [&] { return ctl.stopping(); });
  }

  void went_down(const char* what, const grpc::Status& s) {
    if (conn != Conn::kDown) logf("server %s %s (%s); retrying with backoff", opt.server.c_str(), what, describe(s).c_str());
    conn = Conn::kDown;
    idle_logged = false;
  }

  // One answered lease call; the exit code when the worker should exit now.
  std::optional<int> answered(const v1::LeaseResponse& lease) {
    if (conn == Conn::kDown) logf("server %s reachable again", opt.server.c_str());
    if (conn == Conn::kUnknown) logf("connected to %s", opt.server.c_str());
    conn = Conn::kUp;
    if (lease.has_job()) {
      idle_logged = false;
      no_work_logged.clear();
      backoff.reset();
      const std::optional<int> rc = serve_lease(client, opt, lease, host, worker_id);
      idle_since = Clock::now();
      return rc;  // then ask for the next job right away
    }
    if (!lease.no_work().empty()) {
      // Jobs of another build are queued: they are not ours to run, and
      // the queue will not change soon; say so once and poll slowly.
      if (lease.no_work() != no_work_logged) logf("%s; polling every %.0f s", lease.no_work().c_str(), kNoWorkPollS);
      no_work_logged = lease.no_work();
      idle_logged = true;
      sleep(kNoWorkPollS);
      return std::nullopt;
    }
    if (!idle_logged) logf("no job queued; polling with backoff");
    idle_logged = true;
    sleep(backoff.next());
    return std::nullopt;
  }

  int run() {
    Control& ctl = Control::get();
    for (;;) {
      if (ctl.stopping()) {
        logf("stopping (no job running)");
        return 0;
      }
      if (opt.max_idle_s > 0 && secs_since(idle_since) >= opt.max_idle_s) {
        logf("no work for %.0f s: exiting", opt.max_idle_s);
        return 0;
      }
      v1::LeaseRequest req;
      req.set_worker_host(host);
      req.set_worker_id(worker_id);
      req.set_code_version(granlab::kGitDescribe);
      req.set_physics_version(granlab::kPhysicsVersion);
      v1::LeaseResponse lease;
      const grpc::Status s = client.lease(req, &lease, kLeaseTimeout);
      switch (classify(s)) {
        case Disposition::kOk:
          if (auto rc = answered(lease)) return *rc;
          continue;
        case Disposition::kAuth:
          logf("server %s refuses the worker credential (%s); check --token / GRANLAB_TOKEN", opt.server.c_str(),
               describe(s).c_str());
          return 3;
        case Disposition::kServerFault:
          // No cap here: the worker holds nothing, and the backoff (up to 10 s)
          // keeps it from spinning on a server that waits for an administrator.
          went_down("cannot lease jobs", s);
          break;
        default: went_down("unreachable", s); break;
      }
      sleep(backoff.next());
    }
  }
};

}  // namespace

int run_serve(const ServeOptions& opt) {
  if (!options_ok(opt)) return 2;
  Control::get().install_signals();  // before gRPC starts its threads

  auto client = WorkerClient::connect({opt.server, opt.token, opt.tls, opt.ca_cert});
  if (!client.ok()) {
    logf("%s", client.status().message().c_str());
    return 2;
  }
  const bool tls = opt.tls || !opt.ca_cert.empty();
  if (!transport_ok(opt, tls)) return 2;
  char hostbuf[256] = {};
  if (::gethostname(hostbuf, sizeof hostbuf - 1) != 0) std::snprintf(hostbuf, sizeof hostbuf, "unknown");
  LeaseLoop loop(opt, **client, hostbuf);
  logf("serving %s as %s (%s, %s)", opt.server.c_str(), loop.worker_id.c_str(), tls ? "TLS" : "plaintext",
       opt.token.empty() ? "no token" : "token");
  return loop.run();
}

}  // namespace granlab::serve
