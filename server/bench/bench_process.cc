#include "bench_process.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <thread>

namespace granlab::bench {

namespace fs = std::filesystem;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

void fail_msg(const std::string& m) { std::fprintf(stderr, "granlab-service-bench: %s\n", m.c_str()); }

namespace {

// In the child: fd (1 or 2) to the file at path; "" leaves it as it is.
void redirect(int fd, const std::string& path) {
  if (path.empty()) return;
  const int f = open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (f >= 0) dup2(f, fd), close(f);
}

}  // namespace

pid_t spawn(const std::vector<std::string>& argv, const std::string& out, const std::string& err) {
  std::vector<char*> a;
  for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
  a.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    redirect(1, out);
    redirect(2, err);
    execv(a[0], a.data());
    std::fprintf(stderr, "exec %s: %s\n", a[0], std::strerror(errno));
    _exit(127);
  }
  return pid;
}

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

std::optional<int> wait_child(pid_t pid, double timeout_s, struct rusage* ru) {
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

std::string filesystem_type(const fs::path& dir) {
  std::error_code ec;
  std::ifstream m("/proc/mounts");
  std::string dev, mnt, type, rest, best_type = "?";
  size_t best = 0;
  const std::string d = fs::canonical(dir, ec).string();
  while (m >> dev >> mnt >> type && std::getline(m, rest))
    if (d.rfind(mnt, 0) == 0 && mnt.size() >= best) best = mnt.size(), best_type = type;
  return best_type;
}

}  // namespace granlab::bench
