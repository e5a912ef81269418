// granlab-service-bench: granlab-server under load on loopback, with real
// processes.
//
//  1. `granlab-worker run --json` on a tiny scene gives one real state row,
//     one real cycle row, one real job row and a real checkpoint.
//  2. `granlab-server serve --listen 127.0.0.1:0 --workers 0` on a fresh
//     database is started as a child process.
//  3. For --seconds: client threads submit small sweeps (1-3 jobs, unique
//     seeds) and read them back (GetSweep, ListJobs, GetTable mohr); fake
//     worker threads Lease, Heartbeat, Report N states (the real row with its
//     "index" rewritten) and one cycle row, UploadCheckpoint once, Complete.
//     Each worker then finishes the job it holds.
//  4. The server is stopped (SIGTERM) and its database opened read-only: every
//     acknowledged (job, kind, index) must be there.
#include "service_bench.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>
#include <sqlite3.h>

#include "granlab.grpc.pb.h"
#include "granlab.pb.h"

namespace granlab::bench {
namespace {

namespace fs = std::filesystem;
namespace pb = granlab::v1;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

void fail_msg(const std::string& m) { std::fprintf(stderr, "granlab-service-bench: %s\n", m.c_str()); }

// ------------------------------------------------------------------ processes

// fork/exec argv with stdout/stderr redirected to files ("" = inherit).
pid_t spawn(const std::vector<std::string>& argv, const std::string& out, const std::string& err) {
  std::vector<char*> a;
  for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
  a.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    if (!out.empty()) {
      int fd = open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) dup2(fd, 1), close(fd);
    }
    if (!err.empty()) {
      int fd = open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) dup2(fd, 2), close(fd);
    }
    execv(a[0], a.data());
    std::fprintf(stderr, "exec %s: %s\n", a[0], std::strerror(errno));
    _exit(127);
  }
  return pid;
}

// utime + stime of a live process, seconds.
std::optional<double> proc_cpu_s(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string s((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const auto rp = s.rfind(')');
  if (rp == std::string::npos) return std::nullopt;
  std::istringstream in(s.substr(rp + 2));  // fields from 3 (state) on
  std::vector<std::string> fld;
  std::string w;
  while (in >> w) fld.push_back(w);
  if (fld.size() < 13) return std::nullopt;
  const double tck = static_cast<double>(sysconf(_SC_CLK_TCK));
  return (std::stod(fld[11]) + std::stod(fld[12])) / tck;  // fields 14 and 15
}

std::string proc_status_field(pid_t pid, const std::string& key) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key + ":", 0) == 0) {
      std::string v = line.substr(key.size() + 1);
      v.erase(0, v.find_first_not_of(" \t"));
      return v;
    }
  return "";
}

