// One leased job (job_run.h).
//
// Threads: the calling thread runs the protocol and sends the rows
// synchronously from the observer, in batches (ServeOptions::batch_s), so
// rows leave in the order the core produces them, and a checkpoint is
// uploaded only after every row before its next_index has been acknowledged
// (the server deletes rows >= next_index on requeue, so nothing is lost or
// duplicated; a batch resent after a lost acknowledgement stores nothing
// twice). A worker killed with an unacknowledged batch loses only rows after
// its last checkpoint, which the resumed job recomputes. A heartbeat thread
// keeps the lease and learns about cancellation.
#include "job_run.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>

#include "dem/protocol.h"
#include "dem/records_json.h"
#include "dem/snapshot_json.h"
#include "common/version.h"
#include "serve_control.h"

namespace granlab::serve {
namespace {

class JobRun {
 public:
  JobRun(WorkerClient& client, const ServeOptions& opt, const v1::LeaseResponse& lease, std::string host,
         std::string worker_id)
      : client_(client), opt_(opt), lease_(lease), host_(std::move(host)), worker_id_(std::move(worker_id)) {}

  JobEnd run() {
    t0_ = Clock::now();
    logf("job %lld: leased (lease %lld, %d s), %s", job(), static_cast<long long>(lease_.lease_id()),
         lease_.lease_seconds(),
         !has_checkpoint()
             ? "from the start"
             : ("resuming at state " + std::to_string(lease_.next_index())).c_str());
    std::thread hb(&JobRun::heartbeat_loop, this);
    JobEnd end;
    try {
      end = run_job();
    } catch (const std::exception& e) {
      end = fail(std::string("internal error in the worker: ") + e.what());
    }
    {
      std::lock_guard lk(hb_m_);
      hb_done_ = true;
    }
    hb_cv_.notify_all();
    hb.join();
    return end;
  }

 private:
  class Observer;
  friend class Observer;
  enum class Call { kOk, kLost, kRejected, kAuth, kGaveUp, kServerFault };

  long long job() const { return static_cast<long long>(lease_.job_id()); }

  // Calls `call` until the server acknowledges, backing off on transient
  // errors. Gives up when the lease is lost, the request is rejected, the
  // credential is refused, a stop signal's grace period has passed, or the
  // server still has a fault of its own after kServerFaultRetries retries.
  template <class F>
  Call until_ack(const std::string& what, F&& call, std::string* detail = nullptr) {
    Control& ctl = Control::get();
    Backoff backoff;
    int tries = 0, faults = 0;
    for (;;) {
      const grpc::Status s = call();
      switch (classify(s)) {
        case Disposition::kOk:
          if (tries > 0) logf("job %lld: %s delivered after %d retries", job(), what.c_str(), tries);
          return Call::kOk;
        case Disposition::kLeaseLost:
          logf("job %lld: %s: %s: the lease is no longer ours", job(), what.c_str(), describe(s).c_str());
          lost_ = true;
          return Call::kLost;
        case Disposition::kAuth:
          logf("job %lld: %s: %s: the server refuses the worker credential", job(), what.c_str(),
               describe(s).c_str());
          auth_ = true;
          return Call::kAuth;
        case Disposition::kRejected:
          if (detail) *detail = describe(s);
          return Call::kRejected;
        case Disposition::kServerFault:
          if (faults == kServerFaultRetries) {
            logf("job %lld: %s: %s: giving up after %d retries: the server cannot serve it until it is fixed",
                 job(), what.c_str(), describe(s).c_str(), faults);
            server_fault_ = true;
            return Call::kServerFault;
          }
          ++faults;
          logf("job %lld: %s: %s: server fault, retry %d of %d", job(), what.c_str(), describe(s).c_str(), faults,
               kServerFaultRetries);
          break;
        case Disposition::kRetry:
          break;
      }
      if (lost_) return Call::kLost;  // the heartbeat learnt it meanwhile
      if (auth_) return Call::kAuth;
      if (tries == 0 && faults == 0)
        logf("job %lld: %s: %s; retrying with backoff", job(), what.c_str(), describe(s).c_str());
      ++tries;
      ++call_retries_;
      double wait = backoff.next();
      if (ctl.hard_stop()) return Call::kGaveUp;
      const bool was_stopping = ctl.stopping();
      if (was_stopping) {
        const double left = opt_.stop_grace_s - ctl.since_stop();
        if (left <= 0) {
          logf("job %lld: %s: giving up after the %.0f s stop grace", job(), what.c_str(), opt_.stop_grace_s);
          return Call::kGaveUp;
        }
        wait = std::min(wait, left);
      }
      ctl.sleep(wait, [&] { return ctl.hard_stop() || lost_.load() || (ctl.stopping() && !was_stopping); });
    }
  }

