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

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <utility>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <sqlite3.h>

#include "bench_load.h"
#include "bench_process.h"
#include "granlab.grpc.pb.h"
#include "granlab.pb.h"

namespace granlab::bench {
namespace {

namespace fs = std::filesystem;
namespace pb = granlab::v1;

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

// The server child on a fresh database in dir, on loopback.
class ServerChild {
 public:
  ServerChild(const std::string& bin, const fs::path& dir)
      : db_path_(dir / "bench.db"), port_file_(dir / "port"), log_(dir / "server.log") {
    pid_ = spawn({bin, "serve", "--listen", "127.0.0.1:0", "--port-file", port_file_.string(), "--db",
                  db_path_.string(), "--workers", "0", "--lease-seconds", "30"},
                 log_.string(), log_.string() + ".err");
  }
  pid_t pid() const { return pid_; }
  const fs::path& db_path() const { return db_path_; }

  // The address once the server listens and answers; "" (said why) if it does not.
  std::string wait_ready() {
    int port = 0;
    for (const auto t0 = Clock::now(); port == 0; std::this_thread::sleep_for(std::chrono::milliseconds(20))) {
      if (int st = 0; waitpid(pid_, &st, WNOHANG) == pid_)
        return fail_msg("server exited at start:\n" + read_file(log_.string() + ".err")), "";
      if (since(t0) > 30) return fail_msg("server wrote no port file in 30 s"), stop(10), "";
      std::ifstream pf(port_file_);
      if (!(pf >> port)) port = 0;
    }
    const std::string addr = "127.0.0.1:" + std::to_string(port);
    if (!channel(addr)->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10)))
      return fail_msg("cannot connect to " + addr), stop(10), "";
    return addr;
  }

  // SIGTERM, then SIGKILL past grace seconds; the wait status when it exited.
  std::optional<int> stop(double grace) {
    kill(pid_, SIGTERM);
    auto st = wait_child(pid_, grace);
    if (!st) {
      fail_msg("server did not stop in time: SIGKILL");
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    return st;
  }

 private:
  fs::path db_path_, port_file_, log_;
  pid_t pid_ = -1;
};

// Untimed: sweeps of up to 1000 seeds, seeds after the clients' range. The
// jobs queued, or -1 (said why) when a submit failed.
int64_t preload(const std::string& addr, int64_t jobs) {
  int64_t preloaded = 0;
  auto stub = pb::Granlab::NewStub(channel(addr));
  int64_t next_seed = int64_t{1} << 40;
  for (int k = 0; preloaded < jobs; ++k) {
    const int seeds = static_cast<int>(std::min<int64_t>(1000, jobs - preloaded));
    const auto rq = tiny_sweep("bench preload #" + std::to_string(k), seeds, next_seed);
    next_seed += seeds;
    pb::SubmitSweepResponse rs;
    grpc::ClientContext c;
    deadline(c, 300);
    auto s = stub->SubmitSweep(&c, rq, &rs);
    if (!s.ok()) return fail_msg("preload SubmitSweep: " + s.error_message()), -1;
    preloaded += rs.jobs();
  }
  return preloaded;
}

// What the timed phase measured, all threads merged.
struct Load {
  ClientStats c;
  WorkerStats w;
  double wall = 0, server_cpu = NAN;
  std::string server_rss;
  int64_t acked() const { return w.acked_states + w.acked_cycles; }
};

Load run_load(const Options& opt, const std::string& addr, const Rows& rows, pid_t server) {
  Shared sh;
  std::vector<ClientStats> cs(opt.clients);
  std::vector<WorkerStats> ws(opt.workers);
  const double cpu0 = proc_cpu_s(server).value_or(NAN);
  const auto t0 = Clock::now();
  std::vector<std::thread> th;
  for (int i = 0; i < opt.workers; ++i) th.emplace_back(worker_loop, addr, i, std::cref(rows), opt.batch_rows, std::ref(sh), std::ref(ws[i]));
  for (int i = 0; i < opt.clients; ++i) th.emplace_back(client_loop, addr, i, std::ref(sh), std::ref(cs[i]));
  std::this_thread::sleep_for(std::chrono::duration<double>(opt.seconds));
  sh.stop = true;
  for (auto& t : th) t.join();
  Load l;
  l.wall = since(t0);
  l.server_cpu = proc_cpu_s(server).value_or(NAN) - cpu0;
  l.server_rss = proc_status_field(server, "VmHWM");
  for (auto& x : cs) l.c.merge(x);
  for (auto& x : ws) l.w.merge(x);
  return l;
}

std::string exit_text(const std::optional<int>& status) {
  if (!status) return "killed";
  return WIFEXITED(*status) ? std::to_string(WEXITSTATUS(*status)) : "signal " + std::to_string(WTERMSIG(*status));
}

void print_latencies(const char* name, Lat& lat) {
  kv((std::string(name) + "_p50_ms").c_str(), lat.pct(0.50));
  kv((std::string(name) + "_p99_ms").c_str(), lat.pct(0.99));
}

void print_report(const Options& opt, const Rows& rows, int64_t preloaded, Load& l, const std::string& fs_type,
                  const std::string& server_exit, const Verify& v) {
  ClientStats& c = l.c;
  WorkerStats& w = l.w;
  const int64_t acked = l.acked();
  const double cpu = l.server_cpu, wall = l.wall;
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
  kv("batch_rows", static_cast<int64_t>(opt.batch_rows));
  kv("state_row_bytes", static_cast<int64_t>(rows.states.empty() ? 0 : rows.states[0].size()));
  kv("checkpoint_bytes", static_cast<int64_t>(rows.checkpoint.size()));
  const std::pair<const char*, int64_t> counts[] = {
      {"jobs_preloaded", preloaded},      {"sweeps_submitted", c.sweeps},       {"jobs_submitted", c.jobs},
      {"jobs_known", c.known},            {"client_errors", c.errors},          {"jobs_leased", w.jobs},
      {"jobs_completed", w.completed},    {"jobs_abandoned", w.abandoned},      {"leases_empty", w.leases_empty},
      {"worker_errors", w.errors},        {"worker_retries", w.retries},        {"reports_acked", acked},
      {"reports_acked_states", w.acked_states}, {"reports_acked_cycles", w.acked_cycles}};
  for (const auto& [k, n] : counts) kv(k, n);
  kv("reports_per_s", rows_per_s);
  const std::pair<const char*, Lat*> latencies[] = {
      {"submit", &c.submit},       {"get_sweep", &c.get_sweep}, {"list_jobs", &c.list_jobs},
      {"get_table", &c.get_table}, {"watch_first_event", &c.watch}};
  for (const auto& [k, lat] : latencies) print_latencies(k, *lat);
  kv("watches_refused", c.watch_refused);
  const std::pair<const char*, Lat*> worker_latencies[] = {
      {"lease", &w.lease}, {"report", &w.report}, {"checkpoint", &w.checkpoint}, {"complete", &w.complete}};
  for (const auto& [k, lat] : worker_latencies) print_latencies(k, *lat);
  kv("server_cpu_s", cpu);
  kv("server_cpu_per_wall_s", cpu / wall);
  kv("server_cpu_per_report_ms", cpu_per_report * 1e3);  // per stored row
  kv("rows_per_s", rows_per_s);
  kv("server_max_rss", l.server_rss.empty() ? std::string("?") : l.server_rss);
  kv("server_exit", server_exit);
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
}

// The run directory: opt.tmp_dir, else $TMPDIR, else /tmp; "" (said why) on failure.
std::string make_run_dir(const Options& opt) {
  std::string parent = opt.tmp_dir;
  if (parent.empty()) parent = std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp";
  std::string tmpl = (fs::path(parent) / "granlab-service-bench.XXXXXX").string();
  if (!mkdtemp(tmpl.data())) return fail_msg("mkdtemp in " + parent + ": " + std::strerror(errno)), "";
  return tmpl;
}

}  // namespace

