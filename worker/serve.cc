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

#include "core/address.h"
#include "core/version.h"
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

}  // namespace

// How often a worker asks again while only jobs of other builds are queued.
constexpr double kNoWorkPollS = 30.0;

int run_serve(const ServeOptions& opt) {
  if (!options_ok(opt)) return 2;
  Control& ctl = Control::get();
  ctl.install_signals();  // before gRPC starts its threads

  auto client = WorkerClient::connect({opt.server, opt.token, opt.tls, opt.ca_cert});
  if (!client.ok()) {
    logf("%s", client.status().message().c_str());
    return 2;
  }
  char hostbuf[256] = {};
  if (::gethostname(hostbuf, sizeof hostbuf - 1) != 0) std::snprintf(hostbuf, sizeof hostbuf, "unknown");
  const std::string host = hostbuf;
  const std::string worker_id = host + ":" + std::to_string(::getpid());
  const bool tls = opt.tls || !opt.ca_cert.empty();
  if (!opt.token.empty() && !tls && !is_loopback_address(opt.server)) {
    if (!opt.insecure) {
      logf("refusing to send the token in clear text to %s, which is not on this machine: use --tls (and "
           "--ca-cert FILE), or --insecure if the network is trusted",
           opt.server.c_str());
      return 2;
    }
    logf("warning: --insecure: the token is sent in clear text to %s", opt.server.c_str());
  }
  logf("serving %s as %s (%s, %s)", opt.server.c_str(), worker_id.c_str(), tls ? "TLS" : "plaintext",
       opt.token.empty() ? "no token" : "token");

  enum class Conn { kUnknown, kUp, kDown } conn = Conn::kUnknown;
  bool idle_logged = false;
  std::string no_work_logged;
  Backoff backoff;
  auto idle_since = Clock::now();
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
    v1::LeaseResponse lease;
    const grpc::Status s = (*client)->lease(req, &lease, kLeaseTimeout);
    const Disposition d = classify(s);
    if (d == Disposition::kOk) {
      if (conn == Conn::kDown) logf("server %s reachable again", opt.server.c_str());
      if (conn == Conn::kUnknown) logf("connected to %s", opt.server.c_str());
      conn = Conn::kUp;
      if (lease.has_job()) {
        idle_logged = false;
        no_work_logged.clear();
        backoff.reset();
        const std::optional<int> rc = serve_lease(**client, opt, lease, host, worker_id);
        idle_since = Clock::now();
        if (rc) return *rc;
        continue;  // ask for the next job right away
      }
      if (!lease.no_work().empty()) {
        // Jobs of another build are queued: they are not ours to run, and
        // the queue will not change soon; say so once and poll slowly.
        if (lease.no_work() != no_work_logged) logf("%s; polling every %.0f s", lease.no_work().c_str(), kNoWorkPollS);
        no_work_logged = lease.no_work();
        idle_logged = true;
        ctl.sleep(opt.max_idle_s > 0 ? std::min(kNoWorkPollS, std::max(0.01, opt.max_idle_s - secs_since(idle_since)))
                                     : kNoWorkPollS,
                  [&] { return ctl.stopping(); });
        continue;
      }
      if (!idle_logged) logf("no job queued; polling with backoff");
      idle_logged = true;
    } else if (d == Disposition::kAuth) {
      logf("server %s refuses the worker credential (%s); check --token / GRANLAB_TOKEN", opt.server.c_str(),
           describe(s).c_str());
      return 3;
    } else if (d == Disposition::kServerFault) {
      // No cap here: the worker holds nothing, and the backoff (up to 10 s)
      // keeps it from spinning on a server that waits for an administrator.
      if (conn != Conn::kDown) logf("server %s cannot lease jobs (%s); retrying with backoff", opt.server.c_str(),
                                    describe(s).c_str());
      conn = Conn::kDown;
      idle_logged = false;
    } else {
      if (conn != Conn::kDown) logf("server %s unreachable (%s); retrying with backoff", opt.server.c_str(), describe(s).c_str());
      conn = Conn::kDown;
      idle_logged = false;
    }
    double wait = backoff.next();
    if (opt.max_idle_s > 0) wait = std::min(wait, std::max(0.01, opt.max_idle_s - secs_since(idle_since)));
    ctl.sleep(wait, [&] { return ctl.stopping(); });
  }
}

}  // namespace granlab::serve