// Waits for a child up to timeout_s; returns its wait status or nullopt.
std::optional<int> wait_child(pid_t pid, double timeout_s, struct rusage* ru = nullptr) {
  const auto t0 = Clock::now();
  for (;;) {
    int st = 0;
    const pid_t r = ru ? wait4(pid, &st, WNOHANG, ru) : waitpid(pid, &st, WNOHANG);
    if (r == pid) return st;
    if (r < 0) return std::nullopt;
    if (since(t0) > timeout_s) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

std::string read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

fs::path self_dir() {
  std::error_code ec;
  auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : p.parent_path();
}

// ---------------------------------------------------------------- statistics

struct Lat {
  std::vector<double> ms;
  void add(Clock::time_point t0) { ms.push_back(since(t0) * 1e3); }
  void merge(const Lat& o) { ms.insert(ms.end(), o.ms.begin(), o.ms.end()); }
  double pct(double q) {
    if (ms.empty()) return NAN;
    std::sort(ms.begin(), ms.end());
    // nearest rank: the smallest value with at least q of the samples at or below it
    const double rank = std::ceil(q * static_cast<double>(ms.size()));
    const size_t i = rank < 1 ? 0 : std::min(ms.size() - 1, static_cast<size_t>(rank) - 1);
    return ms[i];
  }
};

// ------------------------------------------------------------------ the rows

struct Rows {
  json state;                       // one real state row
  json cycle;                       // the real cycle row
  json job;                         // the real job row
  std::string checkpoint;           // a real checkpoint
  std::vector<std::string> states;  // the state row with index 0..N-1
  std::string cycle_json;           // cycle 1
  std::string job_json;             // "states" = N
  double tiny_cpu_per_state_s = 0;  // what the tiny scene cost the real worker
  int tiny_states = 0;
};

const char* kTinyScene =
    R"({"width_rmax":8,"height_rmax":28,"piston_rmax":4,"cycles":1,"strain_step":0.01,"eps_max":0.05})";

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

// --------------------------------------------------------------- the threads

std::shared_ptr<grpc::Channel> channel(const std::string& addr) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // one TCP connection per thread, like separate processes
  return grpc::CreateCustomChannel(addr, grpc::InsecureChannelCredentials(), args);
}

void deadline(grpc::ClientContext& c, double s = 30) {
  c.set_deadline(std::chrono::system_clock::now() + std::chrono::microseconds(static_cast<int64_t>(s * 1e6)));
}

bool retryable(const grpc::Status& s) {
  return s.error_code() == grpc::StatusCode::UNAVAILABLE || s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ||
         s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED || s.error_code() == grpc::StatusCode::ABORTED;
}

struct Shared {
  std::atomic<bool> stop{false};
  std::atomic<int64_t> seed_counter{0};
  std::mutex err_mu;
  int errors_printed = 0;
  void error(const std::string& what, const grpc::Status& s) {
    std::lock_guard<std::mutex> lk(err_mu);
    if (errors_printed++ < 10)
      std::fprintf(stderr, "granlab-service-bench: %s: %d %s\n", what.c_str(), static_cast<int>(s.error_code()),
                   s.error_message().c_str());
  }
};

struct ClientStats {
  Lat submit, get_sweep, list_jobs, get_table, watch;
  int64_t sweeps = 0, jobs = 0, known = 0, errors = 0, watch_refused = 0;
};

void client_loop(const std::string& addr, int id, Shared& sh, ClientStats& st) {
  auto stub = pb::Granlab::NewStub(channel(addr));
  int n = 0;
  while (!sh.stop.load()) {
    pb::SubmitSweepRequest rq;
    auto* spec = rq.mutable_spec();
    spec->set_name("bench c" + std::to_string(id) + " #" + std::to_string(n));
    const int seeds = 1 + n % 3;
    spec->set_seeds(seeds);
    spec->set_first_seed(1 + sh.seed_counter.fetch_add(seeds));  // unique: no de-duplication
    spec->set_cycles(1);
    spec->add_mu(0.3);
    spec->set_base_scene_json(kTinyScene);
    ++n;
    pb::SubmitSweepResponse rs;
    {
      grpc::ClientContext c;
      deadline(c);
      auto t0 = Clock::now();
      auto s = stub->SubmitSweep(&c, rq, &rs);
      if (!s.ok()) {
        ++st.errors, sh.error("SubmitSweep", s);
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        continue;
      }
      st.submit.add(t0);
      ++st.sweeps, st.jobs += rs.jobs(), st.known += rs.known();
    }
    {
      grpc::ClientContext c;
      deadline(c);
      pb::GetSweepRequest q;
      q.set_sweep_id(rs.sweep_id());
      pb::Sweep r;
      auto t0 = Clock::now();
      auto s = stub->GetSweep(&c, q, &r);
      if (s.ok()) st.get_sweep.add(t0);
      else ++st.errors, sh.error("GetSweep", s);
    }
    {
      grpc::ClientContext c;
      deadline(c);
      pb::ListJobsRequest q;
      q.set_sweep_id(rs.sweep_id());
      pb::ListJobsResponse r;
      auto t0 = Clock::now();
      auto s = stub->ListJobs(&c, q, &r);
      if (s.ok()) st.list_jobs.add(t0);
      else ++st.errors, sh.error("ListJobs", s);
    }
    {
      grpc::ClientContext c;
      deadline(c);
      pb::GetTableRequest q;
      q.set_table("mohr");
      q.set_sweep_id(rs.sweep_id());
      pb::Table r;
      auto t0 = Clock::now();
      auto s = stub->GetTable(&c, q, &r);
      if (s.ok()) st.get_table.add(t0);
      else ++st.errors, sh.error("GetTable", s);
    }
    {
      // Watch: time to the first event, then hang up. Past the server's
      // --max-watches the stream is refused (RESOURCE_EXHAUSTED): counted,
      // not an error; that is the server's admission control.
      grpc::ClientContext c;
      deadline(c);
      pb::WatchRequest q;
      q.set_sweep_id(rs.sweep_id());
      auto t0 = Clock::now();
      auto reader = stub->Watch(&c, q);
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
  }
}

struct Ack {
  int64_t job;
  int32_t kind;  // 1 state, 2 cycle
  int64_t idx;
};

struct WorkerStats {
  Lat lease, report, checkpoint, complete;
  int64_t leases_empty = 0, jobs = 0, completed = 0, abandoned = 0, errors = 0, retries = 0;
  int64_t acked_states = 0, acked_cycles = 0;
  std::vector<Ack> acks;
};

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

void worker_loop(const std::string& addr, int id, const Rows& rows, Shared& sh, WorkerStats& st) {
  auto stub = pb::Worker::NewStub(channel(addr));
  const int n = static_cast<int>(rows.states.size());
  while (!sh.stop.load()) {
    pb::LeaseRequest lq;
    lq.set_worker_host("bench-host");
    lq.set_worker_id("bench-worker-" + std::to_string(id));
    pb::LeaseResponse lr;
    {
      grpc::ClientContext c;
      deadline(c);
      auto t0 = Clock::now();
      auto s = stub->Lease(&c, lq, &lr);
      if (!s.ok()) {
        ++st.errors, sh.error("Lease", s);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        continue;
      }
      st.lease.add(t0);
    }
    if (!lr.has_job()) {
      ++st.leases_empty;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));  // a real worker waits 1-5 s
      continue;
    }
    ++st.jobs;
    const int64_t job = lr.job_id(), lease = lr.lease_id();
    bool ok = true;
    auto give_up = [&](const char* what, const grpc::Status& s) {
      ++st.errors, ++st.abandoned, sh.error(std::string(what) + " job " + std::to_string(job), s);
      ok = false;
    };
    {
      pb::HeartbeatRequest q;
      q.set_job_id(job);
      q.set_lease_id(lease);
      pb::HeartbeatResponse r;
      auto s = with_retry([&](grpc::ClientContext& c) { return stub->Heartbeat(&c, q, &r); }, nullptr, st);
      if (!s.ok()) give_up("Heartbeat", s);
    }
    for (int i = static_cast<int>(lr.next_index()); ok && i < n; ++i) {
      pb::ReportRequest q;
      q.set_job_id(job);
      q.set_lease_id(lease);
      q.set_kind(pb::ReportRequest::STATE);
      q.set_index(i);
      q.set_json(rows.states[i]);
      pb::ReportResponse r;
      auto s = with_retry([&](grpc::ClientContext& c) { return stub->Report(&c, q, &r); }, &st.report, st);
      if (!s.ok()) {
        give_up("Report", s);
        break;
      }
      ++st.acked_states;
      st.acks.push_back({job, 1, i});
    }
    if (ok) {  // the cycle row, then the checkpoint "after the finished cycle"
      pb::ReportRequest q;
      q.set_job_id(job);
      q.set_lease_id(lease);
      q.set_kind(pb::ReportRequest::CYCLE);
      q.set_index(1);
      q.set_json(rows.cycle_json);
      pb::ReportResponse r;
      auto s = with_retry([&](grpc::ClientContext& c) { return stub->Report(&c, q, &r); }, &st.report, st);
      if (!s.ok()) give_up("Report cycle", s);
      else ++st.acked_cycles, st.acks.push_back({job, 2, 1});
    }
    if (ok) {
      pb::CheckpointRequest q;
      q.set_job_id(job);
      q.set_lease_id(lease);
      q.set_next_index(n);
      q.set_data(rows.checkpoint);
      pb::ReportResponse r;
      auto s = with_retry([&](grpc::ClientContext& c) { return stub->UploadCheckpoint(&c, q, &r); },
                          &st.checkpoint, st);
      if (!s.ok()) give_up("UploadCheckpoint", s);
    }
    if (ok) {
      pb::CompleteRequest q;
      q.set_job_id(job);
      q.set_lease_id(lease);
      q.set_job_json(rows.job_json);
      pb::ReportResponse r;
      auto s = with_retry([&](grpc::ClientContext& c) { return stub->Complete(&c, q, &r); }, &st.complete, st);
      if (!s.ok()) give_up("Complete", s);
      else ++st.completed;
    }
  }
}