int run(const Options& opt) {
  const fs::path here = self_dir();
  const std::string server_bin = opt.server_bin.empty() ? (here / "granlab-server").string() : opt.server_bin;
  const std::string worker_bin = opt.worker_bin.empty() ? (here / "granlab-worker").string() : opt.worker_bin;
  for (const auto& b : {server_bin, worker_bin})
    if (access(b.c_str(), X_OK) != 0) return fail_msg("not an executable: " + b), 1;

  const std::string run_dir = make_run_dir(opt);
  if (run_dir.empty()) return 1;
  const fs::path dir = run_dir;
  auto cleanup = [&] {
    if (!opt.keep) {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  };

  Rows rows;
  if (!make_rows(worker_bin, dir, opt.states_per_job, rows)) return cleanup(), 1;

  ServerChild server(server_bin, dir);
  if (server.pid() < 0) return fail_msg("cannot start " + server_bin), cleanup(), 1;
  const std::string addr = server.wait_ready();
  if (addr.empty()) return cleanup(), 1;
  const std::string fs_type = filesystem_type(dir);

  const int64_t preloaded = preload(addr, opt.preload_jobs);
  if (preloaded < 0) return server.stop(10), cleanup(), 1;
  Load l = run_load(opt, addr, rows, server.pid());
  const auto server_status = server.stop(60);

  Verify v;
  const bool verified = verify(server.db_path(), l.w.acks, v);
  print_report(opt, rows, preloaded, l, fs_type, exit_text(server_status), v);
  if (opt.keep) kv("run_dir", dir.string());
  std::fflush(stdout);

  cleanup();
  const int64_t acked = l.acked();
  if (!verified) return fail_msg("verification failed"), 1;
  if (v.missing != 0) return fail_msg(std::to_string(v.missing) + " acknowledged row(s) missing"), 1;
  if (acked == 0) return fail_msg("no report was acknowledged"), 1;
  return 0;
}

}  // namespace granlab::bench