  void heartbeat_loop() {
    const double lease_s = lease_.lease_seconds() > 0 ? lease_.lease_seconds() : 30.0;
    const double interval = std::max(0.1, lease_s / 3.0);
    // The first heartbeat goes at once: it tells the server the lease reply
    // arrived, so that only a lease that expires unconfirmed is taken for a
    // lost reply (and not counted as an attempt).
    double wait = 0;
    bool failing = false;
    std::unique_lock lk(hb_m_);
    for (;;) {
      if (hb_cv_.wait_for(lk, dur(wait), [&] { return hb_done_; })) return;
      lk.unlock();
      v1::HeartbeatRequest req;
      req.set_job_id(lease_.job_id());
      req.set_lease_id(lease_.lease_id());
      v1::HeartbeatResponse resp;
      const grpc::Status s = client_.heartbeat(req, &resp, std::min(interval, kCallTimeout));
      lk.lock();
      switch (classify(s)) {
        case Disposition::kOk:
          if (failing) logf("job %lld: heartbeat delivered again", job());
          failing = false;
          wait = interval;
          if (resp.cancelled() && !cancelled_.exchange(true)) {
            logf("job %lld: cancelled by the server; stopping at the next state boundary", job());
            Control::get().notify();
          }
          break;
        case Disposition::kLeaseLost:
          logf("job %lld: heartbeat: %s: the lease is lost; stopping at the next state boundary", job(),
               describe(s).c_str());
          lost_ = true;
          Control::get().notify();
          return;
        case Disposition::kAuth:
          logf("job %lld: heartbeat: %s: the server refuses the worker credential", job(), describe(s).c_str());
          auth_ = true;
          Control::get().notify();
          return;
        default:
          if (!failing) logf("job %lld: heartbeat: %s; retrying", job(), describe(s).c_str());
          failing = true;
          wait = std::min(interval, 2.0);
          break;
      }
    }
  }

  JobEnd fail(const std::string& error) {
    logf("job %lld: failed: %s", job(), error.c_str());
    v1::FailRequest req;
    req.set_job_id(lease_.job_id());
    req.set_lease_id(lease_.lease_id());
    req.set_error(error);
    std::string detail;
    const Call c = until_ack("fail", [&] { return client_.fail(req, kCallTimeout); }, &detail);
    if (c == Call::kRejected) logf("job %lld: the server rejected the failure report: %s", job(), detail.c_str());
    if (c == Call::kServerFault)
      logf("job %lld: the failure report did not get through; the job is queued again when its lease expires", job());
    if (c == Call::kAuth) return JobEnd::kAuth;
    return JobEnd::kFailed;
  }

  // After the stop's checkpoint: hands the job back so that another worker can
  // resume it now rather than when the lease expires (which is what happens if
  // this does not get through within the stop grace).
  bool release() {
    const auto req = release_request(lease_, "the worker was asked to stop (SIGTERM/SIGINT)");
    return until_ack("release", [&] { return client_.release(req, kCallTimeout); }) == Call::kOk;
  }

