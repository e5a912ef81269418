// Helpers for the fault tests (test_faults_*.cc): real granlab-server and
// granlab-worker processes started, SIGKILLed and restarted by the test;
// read-only looks at the database through the SQLite C API (so a look never
// takes the write lock the server needs); and the reference rows of a scene
// from an uninterrupted standalone `granlab-worker run --json`.
// Needs GRANLAB_SERVER_BIN, GRANLAB_WORKER_BIN, GRANLAB_CLI_BIN.
#pragma once

#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>
#include <netinet/in.h>
#include <sqlite3.h>
#include <sys/socket.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "granlab.grpc.pb.h"
#include "server_process.h"
#include "server_test_util.h"

extern char** environ;

namespace granlab::server::testing {

using Clock = std::chrono::steady_clock;

// A child process: argv[0] is the executable; stdout and stderr go to `log`
// (appended, so a restarted process keeps its predecessor's lines).
class Proc {
 public:
  Proc() = default;
  Proc(const std::vector<std::string>& argv, const std::string& log, const std::vector<std::string>& env_extra = {})
      : log_(log) {
    std::vector<std::string> envs;
    for (char** e = environ; *e; ++e) envs.emplace_back(*e);
    for (const auto& e : env_extra) envs.push_back(e);
    std::vector<char*> ev;
    for (const auto& e : envs) ev.push_back(const_cast<char*>(e.c_str()));
    ev.push_back(nullptr);
    pid_ = spawn_logged(argv, log, true, ev.data());
  }
  Proc(Proc&& o) noexcept : pid_(o.pid_), log_(std::move(o.log_)) { o.pid_ = 0; }
  Proc& operator=(Proc&& o) noexcept {
    if (this != &o) {
      kill9();
      pid_ = o.pid_;
      log_ = std::move(o.log_);
      o.pid_ = 0;
    }
    return *this;
  }
  ~Proc() { kill9(); }

  pid_t pid() const { return pid_; }
  bool running() const { return pid_ > 0; }
  std::string log() const { return slurp(log_); }
  void kill9() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
      pid_ = 0;
    }
  }
  // Sends `sig` and waits; returns the wait status.
  int stop(int sig = SIGTERM) {
    if (pid_ <= 0) return -1;
    ::kill(pid_, sig);
    int st = 0;
    ::waitpid(pid_, &st, 0);
    pid_ = 0;
    return st;
  }
  // Waits up to `s` seconds for the process to exit by itself.
  std::optional<int> wait_for(double s) {
    const auto end = Clock::now() + std::chrono::duration<double>(s);
    while (Clock::now() < end) {
      int st = 0;
      if (::waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = 0;
        return st;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return std::nullopt;
  }

 private:
  pid_t pid_ = 0;
  std::string log_;
};

// A loopback TCP port that was free a moment ago (for a server that must
// come back on the same address after a restart).
inline int free_port() {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(s);
  return ntohs(a.sin_port);
}

// granlab-server serve --workers 0 on `db` at 127.0.0.1:port (0: any free
// port), with extra flags; waits for its --port-file.
class ServerProc {
 public:
  ServerProc(const TempDir& dir, const std::string& db, int port, std::vector<std::string> extra, const std::string& tag,
             int workers = 0, const std::vector<std::string>& env = {})
      : port_file_(dir.file("port-" + tag)) {
    std::filesystem::remove(port_file_);
    std::vector<std::string> argv = {GRANLAB_SERVER_BIN, "serve",       "--listen",
                                     "127.0.0.1:" + std::to_string(port), "--db", db,
                                     "--workers",        std::to_string(workers), "--port-file",
                                     port_file_};
    for (auto& e : extra) argv.push_back(std::move(e));
    proc_ = Proc(argv, dir.file("server-" + tag + ".log"), env);
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < deadline && !std::filesystem::exists(port_file_))
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    port_ = std::atoi(slurp(port_file_).c_str());
  }
  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  Proc& proc() { return proc_; }
  std::string log() const { return proc_.log(); }

 private:
  std::string port_file_;
  Proc proc_;
  int port_ = 0;
};

