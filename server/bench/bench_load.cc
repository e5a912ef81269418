#include "bench_load.h"

#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <thread>

#include "dem/protocol.h"
#include "common/version.h"
#include "granlab.grpc.pb.h"

namespace granlab::bench {
namespace {

namespace fs = std::filesystem;
namespace pb = granlab::v1;
using nlohmann::json;

const char* kTinyScene =
    R"({"width_rmax":8,"height_rmax":28,"piston_rmax":4,"cycles":1,"strain_step":0.01,"eps_max":0.05})";

bool retryable(const grpc::Status& s) {
  return s.error_code() == grpc::StatusCode::UNAVAILABLE || s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ||
         s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED || s.error_code() == grpc::StatusCode::ABORTED;
}

// Reads the tiny run's JSON lines: the last load state, the first cycle, the job.
void take_rows(const fs::path& out, Rows& r) {
  std::ifstream in(out);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    json j = json::parse(line);
    const std::string t = j.value("type", "");
    if (t == "state") {
      // Take the last load state: a row with contacts and stresses, like most.
      if (r.state.is_null() || j.value("phase", "") == "load") r.state = j;
      ++r.tiny_states;
    } else if (t == "cycle" && r.cycle.is_null()) {
      r.cycle = j;
    } else if (t == "job") {
      r.job = j;
    }
  }
}

// One timed unary call: its latency when ok, else a counted error.
template <class Fn>
bool timed_call(const char* what, Lat& lat, int64_t& errors, Shared& sh, Fn fn) {
  grpc::ClientContext c;
  deadline(c);
  auto t0 = Clock::now();
  auto s = fn(c);
  if (s.ok()) return lat.add(t0), true;
  ++errors, sh.error(what, s);
  return false;
}

// Watch: time to the first event, then hang up. Past the server's
// --max-watches the stream is refused (RESOURCE_EXHAUSTED): counted, not an
// error; that is the server's admission control.
void watch_first_event(pb::Granlab::Stub& stub, int64_t sweep_id, Shared& sh, ClientStats& st) {
  grpc::ClientContext c;
  deadline(c);
  pb::WatchRequest q;
  q.set_sweep_id(sweep_id);
  auto t0 = Clock::now();
  auto reader = stub.Watch(&c, q);
  pb::WatchEvent ev;
  if (reader->Read(&ev)) {
    st.watch.add(t0);
    c.TryCancel();
    (void)reader->Finish();
  } else {
    auto s = reader->Finish();
    if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) ++st.watch_refused;
    else ++st.errors, sh.error("Watch", s);
  }
}

// Calls fn (a unary RPC) until ok or a non-retryable error; latency of the successful attempt.
template <class Fn>
grpc::Status with_retry(Fn fn, Lat* lat, WorkerStats& st) {
  int backoff_ms = 10;
  for (int attempt = 0;; ++attempt) {
    grpc::ClientContext c;
    deadline(c);
    auto t0 = Clock::now();
    grpc::Status s = fn(c);
    if (s.ok()) {
      if (lat) lat->add(t0);
      return s;
    }
    if (!retryable(s) || attempt >= 50) return s;
    ++st.retries;
    std::this_thread::sleep_for(std::chrono::milliseconds(backoff_ms));
    backoff_ms = std::min(1000, backoff_ms * 2);
  }
}

// One leased job of a fake worker, from the heartbeat to Complete; the first
// failed call abandons it.
class LeasedJob {
 public:
  LeasedJob(pb::Worker::Stub& stub, const pb::LeaseResponse& lr, const Rows& rows, int batch_rows, Shared& sh,
            WorkerStats& st)
      : stub_(stub), job_(lr.job_id()), lease_(lr.lease_id()), scene_json_(lr.scene_json()), rows_(rows),
        batch_rows_(batch_rows), sh_(sh), st_(st) {}

  void run(int first_index) {
    const int n = static_cast<int>(rows_.states.size());
    heartbeat();
    if (batch_rows_ == 1) {
      for (int i = first_index; ok_ && i < n; ++i)
        if (report(pb::ReportRequest::STATE, i, rows_.states[i], "Report")) ++st_.acked_states, st_.acks.push_back({job_, 1, i});
    } else {
      for (int i = first_index; ok_ && i < n; i += batch_rows_) report_batch(i, std::min(n, i + batch_rows_));
    }
    // the cycle row, then the checkpoint "after the finished cycle"
    if (ok_ && report(pb::ReportRequest::CYCLE, 1, rows_.cycle_json, "Report cycle"))
      ++st_.acked_cycles, st_.acks.push_back({job_, 2, 1});
    if (ok_) checkpoint(n);
    if (ok_) complete();
  }

