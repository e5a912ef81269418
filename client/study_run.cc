#include "client/study_run.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <thread>
#include <sstream>

#include <nlohmann/json.hpp>

#include "client/args.h"
#include "dem/scene.h"

namespace granlab::cli {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string last_line(const std::string& text) {
  // The worker's progress uses \r; the error is the last \n- or \r-separated piece.
  std::string s = text;
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  const auto p = s.find_last_of("\r\n");
  return p == std::string::npos ? s : s.substr(p + 1);
}

struct Paths {
  fs::path scene, out, err, cost;
};

Paths paths_for(const fs::path& runs, const std::string& hash) {
  const std::string base = hash.substr(0, 16);
  return {runs / (base + ".scene.json"), runs / (base + ".jsonl"), runs / (base + ".stderr"),
          runs / (base + ".cost.json")};
}

// A finished earlier run of the same scene: its rows parse to ok metrics and
// its measured cost was recorded when it ended.
bool load_cached(const Paths& p, RunMetrics& m) {
  if (!fs::exists(p.out) || !fs::exists(p.cost)) return false;
  m = metrics_from_jsonl(read_file(p.out));
  const json c = json::parse(read_file(p.cost), nullptr, false);
  if (!m.ok || !c.is_object() || !c.contains("core_s")) return false;
  m.core_s = c["core_s"].get<double>();
  m.wall_s = c.value("wall_s", m.wall_s);
  return true;
}

pid_t spawn(const fs::path& worker, const Paths& p) {
  const pid_t pid = fork();
  if (pid != 0) return pid;  // parent (or -1)
  const int out = open(p.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int err = open(p.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (out < 0 || err < 0) _exit(126);
  dup2(out, 1);
  dup2(err, 2);
  close(out);
  close(err);
  const std::string w = worker.string(), s = p.scene.string();
  char* argv[] = {const_cast<char*>(w.c_str()), const_cast<char*>("run"), const_cast<char*>(s.c_str()),
                  const_cast<char*>("--json"), nullptr};
  execvp(argv[0], argv);
  std::fprintf(stderr, "cannot run '%s'\n", w.c_str());
  _exit(127);
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace

fs::path default_worker_path() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path sibling = self.parent_path() / "granlab-worker";
    if (fs::exists(sibling)) return sibling;
  }
  return "granlab-worker";
}

namespace {

using Running = std::map<pid_t, std::pair<std::size_t, std::chrono::steady_clock::time_point>>;

// Each setting's paths under runs; the cached results reused (o.reuse), the
// others' scene files written. The indices of the settings still to run.
std::vector<std::size_t> prepare_runs(const std::vector<StudySetting>& settings, const LocalRunOptions& o,
                                      const fs::path& runs, std::vector<RunMetrics>& out, std::vector<Paths>& paths,
                                      std::ostream& progress) {
  std::vector<std::size_t> todo;
  for (std::size_t i = 0; i < settings.size(); ++i) {
    auto sc = Scene::from_json(settings[i].scene);
    if (!sc.ok()) throw UsageError(settings[i].label + ": " + sc.status().message());
    paths[i] = paths_for(runs, sc->hash());
    if (o.reuse && load_cached(paths[i], out[i])) {
      progress << "study: reuse  " << settings[i].axis << " " << settings[i].label << " ("
               << fmt("%.1f", out[i].core_s) << " core-s, " << paths[i].out.filename().string() << ")\n";
      continue;
    }
    std::ofstream(paths[i].scene) << settings[i].scene.dump(1) << "\n";
    todo.push_back(i);
  }
  return todo;
}

// SIGTERM to the runs past max_run_s (0: no limit), once each.
void stop_overdue(const Running& running, double max_run_s, std::set<pid_t>& timed_out) {
  const auto now = std::chrono::steady_clock::now();
  for (auto& [p, info] : running)
    if (max_run_s > 0 && std::chrono::duration<double>(now - info.second).count() > max_run_s && !timed_out.count(p)) {
      kill(p, SIGTERM);
      timed_out.insert(p);
    }
}

// A finished worker's metrics from its rows, its exit status and its CPU
// time; the cost file written when it succeeded.
RunMetrics finished_run(const Paths& paths, int status, const rusage& ru, double wall, bool timed_out,
                        double max_run_s) {
  // CPU time of the child itself: on a shared machine wall time counts the
  // other users' load, CPU time much less so.
  const double core = ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6 + ru.ru_stime.tv_sec + ru.ru_stime.tv_usec * 1e-6;
  RunMetrics m = metrics_from_jsonl(read_file(paths.out));
  m.core_s = core;
  if (timed_out) {
    m.ok = false;
    m.error = "stopped after the --max-run-s limit of " + fmt("%.0f s", max_run_s);
  } else if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0)) {
    m.ok = false;
    m.error = "granlab-worker exited with " +
              (WIFEXITED(status) ? "status " + std::to_string(WEXITSTATUS(status)) : std::string("a signal")) +
              ": " + last_line(read_file(paths.err));
  }
  if (m.ok) std::ofstream(paths.cost) << json{{"core_s", core}, {"wall_s", wall}}.dump() << "\n";
  return m;
}

}  // namespace

std::vector<RunMetrics> run_local(const std::vector<StudySetting>& settings, const LocalRunOptions& o,
                                  std::ostream& progress) {
  const fs::path runs = o.dir / "runs";
  fs::create_directories(runs);
  std::vector<RunMetrics> out(settings.size());
  std::vector<Paths> paths(settings.size());
  const std::vector<std::size_t> todo = prepare_runs(settings, o, runs, out, paths, progress);

  const auto t0 = std::chrono::steady_clock::now();
  Running running;
  std::set<pid_t> timed_out;
  std::size_t next = 0, done = 0;
  const int jobs = o.jobs < 1 ? 1 : o.jobs;
  while (done < todo.size()) {
    while (next < todo.size() && static_cast<int>(running.size()) < jobs) {
      const std::size_t i = todo[next++];
      const pid_t pid = spawn(o.worker, paths[i]);
      if (pid < 0) throw UsageError("study: cannot fork a worker process");
      running[pid] = {i, std::chrono::steady_clock::now()};
      progress << "study: start  [" << next << "/" << todo.size() << "] " << settings[i].axis << " "
               << settings[i].label << "\n"
               << std::flush;
    }
    int status = 0;
    rusage ru{};
    const pid_t pid = wait4(-1, &status, WNOHANG, &ru);
    if (pid < 0) break;
    if (pid == 0) {
      // Nothing finished: enforce the per-run time limit, then look again.
      stop_overdue(running, o.max_run_s, timed_out);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const auto [i, started] = it->second;
    running.erase(it);
    ++done;
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    RunMetrics m = finished_run(paths[i], status, ru, wall, timed_out.count(pid) > 0, o.max_run_s);
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    progress << "study: " << (m.ok ? "done " : "FAILED") << " [" << done << "/" << todo.size() << "] "
             << settings[i].axis << " " << settings[i].label << ": "
             << (m.ok ? fmt("%.1f core-s", m.core_s) + ", " + fmt("%.3g steps", static_cast<double>(m.steps)) +
                            (m.unconverged ? ", " + std::to_string(m.unconverged) + " states not static" : "")
                      : m.error)
             << "  (elapsed " << fmt("%.0f s", el) << ")\n"
             << std::flush;
    out[i] = std::move(m);
  }
  return out;
}

}  // namespace granlab::cli