// granlab-worker serve against `address`, checkpointing every `ckpt_s`.
inline Proc start_worker(const TempDir& dir, const std::string& address, const std::string& tag, double ckpt_s = 0.2,
                         const std::string& token = "", const std::vector<std::string>& extra = {}) {
  std::vector<std::string> argv = {GRANLAB_WORKER_BIN, "serve", "--server", address, "--checkpoint-every-s",
                                   std::to_string(ckpt_s), "--quiet"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  std::vector<std::string> env;
  if (!token.empty()) env.push_back("GRANLAB_TOKEN=" + token);
  return Proc(argv, dir.file("worker-" + tag + ".log"), env);
}

// Read-only SQL on a database another process writes (WAL). Rows of text
// cells; NULL is "".
inline std::vector<std::vector<std::string>> sql_rows(const std::string& db, const std::string& sql) {
  std::vector<std::vector<std::string>> out;
  sqlite3* h = nullptr;
  if (sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "cannot open " << db << ": " << (h ? sqlite3_errmsg(h) : "?");
    if (h) sqlite3_close(h);
    return out;
  }
  sqlite3_busy_timeout(h, 10000);
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(h, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "sql '" << sql << "': " << sqlite3_errmsg(h);
    sqlite3_close(h);
    return out;
  }
  int rc;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    std::vector<std::string> row;
    for (int c = 0; c < sqlite3_column_count(st); ++c) {
      const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(st, c));
      row.emplace_back(p ? p : "");
    }
    out.push_back(std::move(row));
  }
  if (rc != SQLITE_DONE) ADD_FAILURE() << "sql '" << sql << "': " << sqlite3_errmsg(h);
  sqlite3_finalize(st);
  sqlite3_close(h);
  return out;
}

// Flips one byte of a job's stored checkpoint in a database another process
// has open (WAL): a test's stand-in for damage at rest.
inline void damage_checkpoint(const std::string& db, std::int64_t job_id, int offset) {
  sqlite3* h = nullptr;
  if (sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READWRITE, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "cannot open " << db << ": " << (h ? sqlite3_errmsg(h) : "?");
    if (h) sqlite3_close(h);
    return;
  }
  sqlite3_busy_timeout(h, 10000);
  std::string data;
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(h, "SELECT data FROM checkpoints WHERE job_id = ?", -1, &st, nullptr);
  sqlite3_bind_int64(st, 1, job_id);
  if (sqlite3_step(st) == SQLITE_ROW)
    data.assign(static_cast<const char*>(sqlite3_column_blob(st, 0)), sqlite3_column_bytes(st, 0));
  sqlite3_finalize(st);
  if (data.size() <= static_cast<size_t>(offset)) {
    ADD_FAILURE() << "job " << job_id << " has no checkpoint of more than " << offset << " bytes";
  } else {
    data[offset] = static_cast<char>(data[offset] ^ 0x5a);
    sqlite3_prepare_v2(h, "UPDATE checkpoints SET data = ? WHERE job_id = ?", -1, &st, nullptr);
    sqlite3_bind_blob(st, 1, data.data(), static_cast<int>(data.size()), SQLITE_TRANSIENT);
    sqlite3_bind_int64(st, 2, job_id);
    if (sqlite3_step(st) != SQLITE_DONE) ADD_FAILURE() << "damage_checkpoint: " << sqlite3_errmsg(h);
    sqlite3_finalize(st);
  }
  sqlite3_close(h);
}

inline std::string sql_one(const std::string& db, const std::string& sql) {
  auto r = sql_rows(db, sql);
  return r.empty() || r[0].empty() ? std::string() : r[0][0];
}

// Drops the wall-time fields, recursively (the only non-deterministic output).
inline nlohmann::json without_timings(nlohmann::json j) {
  if (j.is_object()) {
    j.erase("wall_s");
    for (auto& [k, v] : j.items()) v = without_timings(v);
  }
  return j;
}

// The rows of an uninterrupted standalone run of `scene_json`, each dumped
// without timings (the dump of a double is its shortest round-trip form, so
// equal strings mean bitwise-equal numbers, -0.0 included).
struct RefRows {
  std::vector<std::string> states, cycles;
};
inline RefRows reference_rows(const TempDir& dir, const std::string& scene_json, const std::string& tag) {
  const std::string scene_file = dir.file("ref-" + tag + ".json");
  std::ofstream(scene_file) << scene_json;
  const std::string out = dir.file("ref-" + tag + ".jsonl");
  const std::string cmd = std::string(GRANLAB_WORKER_BIN) + " run --json " + scene_file + " >" + out + " 2>/dev/null";
  RefRows r;
  if (std::system(cmd.c_str()) != 0) {
    ADD_FAILURE() << "reference run failed: " << cmd;
    return r;
  }
  std::ifstream in(out);
  for (std::string line; std::getline(in, line);) {
    auto j = nlohmann::json::parse(line);
    if (j["type"] == "state") r.states.push_back(without_timings(j).dump());
    if (j["type"] == "cycle") r.cycles.push_back(without_timings(j).dump());
  }
  return r;
}

