// A real granlab-server process for end-to-end tests: serve on 127.0.0.1:0
// with a local pool of real workers, the bound port read from --port-file.
// Needs GRANLAB_SERVER_BIN and GRANLAB_WORKER_BIN (set by tests/CMakeLists.txt).
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "child_process.h"
#include "server_test_util.h"

namespace granlab::server::testing {

// Whether this build runs under AddressSanitizer, whose quarantine keeps
// freed memory resident: a peak RSS then counts allocations, not what the
// process holds, and says nothing about a memory bound.
#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kUnderAsan = true;
#else
inline constexpr bool kUnderAsan = false;
#endif

// VmHWM (peak resident set) of a process, in kB.
inline long peak_rss_kb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

struct CliResult {
  int code = -1;
  std::string out, err;
};

// Runs the real CLI (GRANLAB_CLI_BIN) with GRANLAB_SERVER set to the port,
// no token, and the config isolated in dir.
inline CliResult run_cli(const TempDir& dir, int port, const std::string& args) {
  static int n = 0;
  const std::string err_file = dir.file("cli-stderr-" + std::to_string(++n));
  const std::string cmd = "env -u GRANLAB_TOKEN XDG_CONFIG_HOME=" + dir.file("xdg") + " HOME=" + dir.file("home") +
                          " GRANLAB_SERVER=127.0.0.1:" + std::to_string(port) + " " + GRANLAB_CLI_BIN + " " + args +
                          " 2>" + err_file + " </dev/null";
  CliResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  for (size_t k; (k = fread(buf, 1, sizeof buf, p)) > 0;) r.out.append(buf, k);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = slurp(err_file);
  return r;
}

class ServerProcess : public OwnedChild {
 public:
  ServerProcess(const TempDir& dir, int workers, const std::string& tag = "", const std::string& db_name = "e2e.db")
      : OwnedChild(SIGKILL),
        port_file_(dir.file("port" + tag)),
        db_(dir.file(db_name)),
        log_(dir.file("server" + tag + ".log")) {
    pid_ = spawn_logged({GRANLAB_SERVER_BIN, "serve", "--listen", "127.0.0.1:0", "--db", db_, "--workers",
                         std::to_string(workers), "--port-file", port_file_, "--lease-seconds", "10"},
                        log_, false);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < deadline && !std::filesystem::exists(port_file_))
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    port_ = std::atoi(slurp(port_file_).c_str());
  }
  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  const std::string& db() const { return db_; }
  std::string log() const { return slurp(log_); }
  // SIGTERM and wait; returns the exit status.
  int stop() {
    kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = 0;
    return status;
  }

 private:
  std::string port_file_, db_, log_;
  int port_ = 0;
};

}  // namespace granlab::server::testing
