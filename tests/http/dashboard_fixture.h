// A store holding real rows (written through the Store and Queue the
// workers' RPCs use, with the core's own record JSON), and a real
// granlab-server process serving it with --http on 127.0.0.1:0.
//
// Store: users alice and bob (user tokens), root (admin), w (worker).
//   sweep 1 (alice): 4 jobs, mu {0.1, 0.3} x seeds {1, 2}, delta 0.5,
//                    rotation on, each done with 12 states in 2 cycles.
//   sweep 2 (bob):   1 job, mu 0.5, rotation off, queued.
// With big_snapshot, alice's first job has a 10^4-grain snapshot of its last state.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <httplib.h>
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "../server/child_process.h"
#include "../server/server_test_util.h"
#include "dem/snapshot.h"
#include "dem/snapshot_json.h"
#include "server/queue.h"
#include "server/store.h"

namespace granlab::server::testing {

inline constexpr int kStatesPerJob = 12;

// A 100 x 100 grain square packing (10^4 grains, ~2 10^4 contacts with
// forces) as the snapshot row of a state: how large a packing the job page
// must draw in under a second.
inline std::string big_snapshot_json(std::int64_t state_index, int cycle) {
  constexpr int n = 100;
  constexpr double r = 0.5e-3;
  SnapshotRecord s;
  s.cycle = cycle;
  s.index = state_index;
  s.label = "end";
  s.load = false;
  s.width = n * 2 * r;
  s.face_bottom = 0;
  s.face_top = n * 2 * r;
  s.r_max = r;
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < n; ++k) {
      s.x.push_back((2 * k + 1) * r);
      s.y.push_back((2 * i + 1) * r);
      s.r.push_back(r * (0.9 + 0.1 * ((i * 7 + k * 3) % 5) / 4.0));
      s.group.push_back(0);
    }
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < n; ++k) {
      const int a = i * n + k;
      for (int b : {k + 1 < n ? a + 1 : -1, i + 1 < n ? a + n : -1}) {
        if (b < 0) continue;
        s.ci.push_back(a);
        s.cj.push_back(b);
        s.fn.push_back(1.0 + (a * 31 + b * 17) % 97);
        s.ft.push_back(0.1);
        s.overlap.push_back(1e-6);
        s.sliding.push_back(0);
      }
    }
  // Format 2, as workers write it: the dashboard reads the export's fields past.
  s.vx.assign(s.x.size(), 1e-3);
  s.vy.assign(s.x.size(), -2e-3);
  s.spin.assign(s.x.size(), 0.0);
  s.grain_contacts.assign(s.x.size(), 0);
  for (std::size_t k = 0; k < s.ci.size(); ++k) ++s.grain_contacts[s.ci[k]], ++s.grain_contacts[s.cj[k]];
  s.grain_rattler.assign(s.x.size(), 0);
  return to_json(s).dump();
}

struct DashboardStore {
  std::map<std::string, std::string> tokens;  // name -> token
  std::vector<std::int64_t> alice_jobs;
};

inline NewJob make_job(double mu, std::int64_t seed, bool rotation, const std::string& tag) {
  NewJob j;
  // The scene carries the job's own parameters, as Scene::canonical() does,
  // so the compare page has differences to show.
  std::string scene = tiny_scene();
  scene.pop_back();
  j.scene_json = scene + ",\"mu\":" + std::to_string(mu) + ",\"seed\":" + std::to_string(seed) +
                 ",\"rotation\":" + (rotation ? "true" : "false") + "}";
  j.scene_hash = "dash-" + tag;
  j.seed = seed;
  j.mu = mu;
  j.polydispersity = 0.5;
  j.angularity = 0;
  j.rotation = rotation;
  j.cycles_planned = 2;
  j.states_per_cycle = 6;
  return j;
}