// Checks one finished job against the reference: done, state indices
// 0..n-1 with no duplicate or gap, every state and cycle row equal. Returns
// the number of rows compared.
inline std::int64_t expect_job_matches_reference(const TempDir& dir, const std::string& db, std::int64_t job_id) {
  const std::string id = std::to_string(job_id);
  auto job = sql_rows(db, "SELECT status, scene_json, error, states_done FROM jobs WHERE id = " + id);
  if (job.size() != 1) {
    ADD_FAILURE() << "job " << id << " missing";
    return 0;
  }
  EXPECT_EQ(job[0][0], "done") << "job " << id << ": " << job[0][2];
  const RefRows ref = reference_rows(dir, job[0][1], id);
  auto shape = sql_rows(db, "SELECT COUNT(*), COUNT(DISTINCT idx), IFNULL(MIN(idx), -1), IFNULL(MAX(idx), -1) "
                            "FROM states WHERE job_id = " + id);
  const std::string n = std::to_string(ref.states.size());
  EXPECT_EQ(shape[0][0], n) << "job " << id << ": state rows";
  EXPECT_EQ(shape[0][1], n) << "job " << id << ": distinct state indices (a duplicate?)";
  EXPECT_EQ(shape[0][2], "0") << "job " << id;
  EXPECT_EQ(shape[0][3], std::to_string(static_cast<long long>(ref.states.size()) - 1)) << "job " << id << ": a gap?";
  EXPECT_EQ(job[0][3], n) << "job " << id << ": states_done";
  auto states = sql_rows(db, "SELECT json FROM states WHERE job_id = " + id + " ORDER BY idx");
  auto cycles = sql_rows(db, "SELECT json FROM cycles WHERE job_id = " + id + " ORDER BY cycle");
  EXPECT_EQ(states.size(), ref.states.size());
  EXPECT_EQ(cycles.size(), ref.cycles.size());
  std::int64_t compared = 0;
  for (size_t i = 0; i < std::min(states.size(), ref.states.size()); ++i, ++compared)
    EXPECT_EQ(without_timings(nlohmann::json::parse(states[i][0])).dump(), ref.states[i])
        << "job " << id << " state " << i;
  for (size_t i = 0; i < std::min(cycles.size(), ref.cycles.size()); ++i, ++compared)
    EXPECT_EQ(without_timings(nlohmann::json::parse(cycles[i][0])).dump(), ref.cycles[i])
        << "job " << id << " cycle " << i;
  return compared;
}

inline std::unique_ptr<v1::Granlab::Stub> user_stub(const std::string& address) {
  return v1::Granlab::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
}

// A sweep of `seeds` jobs of the tiny scene with `cycles` cycles.
inline v1::SubmitSweepRequest tiny_sweep(const std::string& name, int seeds, int cycles, int first_seed = 1,
                                         const std::string& base_scene = tiny_scene()) {
  v1::SubmitSweepRequest req;
  auto* spec = req.mutable_spec();
  spec->set_name(name);
  spec->set_seeds(seeds);
  spec->set_first_seed(first_seed);
  spec->set_cycles(cycles);
  spec->set_base_scene_json(base_scene);
  return req;
}

// Number of a sweep's jobs still queued or running, from the database.
inline int unfinished_jobs(const std::string& db) {
  return std::atoi(sql_one(db, "SELECT COUNT(*) FROM jobs WHERE status IN ('queued', 'running')").c_str());
}

// GRANLAB_FAULT_TRIALS overrides a test's trial count (the `long` runs).
inline int trials(int dflt) {
  const char* e = std::getenv("GRANLAB_FAULT_TRIALS");
  return e && std::atoi(e) > 0 ? std::atoi(e) : dflt;
}

}  // namespace granlab::server::testing
