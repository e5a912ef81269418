// Child processes of the tests: started with their output in a log file,
// and read back. Shared by server_process.h, fault_util.h and
// tests/http/dashboard_fixture.h.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace granlab::server::testing {

inline std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Starts argv[0] with argv, stdout and stderr to the file log (appended or
// truncated), with the environment envp (nullptr: this process's); its pid.
// Everything the child needs is built before fork: between fork and exec only
// async-signal-safe calls (the tests have gRPC threads running).
inline pid_t spawn_logged(const std::vector<std::string>& argv, const std::string& log, bool append,
                          char* const* envp = nullptr) {
  std::vector<char*> av;
  for (const auto& a : argv) av.push_back(const_cast<char*>(a.c_str()));
  av.push_back(nullptr);
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | (append ? O_APPEND : O_TRUNC), 0644);
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fd, 1);
    dup2(fd, 2);
    if (envp) execve(av[0], av.data(), envp);
    else execv(av[0], av.data());
    _exit(127);
  }
  ::close(fd);
  return pid;
}

// Owns the child pid_: on destruction it is sent `signal` and reaped.
class OwnedChild {
 public:
  explicit OwnedChild(int signal) : signal_(signal) {}
  ~OwnedChild() {
    if (pid_ > 0) {
      kill(pid_, signal_);
      waitpid(pid_, nullptr, 0);
    }
  }
  OwnedChild(const OwnedChild&) = delete;
  OwnedChild& operator=(const OwnedChild&) = delete;

 protected:
  pid_t pid_ = 0;

 private:
  int signal_;
};

}  // namespace granlab::server::testing