// ---------------------------------------------------------------- verifying

struct Verify {
  int64_t db_states = -1, db_cycles = -1, db_done = -1, db_jobs = -1, missing = -1;
};

bool verify(const fs::path& db_path, const std::vector<Ack>& acks, Verify& v) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    fail_msg("cannot open " + db_path.string() + " read-only: " + (db ? sqlite3_errmsg(db) : "?"));
    sqlite3_close(db);
    return false;
  }
  auto scalar = [&](const char* sql) -> int64_t {
    sqlite3_stmt* st = nullptr;
    int64_t r = -1;
    if (sqlite3_prepare_v2(db, sql, -1, &st, nullptr) == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW)
      r = sqlite3_column_int64(st, 0);
    else
      fail_msg(std::string(sql) + ": " + sqlite3_errmsg(db));
    sqlite3_finalize(st);
    return r;
  };
  v.db_states = scalar("SELECT COUNT(*) FROM states");
  v.db_cycles = scalar("SELECT COUNT(*) FROM cycles");
  v.db_done = scalar("SELECT COUNT(*) FROM jobs WHERE status = 'done'");
  v.db_jobs = scalar("SELECT COUNT(*) FROM jobs");
  sqlite3_stmt *qs = nullptr, *qc = nullptr;
  bool ok = sqlite3_prepare_v2(db, "SELECT 1 FROM states WHERE job_id = ? AND idx = ?", -1, &qs, nullptr) == SQLITE_OK &&
            sqlite3_prepare_v2(db, "SELECT 1 FROM cycles WHERE job_id = ? AND cycle = ?", -1, &qc, nullptr) == SQLITE_OK;
  if (ok) {
    v.missing = 0;
    for (const Ack& a : acks) {
      sqlite3_stmt* q = a.kind == 1 ? qs : qc;
      sqlite3_reset(q);
      sqlite3_bind_int64(q, 1, a.job);
      sqlite3_bind_int64(q, 2, a.idx);
      const int rc = sqlite3_step(q);
      if (rc != SQLITE_ROW) {
        if (rc != SQLITE_DONE) fail_msg(std::string("lookup: ") + sqlite3_errmsg(db));
        if (v.missing++ < 10)
          std::fprintf(stderr, "granlab-service-bench: MISSING job %lld %s %lld\n", static_cast<long long>(a.job),
                       a.kind == 1 ? "state" : "cycle", static_cast<long long>(a.idx));
      }
    }
  } else {
    fail_msg(std::string("prepare: ") + sqlite3_errmsg(db));
  }
  sqlite3_finalize(qs);
  sqlite3_finalize(qc);
  sqlite3_close(db);
  return ok && v.db_states >= 0 && v.db_cycles >= 0;
}