 private:
  template <class Req>
  Req leased() const {
    Req q;
    q.set_job_id(job_);
    q.set_lease_id(lease_);
    return q;
  }
  template <class Fn>
  bool call(const char* what, Lat* lat, Fn fn) {
    auto s = with_retry(fn, lat, st_);
    if (s.ok()) return true;
    ++st_.errors, ++st_.abandoned, sh_.error(std::string(what) + " job " + std::to_string(job_), s);
    ok_ = false;
    return false;
  }
  void heartbeat() {
    auto q = leased<pb::HeartbeatRequest>();
    pb::HeartbeatResponse r;
    call("Heartbeat", nullptr, [&](grpc::ClientContext& c) { return stub_.Heartbeat(&c, q, &r); });
  }
  bool report(pb::ReportRequest::Kind kind, int64_t index, const std::string& row, const char* what) {
    auto q = leased<pb::ReportRequest>();
    q.set_kind(kind);
    q.set_index(index);
    q.set_json(row);
    pb::ReportResponse r;
    return call(what, &st_.report, [&](grpc::ClientContext& c) { return stub_.Report(&c, q, &r); });
  }
  // States [from, to) in one ReportBatch.
  void report_batch(int from, int to) {
    auto q = leased<pb::ReportBatchRequest>();
    for (int i = from; i < to; ++i) {
      auto* r = q.add_rows();
      r->set_kind(pb::ReportRequest::STATE);
      r->set_index(i);
      r->set_json(rows_.states[i]);
    }
    pb::ReportResponse r;
    if (!call("ReportBatch", &st_.report, [&](grpc::ClientContext& c) { return stub_.ReportBatch(&c, q, &r); }))
      return;
    for (int i = from; i < to; ++i) ++st_.acked_states, st_.acks.push_back({job_, 1, i});
  }
  void checkpoint(int next_index) {
    auto q = leased<pb::CheckpointRequest>();
    q.set_next_index(next_index);
    // The server stores only a checkpoint of the leased job's own scene; the
    // deposition of a tiny scene is cheap next to the calls timed here.
    auto scene = Scene::from_json(json::parse(scene_json_));
    auto proto = scene.ok() ? Protocol::create(*scene) : Result<Protocol>(scene.status());
    if (!proto.ok()) {
      ++st_.errors, ++st_.abandoned, ok_ = false;
      sh_.error("checkpoint of job " + std::to_string(job_),
                grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, proto.status().message()));
      return;
    }
    q.set_data(proto->checkpoint());
    pb::ReportResponse r;
    call("UploadCheckpoint", &st_.checkpoint, [&](grpc::ClientContext& c) { return stub_.UploadCheckpoint(&c, q, &r); });
  }
  void complete() {
    auto q = leased<pb::CompleteRequest>();
    q.set_job_json(rows_.job_json);
    pb::ReportResponse r;
    if (call("Complete", &st_.complete, [&](grpc::ClientContext& c) { return stub_.Complete(&c, q, &r); }))
      ++st_.completed;
  }

  pb::Worker::Stub& stub_;
  const int64_t job_, lease_;
  const std::string scene_json_;
  const Rows& rows_;
  const int batch_rows_;
  Shared& sh_;
  WorkerStats& st_;
  bool ok_ = true;
};

}  // namespace

double Lat::pct(double q) {
  if (ms.empty()) return NAN;
  std::sort(ms.begin(), ms.end());
  // nearest rank: the smallest value with at least q of the samples at or below it
  const double rank = std::ceil(q * static_cast<double>(ms.size()));
  const size_t i = rank < 1 ? 0 : std::min(ms.size() - 1, static_cast<size_t>(rank) - 1);
  return ms[i];
}

bool make_rows(const std::string& worker_bin, const fs::path& dir, int n, Rows& r) {
  const fs::path scene = dir / "tiny_scene.json", out = dir / "tiny_run.jsonl", err = dir / "tiny_run.err",
                 ckpt = dir / "tiny_run.ckpt";
  std::ofstream(scene) << kTinyScene << "\n";
  const pid_t pid = spawn({worker_bin, "run", "--json", scene.string(), "--checkpoint", ckpt.string()},
                          out.string(), err.string());
  if (pid < 0) return fail_msg("cannot start " + worker_bin), false;
  struct rusage ru{};
  auto st = wait_child(pid, 300, &ru);
  if (!st || !WIFEXITED(*st) || WEXITSTATUS(*st) != 0) {
    if (!st) kill(pid, SIGKILL), waitpid(pid, nullptr, 0);
    return fail_msg(worker_bin + " run failed: " + read_file(err)), false;
  }
  take_rows(out, r);
  r.checkpoint = read_file(ckpt);
  if (r.state.is_null() || r.cycle.is_null() || r.job.is_null() || r.checkpoint.empty())
    return fail_msg("the tiny run gave no state/cycle/job row or no checkpoint"), false;
  const double cpu = ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6 + ru.ru_stime.tv_sec + ru.ru_stime.tv_usec * 1e-6;
  r.tiny_cpu_per_state_s = cpu / r.tiny_states;
  for (int i = 0; i < n; ++i) {
    json s = r.state;
    s["index"] = i;
    s["cycle"] = 1;
    s["cycle_index"] = i;
    r.states.push_back(s.dump());
  }
  json c = r.cycle;
  c["cycle"] = 1;
  r.cycle_json = c.dump();
  json jb = r.job;
  jb["states"] = n;
  jb["cycles"] = 1;
  r.job_json = jb.dump();
  return true;
}