  // Uploads a checkpoint; returns how to go on, or nullopt to keep running.
  std::optional<JobEnd> checkpoint(const Protocol& pr) {
    const auto t = Clock::now();
    v1::CheckpointRequest req;
    req.set_job_id(lease_.job_id());
    req.set_lease_id(lease_.lease_id());
    req.set_next_index(pr.next_index());
    req.set_data(pr.checkpoint());
    const std::size_t bytes = req.data().size();
    std::string detail;
    const std::string what = "checkpoint at state " + std::to_string(pr.next_index());
    switch (until_ack(what, [&] { return client_.upload_checkpoint(req, checkpoint_timeout(bytes)); }, &detail)) {
      case Call::kOk:
        ++checkpoints_;
        if (!opt_.quiet)
          logf("job %lld: %s stored (%.0f kB, %.2f s)", job(), what.c_str(), static_cast<double>(bytes) / 1e3,
               secs_since(t));
        return std::nullopt;
      case Call::kLost: return JobEnd::kLost;
      case Call::kAuth: return JobEnd::kAuth;
      case Call::kGaveUp: return JobEnd::kStopFailed;
      case Call::kServerFault: return abandon(pr);
      case Call::kRejected: return fail("the server rejected the " + what + ": " + detail);
    }
    return std::nullopt;
  }

  nlohmann::json profile_json(const Protocol& pr) const {
    const System& sys = pr.system();
    const Profile& p = sys.profile();
    return {
        {"wall_s", secs_since(t0_)},  // this attempt: lease to complete
        {"setup_s", setup_s_},        // deposition, or deposition + restore when resumed
        {"resumed", has_checkpoint() && restarted_because_.empty()},
        {"resumed_from_index", restarted_because_.empty() ? lease_.next_index() : 0},
        {"restarted_because", restarted_because_},  // empty unless the checkpoint could not be resumed
        {"neighbour_s", p.neighbour_s},
        {"forces_s", p.forces_s},
        {"integrate_s", p.integrate_s},
        {"guards_s", p.guards_s},
        {"moves_s", p.moves_s},
        {"steps", p.steps},
        {"rebuilds", p.rebuilds},
        {"retries", p.retries},
        {"particles", sys.scene().clumps() ? sys.state().b.size() : sys.state().p.size()},
        {"pipeline", sys.pipeline()},
        {"rows_reported", rows_reported_},
        {"batches", batches_},
        {"call_retries", call_retries_},
        {"checkpoints", checkpoints_},
        {"worker_host", host_},
        {"worker_id", worker_id_},
        {"code_version", granlab::kGitDescribe},
    };
  }

  // A call the server could not serve was given up: neither fail the job
  // (it is sound) nor wait for the server here. Its acknowledged rows are
  // stored; the lease expires and the server queues the job again from its
  // last checkpoint, whose later rows it deletes and a new attempt recomputes.
  JobEnd abandon(const Protocol& pr) {
    logf("job %lld: abandoned at state %lld (server fault); its stored rows are kept and the server queues it "
         "again when its lease expires",
         job(), static_cast<long long>(pr.next_index()));
    return JobEnd::kAbandoned;
  }

  JobEnd run_job();
  Result<Protocol> start_run(const Scene& scene);
  bool has_checkpoint() const { return lease_.checkpoint_bytes() > 0 || !lease_.checkpoint().empty(); }
  Status download_checkpoint();

  WorkerClient& client_;
  const ServeOptions& opt_;
  const v1::LeaseResponse& lease_;
  const std::string host_, worker_id_;
  Clock::time_point t0_;
  double setup_s_ = 0;
  std::atomic<bool> cancelled_{false}, lost_{false}, auth_{false};
  bool server_fault_ = false;  // a call was given up after kServerFaultRetries
  std::int64_t rows_reported_ = 0, batches_ = 0, call_retries_ = 0, checkpoints_ = 0;
  std::string restarted_because_;
  std::string checkpoint_;  // the lease's, or downloaded when too large for the lease reply
  // Heartbeat thread.
  std::mutex hb_m_;
  std::condition_variable hb_cv_;
  bool hb_done_ = false;
};

// Streams each row as the core produces it and decides the state boundaries
// at which the run pauses (checkpoint, stop, cancel).
class JobRun::Observer : public ProtocolObserver {
 public:
  Observer(JobRun& j, std::int64_t first_index) : j_(j), expect_index_(first_index), last_ckpt_(Clock::now()) {}