void kv(const char* k, double v) { std::printf("%s=%.6g\n", k, v); }
void kv(const char* k, int64_t v) { std::printf("%s=%lld\n", k, static_cast<long long>(v)); }
void kv(const char* k, const std::string& v) { std::printf("%s=%s\n", k, v.c_str()); }

}  // namespace

int run(const Options& opt) {
  const fs::path here = self_dir();
  const std::string server_bin = opt.server_bin.empty() ? (here / "granlab-server").string() : opt.server_bin;
  const std::string worker_bin = opt.worker_bin.empty() ? (here / "granlab-worker").string() : opt.worker_bin;
  for (const auto& b : {server_bin, worker_bin})
    if (access(b.c_str(), X_OK) != 0) return fail_msg("not an executable: " + b), 1;

  std::string parent = opt.tmp_dir;
  if (parent.empty()) parent = std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp";
  std::string tmpl = (fs::path(parent) / "granlab-service-bench.XXXXXX").string();
  if (!mkdtemp(tmpl.data())) return fail_msg("mkdtemp in " + parent + ": " + std::strerror(errno)), 1;
  const fs::path dir = tmpl;
  const fs::path db_path = dir / "bench.db", port_file = dir / "port", log = dir / "server.log";
  auto cleanup = [&] {
    if (!opt.keep) {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  };

  Rows rows;
  if (!make_rows(worker_bin, dir, opt.states_per_job, rows)) return cleanup(), 1;

  const pid_t server = spawn({server_bin, "serve", "--listen", "127.0.0.1:0", "--port-file", port_file.string(),
                              "--db", db_path.string(), "--workers", "0", "--lease-seconds", "30"},
                             log.string(), log.string() + ".err");
  if (server < 0) return fail_msg("cannot start " + server_bin), cleanup(), 1;
  auto stop_server = [&](double grace) -> std::optional<int> {
    kill(server, SIGTERM);
    auto st = wait_child(server, grace);
    if (!st) {
      fail_msg("server did not stop in time: SIGKILL");
      kill(server, SIGKILL);
      waitpid(server, nullptr, 0);
    }
    return st;
  };
  int port = 0;
  for (const auto t0 = Clock::now(); port == 0; std::this_thread::sleep_for(std::chrono::milliseconds(20))) {
    if (int st = 0; waitpid(server, &st, WNOHANG) == server)
      return fail_msg("server exited at start:\n" + read_file(log.string() + ".err")), cleanup(), 1;
    if (since(t0) > 30) return fail_msg("server wrote no port file in 30 s"), stop_server(10), cleanup(), 1;
    std::ifstream pf(port_file);
    if (!(pf >> port)) port = 0;
  }
  const std::string addr = "127.0.0.1:" + std::to_string(port);
  if (!channel(addr)->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10)))
    return fail_msg("cannot connect to " + addr), stop_server(10), cleanup(), 1;

  std::error_code ec;
  auto fs_type = [&] {
    std::ifstream m("/proc/mounts");
    std::string dev, mnt, type, rest, best_type = "?";
    size_t best = 0;
    const std::string d = fs::canonical(dir, ec).string();
    while (m >> dev >> mnt >> type && std::getline(m, rest))
      if (d.rfind(mnt, 0) == 0 && mnt.size() >= best) best = mnt.size(), best_type = type;
    return best_type;
  }();

  Shared sh;
  // Preload (untimed): sweeps of up to 1000 seeds, seeds after the clients' range.
  int64_t preloaded = 0;
  {
    auto stub = pb::Granlab::NewStub(channel(addr));
    int64_t next_seed = int64_t{1} << 40;
    for (int k = 0; preloaded < opt.preload_jobs; ++k) {
      const int seeds = static_cast<int>(std::min<int64_t>(1000, opt.preload_jobs - preloaded));
      pb::SubmitSweepRequest rq;
      auto* spec = rq.mutable_spec();
      spec->set_name("bench preload #" + std::to_string(k));
      spec->set_seeds(seeds);
      spec->set_first_seed(next_seed);
      spec->set_cycles(1);
      spec->add_mu(0.3);
      spec->set_base_scene_json(kTinyScene);
      next_seed += seeds;
      pb::SubmitSweepResponse rs;
      grpc::ClientContext c;
      deadline(c, 300);
      auto s = stub->SubmitSweep(&c, rq, &rs);
      if (!s.ok()) return fail_msg("preload SubmitSweep: " + s.error_message()), stop_server(10), cleanup(), 1;
      preloaded += rs.jobs();
    }
  }
  std::vector<ClientStats> cs(opt.clients);
  std::vector<WorkerStats> ws(opt.workers);
  const double cpu0 = proc_cpu_s(server).value_or(NAN);
  const auto t0 = Clock::now();
  std::vector<std::thread> th;
  for (int i = 0; i < opt.workers; ++i) th.emplace_back(worker_loop, addr, i, std::cref(rows), std::ref(sh), std::ref(ws[i]));
  for (int i = 0; i < opt.clients; ++i) th.emplace_back(client_loop, addr, i, std::ref(sh), std::ref(cs[i]));
  std::this_thread::sleep_for(std::chrono::duration<double>(opt.seconds));
  sh.stop = true;
  for (auto& t : th) t.join();
  const double wall = since(t0);
  const double cpu1 = proc_cpu_s(server).value_or(NAN);
  const std::string rss = proc_status_field(server, "VmHWM");
  const auto server_status = stop_server(60);

  ClientStats c;
  for (auto& x : cs) {
    c.submit.merge(x.submit), c.get_sweep.merge(x.get_sweep), c.list_jobs.merge(x.list_jobs);
    c.get_table.merge(x.get_table), c.watch.merge(x.watch), c.watch_refused += x.watch_refused;
    c.sweeps += x.sweeps, c.jobs += x.jobs, c.known += x.known, c.errors += x.errors;
  }
  WorkerStats w;
  for (auto& x : ws) {
    w.lease.merge(x.lease), w.report.merge(x.report), w.checkpoint.merge(x.checkpoint), w.complete.merge(x.complete);
    w.leases_empty += x.leases_empty, w.jobs += x.jobs, w.completed += x.completed, w.abandoned += x.abandoned;
    w.errors += x.errors, w.retries += x.retries, w.acked_states += x.acked_states, w.acked_cycles += x.acked_cycles;
    w.acks.insert(w.acks.end(), x.acks.begin(), x.acks.end());
  }
  const int64_t acked = w.acked_states + w.acked_cycles;

  Verify v;
  const bool verified = verify(db_path, w.acks, v);

  const double cpu = cpu1 - cpu0;
  const double cpu_per_report = acked > 0 ? cpu / acked : NAN;
  const double rows_per_s = acked / wall;
  constexpr double kWorkerCpuPerState = 1.0;  // full-size state: >= 1 s of worker compute even at best

  kv("clients", static_cast<int64_t>(opt.clients));
  kv("workers", static_cast<int64_t>(opt.workers));
  kv("seconds_requested", opt.seconds);
  kv("wall_s", wall);
  kv("host_cores", static_cast<int64_t>(std::thread::hardware_concurrency()));
  kv("db_filesystem", fs_type);
  kv("states_per_job", static_cast<int64_t>(opt.states_per_job));
  kv("state_row_bytes", static_cast<int64_t>(rows.states.empty() ? 0 : rows.states[0].size()));
  kv("checkpoint_bytes", static_cast<int64_t>(rows.checkpoint.size()));
  kv("jobs_preloaded", preloaded);
  kv("sweeps_submitted", c.sweeps);
  kv("jobs_submitted", c.jobs);
  kv("jobs_known", c.known);
  kv("client_errors", c.errors);
  kv("jobs_leased", w.jobs);
  kv("jobs_completed", w.completed);
  kv("jobs_abandoned", w.abandoned);
  kv("leases_empty", w.leases_empty);
  kv("worker_errors", w.errors);
  kv("worker_retries", w.retries);
  kv("reports_acked", acked);
  kv("reports_acked_states", w.acked_states);
  kv("reports_acked_cycles", w.acked_cycles);
  kv("reports_per_s", rows_per_s);
  kv("submit_p50_ms", c.submit.pct(0.50));
  kv("submit_p99_ms", c.submit.pct(0.99));
  kv("get_sweep_p50_ms", c.get_sweep.pct(0.50));
  kv("get_sweep_p99_ms", c.get_sweep.pct(0.99));
  kv("list_jobs_p50_ms", c.list_jobs.pct(0.50));
  kv("list_jobs_p99_ms", c.list_jobs.pct(0.99));
  kv("get_table_p50_ms", c.get_table.pct(0.50));
  kv("get_table_p99_ms", c.get_table.pct(0.99));
  kv("watch_first_event_p50_ms", c.watch.pct(0.50));
  kv("watch_first_event_p99_ms", c.watch.pct(0.99));
  kv("watches_refused", c.watch_refused);
  kv("lease_p50_ms", w.lease.pct(0.50));
  kv("lease_p99_ms", w.lease.pct(0.99));
  kv("report_p50_ms", w.report.pct(0.50));
  kv("report_p99_ms", w.report.pct(0.99));
  kv("checkpoint_p50_ms", w.checkpoint.pct(0.50));
  kv("checkpoint_p99_ms", w.checkpoint.pct(0.99));
  kv("complete_p50_ms", w.complete.pct(0.50));
  kv("complete_p99_ms", w.complete.pct(0.99));
  kv("server_cpu_s", cpu);
  kv("server_cpu_per_wall_s", cpu / wall);
  kv("server_cpu_per_report_ms", cpu_per_report * 1e3);
  kv("server_max_rss", rss.empty() ? std::string("?") : rss);
  kv("server_exit", server_status ? (WIFEXITED(*server_status) ? std::to_string(WEXITSTATUS(*server_status))
                                                               : "signal " + std::to_string(WTERMSIG(*server_status)))
                                  : std::string("killed"));
  kv("db_states", v.db_states);
  kv("db_cycles", v.db_cycles);
  kv("db_rows", v.db_states + v.db_cycles);
  kv("db_jobs", v.db_jobs);
  kv("db_jobs_done", v.db_done);
  kv("missing", v.missing);
  kv("db_rows_minus_acked", v.db_states + v.db_cycles - acked);
  // Extrapolation to the study's scale: a full-size state costs a worker
  // >= 1 s of CPU (conservative lower bound; often minutes).
  kv("tiny_scene_worker_cpu_per_state_s", rows.tiny_cpu_per_state_s);
  kv("assumed_worker_cpu_per_state_s", kWorkerCpuPerState);
  kv("workers_fed_at_measured_rate", rows_per_s * kWorkerCpuPerState);
  kv("workers_fed_per_server_core", 1.0 / (cpu_per_report / kWorkerCpuPerState));
  kv("server_cost_pct_of_worker_compute", 100.0 * cpu_per_report / kWorkerCpuPerState);
  if (opt.keep) kv("run_dir", dir.string());
  std::fflush(stdout);

  cleanup();
  if (!verified) return fail_msg("verification failed"), 1;
  if (v.missing != 0) return fail_msg(std::to_string(v.missing) + " acknowledged row(s) missing"), 1;
  if (acked == 0) return fail_msg("no report was acknowledged"), 1;
  return 0;
}

}  // namespace granlab::bench