pb::SubmitSweepRequest tiny_sweep(const std::string& name, int seeds, int64_t first_seed) {
  pb::SubmitSweepRequest rq;
  auto* spec = rq.mutable_spec();
  spec->set_name(name);
  spec->set_seeds(seeds);
  spec->set_first_seed(first_seed);
  spec->set_cycles(1);
  spec->add_mu(0.3);
  spec->set_base_scene_json(kTinyScene);
  return rq;
}

std::shared_ptr<grpc::Channel> channel(const std::string& addr) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // one TCP connection per thread, like separate processes
  return grpc::CreateCustomChannel(addr, grpc::InsecureChannelCredentials(), args);
}

void deadline(grpc::ClientContext& c, double s) {
  c.set_deadline(std::chrono::system_clock::now() + std::chrono::microseconds(static_cast<int64_t>(s * 1e6)));
}

void Shared::error(const std::string& what, const grpc::Status& s) {
  std::lock_guard<std::mutex> lk(err_mu);
  if (errors_printed++ < 10)
    std::fprintf(stderr, "granlab-service-bench: %s: %d %s\n", what.c_str(), static_cast<int>(s.error_code()),
                 s.error_message().c_str());
}

void ClientStats::merge(const ClientStats& x) {
  submit.merge(x.submit), get_sweep.merge(x.get_sweep), list_jobs.merge(x.list_jobs);
  get_table.merge(x.get_table), watch.merge(x.watch), watch_refused += x.watch_refused;
  sweeps += x.sweeps, jobs += x.jobs, known += x.known, errors += x.errors;
}

void WorkerStats::merge(const WorkerStats& x) {
  lease.merge(x.lease), report.merge(x.report), checkpoint.merge(x.checkpoint), complete.merge(x.complete);
  leases_empty += x.leases_empty, jobs += x.jobs, completed += x.completed, abandoned += x.abandoned;
  errors += x.errors, retries += x.retries, acked_states += x.acked_states, acked_cycles += x.acked_cycles;
  acks.insert(acks.end(), x.acks.begin(), x.acks.end());
}

void client_loop(const std::string& addr, int id, Shared& sh, ClientStats& st) {
  auto stub = pb::Granlab::NewStub(channel(addr));
  for (int n = 0; !sh.stop.load(); ++n) {
    const int seeds = 1 + n % 3;
    // unique seeds: no de-duplication
    const auto rq = tiny_sweep("bench c" + std::to_string(id) + " #" + std::to_string(n), seeds,
                               1 + sh.seed_counter.fetch_add(seeds));
    pb::SubmitSweepResponse rs;
    if (!timed_call("SubmitSweep", st.submit, st.errors, sh,
                    [&](grpc::ClientContext& c) { return stub->SubmitSweep(&c, rq, &rs); })) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      continue;
    }
    ++st.sweeps, st.jobs += rs.jobs(), st.known += rs.known();
    pb::GetSweepRequest gs;
    gs.set_sweep_id(rs.sweep_id());
    pb::Sweep sweep;
    timed_call("GetSweep", st.get_sweep, st.errors, sh, [&](grpc::ClientContext& c) { return stub->GetSweep(&c, gs, &sweep); });
    pb::ListJobsRequest lj;
    lj.set_sweep_id(rs.sweep_id());
    pb::ListJobsResponse jobs;
    timed_call("ListJobs", st.list_jobs, st.errors, sh, [&](grpc::ClientContext& c) { return stub->ListJobs(&c, lj, &jobs); });
    pb::GetTableRequest gt;
    gt.set_table("mohr");
    gt.set_sweep_id(rs.sweep_id());
    pb::Table table;
    timed_call("GetTable", st.get_table, st.errors, sh, [&](grpc::ClientContext& c) { return stub->GetTable(&c, gt, &table); });
    watch_first_event(*stub, rs.sweep_id(), sh, st);
  }
}

void worker_loop(const std::string& addr, int id, const Rows& rows, int batch_rows, Shared& sh, WorkerStats& st) {
  auto stub = pb::Worker::NewStub(channel(addr));
  while (!sh.stop.load()) {
    pb::LeaseRequest lq;
    lq.set_worker_host("bench-host");
    lq.set_worker_id("bench-worker-" + std::to_string(id));
    lq.set_code_version(granlab::kGitDescribe);  // the server child is of this build
    lq.set_physics_version(granlab::kPhysicsVersion);
    pb::LeaseResponse lr;
    if (!timed_call("Lease", st.lease, st.errors, sh, [&](grpc::ClientContext& c) { return stub->Lease(&c, lq, &lr); })) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    if (!lr.has_job()) {
      ++st.leases_empty;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));  // a real worker waits 1-5 s
      continue;
    }
    ++st.jobs;
    LeasedJob(*stub, lr, rows, batch_rows, sh, st).run(static_cast<int>(lr.next_index()));
  }
}

}  // namespace granlab::bench