  void on_state(const StateRecord& r) override {
    if (abandon_) return;
    if (r.index != expect_index_) {
      error_ = "internal: the core produced state " + std::to_string(r.index) + ", expected " +
               std::to_string(expect_index_);
      abandon_ = true;
      return;
    }
    ++expect_index_;
    if (!add(v1::ReportRequest::STATE, r.index, dump(to_json(r)))) return;
    if (!j_.opt_.quiet)
      logf("job %lld cycle %d %-6s state %lld eps_yy %+.4f sigma_yy %.4g MPa%s", j_.job(), r.cycle,
           phase_name(r.phase), static_cast<long long>(r.index), r.m.eps_yy, r.m.sigma_yy * 1e-6,
           r.converged ? "" : " (not static)");
  }
  void on_cycle(const CycleRecord& c) override {
    if (abandon_) return;
    if (!add(v1::ReportRequest::CYCLE, c.cycle, dump(to_json(c))) || !flush()) return;
    cycle_done_ = true;
    if (!j_.opt_.quiet) {
      char mu[32] = "n/a";
      if (c.mohr) std::snprintf(mu, sizeof mu, "%.4g", c.mohr->mu);
      logf("job %lld cycle %d done: mu_M %s, Z %.3f, porosity %.4f%s", j_.job(), c.cycle, mu, c.coordination,
           c.porosity, c.stationary ? ", stationary" : "");
    }
  }
  void on_job(const JobRecord& jr) override { job_json_ = dump(to_json(jr)); }
  void on_snapshot(const SnapshotRecord& s) override {
    if (abandon_) return;
    add(v1::ReportRequest::SNAPSHOT, s.index, dump(to_json(s)));
  }
  bool should_stop() override {
    return abandon_ || j_.lost_ || j_.auth_ || j_.cancelled_ || Control::get().stopping() || cycle_done_ ||
           secs_since(last_ckpt_) >= j_.opt_.checkpoint_every_s;
  }

  // Sends the rows not sent yet; false when they could not be delivered
  // (error() or gave_up() says why, or the lease, credential or server).
  bool flush() {
    if (abandon_) return false;
    if (batch_.rows_size() == 0) return true;
    batch_.set_job_id(j_.lease_.job_id());
    batch_.set_lease_id(j_.lease_.lease_id());
    const auto& first = batch_.rows(0);
    const auto& last = batch_.rows(batch_.rows_size() - 1);
    const std::string what = batch_.rows_size() == 1
                                 ? row_name(first)
                                 : std::to_string(batch_.rows_size()) + " rows (" + row_name(first) + " to " +
                                       row_name(last) + ")";
    std::string detail;
    switch (j_.until_ack(what, [&] { return j_.client_.report_batch(batch_, kCallTimeout); }, &detail)) {
      case Call::kOk:
        j_.rows_reported_ += batch_.rows_size();
        ++j_.batches_;
        batch_.clear_rows();
        batch_bytes_ = 0;
        return true;
      case Call::kRejected:
        error_ = "the server rejected " + what + ": " + detail;
        break;
      case Call::kGaveUp:
        gave_up_ = true;
        break;
      case Call::kServerFault:  // run_job abandons the job
      case Call::kLost:
      case Call::kAuth:
        break;
    }
    abandon_ = true;
    return false;
  }

  void checkpointed() {
    cycle_done_ = false;
    last_ckpt_ = Clock::now();
  }
  const std::string& error() const { return error_; }
  bool gave_up() const { return gave_up_; }
  const std::string& job_json() const { return job_json_; }

 private:
  static std::string row_name(const v1::ReportBatchRequest::Row& r) {
    const std::string k = std::to_string(r.index());
    return r.kind() == v1::ReportRequest::STATE   ? "state " + k
           : r.kind() == v1::ReportRequest::CYCLE ? "cycle " + k
                                                  : "snapshot of state " + k;
  }