// Fills `path` as described at the top; every row goes through the queue's
// checks, as a worker's report would.
inline DashboardStore fill_store(const std::string& path, bool big_snapshot = false) {
  DashboardStore out;
  auto store = open_store(path);
  for (const char* u : {"alice", "bob"}) out.tokens[u] = *store->tokens().create_token(u, Role::kUser);
  out.tokens["root"] = *store->tokens().create_token("root", Role::kAdmin);
  out.tokens["w"] = *store->tokens().create_token("w", Role::kWorker);
  auto alice = *store->tokens().identify(out.tokens["alice"]);
  auto bob = *store->tokens().identify(out.tokens["bob"]);
  std::vector<NewJob> jobs;
  for (double mu : {0.1, 0.3})
    for (std::int64_t seed : {1, 2}) jobs.push_back(make_job(mu, seed, true, std::to_string(mu) + "-" + std::to_string(seed)));
  auto s1 = store->sweeps().submit_sweep(
      alice->user_id, "friction", R"({"name":"friction","mu":[0.1,0.3],"polydispersity":[0.5],"seeds":2,"cycles":2})",
      "test-version", jobs);
  EXPECT_TRUE(s1.ok()) << s1.status().ToString();
  auto s2 = store->sweeps().submit_sweep(bob->user_id, "bobs", R"({"name":"bobs","mu":[0.5]})", "test-version",
                                         {make_job(0.5, 1, false, "bob")});
  EXPECT_TRUE(s2.ok()) << s2.status().ToString();

  QueueOptions qo;
  Queue queue(*store, qo);
  for (int k = 0; k < 4; ++k) {
    auto g = queue.lease("test-host", "w1", "w", "test-version");
    EXPECT_TRUE(g.ok() && g->has_job);
    out.alice_jobs.push_back(g->job_id);
    for (int i = 0; i < kStatesPerJob; ++i) {
      const int cycle = 1 + i / (kStatesPerJob / 2);
      Status st = queue.report(g->job_id, g->lease_id, ReportKind::kState, i, state_json(i, cycle));
      EXPECT_TRUE(st.ok()) << st.ToString();
    }
    if (big_snapshot && k == 0) {
      Status st = queue.report(g->job_id, g->lease_id, ReportKind::kSnapshot, kStatesPerJob - 1,
                               big_snapshot_json(kStatesPerJob - 1, 2));
      EXPECT_TRUE(st.ok()) << st.ToString();
    }
    for (int c = 1; c <= 2; ++c) {
      Status st = queue.report(g->job_id, g->lease_id, ReportKind::kCycle, c, cycle_json(c, 0.2 + 0.01 * k + 0.001 * c));
      EXPECT_TRUE(st.ok()) << st.ToString();
    }
    Status st = queue.complete(g->job_id, g->lease_id, job_json(kStatesPerJob, 2), "{}");
    EXPECT_TRUE(st.ok()) << st.ToString();
  }
  return out;
}

// Runs bob's queued job (sweep 2) as a worker would, from this process,
// while the server reads the same file: `states` states, then complete
// when `finish`. Returns the job id.
inline std::int64_t run_bobs_job(const std::string& path, int states, bool finish) {
  auto store = open_store(path);
  Queue queue(*store, QueueOptions{});
  auto g = queue.lease("live-host", "w2", "w", "test-version");
  EXPECT_TRUE(g.ok() && g->has_job);
  for (int i = 0; i < states; ++i) {
    Status st = queue.report(g->job_id, g->lease_id, ReportKind::kState, i, state_json(i, 1));
    EXPECT_TRUE(st.ok()) << st.ToString();
  }
  if (finish) {
    Status st = queue.complete(g->job_id, g->lease_id, job_json(states, 1), "{}");
    EXPECT_TRUE(st.ok()) << st.ToString();
  }
  return g->job_id;
}

// How DashboardProcess starts the server: gRPC's address and a command
// that runs the server (e.g. prlimit with a descriptor limit).
struct ServerLaunch {
  std::string grpc_listen = "127.0.0.1:0";
  std::vector<std::string> prefix;
};

// granlab-server serve --workers 0 --http ADDR with the given extra flags.
class DashboardProcess : public OwnedChild {
 public:
  DashboardProcess(const TempDir& dir, const std::string& db, const std::string& http,
                   std::vector<std::string> extra = {}, ServerLaunch launch = {})
      : OwnedChild(SIGTERM),
        port_file_(dir.file("http-port")),
        grpc_port_file_(dir.file("grpc-port")),
        log_(dir.file("server.log")) {
    std::filesystem::remove(port_file_);
    std::filesystem::remove(grpc_port_file_);
    std::vector<std::string> args = launch.prefix;
    // GRANLAB_TEST_SERVER_BIN runs the same tests against another build's server.
    const char* other = std::getenv("GRANLAB_TEST_SERVER_BIN");
    for (const std::string& a : {std::string(other ? other : GRANLAB_SERVER_BIN), std::string("serve"), std::string("--listen"),
                                 launch.grpc_listen, std::string("--db"), db, std::string("--workers"),
                                 std::string("0"), std::string("--http"), http, std::string("--http-port-file"),
                                 port_file_, std::string("--port-file"), grpc_port_file_})
      args.push_back(a);
    args.insert(args.end(), extra.begin(), extra.end());
    pid_ = spawn_logged(args, log_, false);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < deadline &&
           !(std::filesystem::exists(port_file_) && std::filesystem::exists(grpc_port_file_))) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        pid_ = 0;
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    port_ = std::atoi(slurp(port_file_).c_str());
    grpc_port_ = std::atoi(slurp(grpc_port_file_).c_str());
  }
  int port() const { return port_; }
  int grpc_port() const { return grpc_port_; }
  pid_t pid() const { return pid_; }
  // The exit code if the server stopped during start-up, else -1.
  int exit_code() const { return exit_code_; }
  std::string log() const { return slurp(log_); }

 private:
  std::string port_file_, grpc_port_file_, log_;
  int port_ = 0, grpc_port_ = 0;
  int exit_code_ = -1;
};

}  // namespace granlab::server::testing