  // Queues a row and sends the batch when it is full or old enough; a row
  // that would take the batch past kBatchBytes goes in the next one (alone
  // if it is that large itself, as a big snapshot is).
  bool add(v1::ReportRequest::Kind kind, std::int64_t index, std::string json) {
    static constexpr std::size_t kBatchBytes = 1u << 20;
    if (batch_.rows_size() > 0 && batch_bytes_ + json.size() > kBatchBytes && !flush()) return false;
    if (batch_.rows_size() == 0) batch_started_ = Clock::now();
    batch_bytes_ += json.size();
    auto* row = batch_.add_rows();
    row->set_kind(kind);
    row->set_index(index);
    row->set_json(std::move(json));
    if (batch_.rows_size() >= j_.opt_.batch_rows || batch_bytes_ >= kBatchBytes ||
        secs_since(batch_started_) >= j_.opt_.batch_s)
      return flush();
    return true;
  }

  JobRun& j_;
  std::int64_t expect_index_;
  v1::ReportBatchRequest batch_;  // rows not sent yet
  std::size_t batch_bytes_ = 0;
  Clock::time_point batch_started_;
  bool abandon_ = false, gave_up_ = false, cycle_done_ = false;
  std::string error_, job_json_;
  Clock::time_point last_ckpt_;
};

// The checkpoint from the lease reply, or downloaded under a deadline that
// grows with its size; a download that keeps failing is retried like any call.
Status JobRun::download_checkpoint() {
  if (!lease_.checkpoint().empty() || lease_.checkpoint_bytes() == 0) {
    checkpoint_ = lease_.checkpoint();
    return Status::Ok();
  }
  v1::DownloadCheckpointRequest req;
  req.set_job_id(lease_.job_id());
  req.set_lease_id(lease_.lease_id());
  const auto bytes = lease_.checkpoint_bytes();
  std::string detail;
  const auto t = Clock::now();
  switch (until_ack("checkpoint download", [&] {
    return client_.download_checkpoint(req, bytes, checkpoint_, checkpoint_timeout(static_cast<std::size_t>(bytes)));
  }, &detail)) {
    case Call::kOk:
      logf("job %lld: downloaded the checkpoint (%lld bytes, %.1f s)", job(), static_cast<long long>(bytes),
           secs_since(t));
      return Status::Ok();
    case Call::kRejected: return Status::FailedPrecondition("checkpoint download: " + detail);
    default: return Status::Unavailable("checkpoint download did not get through");
  }
}

// The run to continue: the lease's checkpoint resumed, or a new run when
// there is none. A checkpoint that cannot be resumed would fail every later
// attempt too, so the worker has the server drop it (and the rows the new run
// reproduces) and starts from the first state under the same lease.
Result<Protocol> JobRun::start_run(const Scene& scene) {
  const std::int64_t at = lease_.next_index();
  if (!has_checkpoint()) {
    if (at != 0)
      return Status::FailedPrecondition("no checkpoint, but the lease says next_index " + std::to_string(at));
    return Protocol::create(scene);
  }
  if (Status st = download_checkpoint(); !st.ok()) return st;
  auto resumed = Protocol::resume(scene, checkpoint_);
  std::string why;
  if (!resumed.ok()) why = resumed.status().message();
  else if (resumed->next_index() != at)
    why = "it resumes at state " + std::to_string(resumed->next_index()) + " but the lease says " + std::to_string(at);
  else if (resumed->finished()) why = "it is of a finished run";
  if (why.empty()) return resumed;

  why = "the checkpoint at state " + std::to_string(at) + " could not be resumed (" + why + ")";
  logf("job %lld: %s; dropping it and starting again from the first state", job(), why.c_str());
  v1::DropCheckpointRequest req;
  req.set_job_id(lease_.job_id());
  req.set_lease_id(lease_.lease_id());
  req.set_reason(why.substr(0, 500));
  std::string detail;
  const Call c = until_ack("drop checkpoint", [&] { return client_.drop_checkpoint(req, kCallTimeout); }, &detail);
  if (c == Call::kRejected) return Status::FailedPrecondition(why + "; the server refused to drop it: " + detail);
  // kGaveUp: the worker is stopping; the lease expires and the job is queued again.
  if (c != Call::kOk) return Status::Unavailable(why + "; the drop did not get through");
  restarted_because_ = why;
  return Protocol::create(scene);
}

JobEnd JobRun::run_job() {
  auto scene = Scene::parse(lease_.scene_json());
  if (!scene.ok()) return fail("scene: " + scene.status().ToString());
  const auto ts = Clock::now();
  Result<Protocol> made = start_run(*scene);
  if (auth_) return JobEnd::kAuth;
  if (lost_) return JobEnd::kLost;
  if (server_fault_) return JobEnd::kAbandoned;
  if (!made.ok() && made.status().code() == StatusCode::kUnavailable) return JobEnd::kStopFailed;
  if (!made.ok()) return fail("setup: " + made.status().ToString());
  Protocol& pr = made.value();
  setup_s_ = secs_since(ts);
  if (auth_) return JobEnd::kAuth;
  if (lost_) return JobEnd::kLost;
  if (cancelled_) return JobEnd::kCancelled;

  Observer obs(*this, pr.next_index());
  for (;;) {
    const Status st = pr.run(obs);
    // The rows not sent yet go before the checkpoint, the Complete or the
    // failure report (a lost or cancelled job's rows are not wanted).
    if (!auth_ && !lost_ && !cancelled_) obs.flush();
    if (auth_) return JobEnd::kAuth;
    if (lost_) {
      logf("job %lld: abandoned (lease lost) at state %lld", job(), static_cast<long long>(pr.next_index()));
      return JobEnd::kLost;
    }
    if (server_fault_) return abandon(pr);
    if (!obs.error().empty()) return fail(obs.error());
    if (obs.gave_up()) {
      logf("job %lld: a row could not be delivered before the stop; no checkpoint", job());
      return JobEnd::kStopFailed;
    }
    if (!st.ok()) return fail(st.ToString());
    if (cancelled_) {
      logf("job %lld: stopped (cancelled) at state %lld", job(), static_cast<long long>(pr.next_index()));
      return JobEnd::kCancelled;
    }
    if (pr.finished()) break;
    if (auto end = checkpoint(pr)) return *end;
    obs.checkpointed();
    if (Control::get().stopping()) {
      const bool handed_back = release();
      logf("job %lld: stopped at state %lld; %s", job(), static_cast<long long>(pr.next_index()),
           handed_back ? "released: the server queues it again from the checkpoint now"
                       : "not released: the server queues it again from the checkpoint when the lease expires");
      return JobEnd::kStopped;
    }
  }

  v1::CompleteRequest req;
  req.set_job_id(lease_.job_id());
  req.set_lease_id(lease_.lease_id());
  req.set_job_json(obs.job_json());
  req.set_profile_json(dump(profile_json(pr)));
  std::string detail;
  switch (until_ack("complete", [&] { return client_.complete(req, kCallTimeout); }, &detail)) {
    case Call::kOk:
      logf("job %lld: done, %lld states, %.1f s", job(), static_cast<long long>(pr.next_index()), secs_since(t0_));
      return JobEnd::kCompleted;
    case Call::kLost: return JobEnd::kLost;
    case Call::kAuth: return JobEnd::kAuth;
    case Call::kGaveUp: return JobEnd::kStopFailed;
    case Call::kServerFault: return abandon(pr);
    case Call::kRejected: return fail("the server rejected the job row: " + detail);
  }
  return JobEnd::kFailed;
}

}  // namespace

JobEnd run_leased_job(WorkerClient& client, const ServeOptions& opt, const v1::LeaseResponse& lease,
                      std::string host, std::string worker_id) {
  return JobRun(client, opt, lease, std::move(host), std::move(worker_id)).run();
}

}  // namespace granlab::serve
