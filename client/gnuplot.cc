#include "client/gnuplot.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

extern char** environ;

namespace granlab::plot {
namespace {

// gnuplot strings are single-quoted; a quote inside is doubled.
std::string quote(const std::string& s) {
  std::string out(1, '\'');
  for (char c : s) {
    out.push_back(c);
    if (c == '\'') out.push_back(c);
  }
  out.push_back('\'');
  return out;
}

void write_number(std::ostream& os, double v) {
  if (std::isnan(v)) os << "NaN";
  else if (std::isinf(v)) os << (v > 0 ? "Inf" : "-Inf");
  else os << v;
}

std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

std::string script(const Figure& fig) {
  std::ostringstream os;
  os.precision(10);
  for (std::size_t k = 0; k < fig.series.size(); ++k) {
    os << "$d" << k << " << EOD\n";
    for (const auto& row : fig.series[k].rows) {
      for (std::size_t c = 0; c < row.size(); ++c) {
        if (c) os << ' ';
        write_number(os, row[c]);
      }
      os << '\n';
    }
    os << "EOD\n";
  }
  if (!fig.title.empty()) os << "set title " << quote(fig.title) << "\n";
  if (!fig.xlabel.empty()) os << "set xlabel " << quote(fig.xlabel) << "\n";
  if (!fig.ylabel.empty()) os << "set ylabel " << quote(fig.ylabel) << "\n";
  if (fig.logx) os << "set logscale x\n";
  if (fig.logy) os << "set logscale y\n";
  os << "set grid\nset key outside right top\n";
  for (const auto& line : fig.preamble) os << line << "\n";
  if (fig.series.empty()) {
    // An empty figure is still a picture (axes only), not an error.
    os << "unset key\nplot [0:1][0:1] NaN notitle\n";
    return os.str();
  }
  os << "plot ";
  for (std::size_t k = 0; k < fig.series.size(); ++k) {
    const auto& s = fig.series[k];
    if (k) os << ", \\\n     ";
    os << "$d" << k << " using " << s.using_cols << " with " << s.style << ' '
       << (s.title.empty() ? std::string("notitle") : "title " + quote(s.title));
  }
  os << "\n";
  return os.str();
}

namespace {

// A directory only this user can enter, removed with everything in it when
// the owner goes out of scope.
struct PrivateDir {
  std::filesystem::path path;
  ~PrivateDir() {
    std::error_code ec;
    if (!path.empty()) std::filesystem::remove_all(path, ec);
  }
};

Status make_private_dir(PrivateDir& out) {
  const char* tmp = std::getenv("TMPDIR");
  std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/granlab-plot-XXXXXX";
  if (::mkdtemp(templ.data()) == nullptr)  // mode 0700
    return Status::Io("cannot create a private temporary directory from '" + templ + "': " + std::strerror(errno));
  out.path = templ;
  return Status::Ok();
}

}  // namespace

Status run_gnuplot(const std::string& prelude, const std::string& script_text) {
  // gnuplot runs what the script says (it has `system`): the script it reads
  // must be the one written here, so it lives in a directory no other user
  // can write to, not next to the output where someone could swap it.
  PrivateDir dir;
  if (Status st = make_private_dir(dir); !st.ok()) return st;
  const auto script_file = dir.path / "figure.gp";
  const auto err_file = dir.path / "stderr";
  {
    std::ofstream out(script_file);
    out << script_text;
    if (!out) return Status::Io("cannot write " + script_file.string());
  }
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  std::string script_path = script_file.string();
  std::string e = "-e", pre = prelude, exe = "gnuplot";
  char* argv[] = {exe.data(), e.data(), pre.data(), script_path.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "gnuplot", &fa, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    if (rc == ENOENT) return Status::FailedPrecondition("gnuplot is not installed (apt-get install gnuplot-nox)");
    return Status::Io(std::string("cannot start gnuplot: ") + std::strerror(rc));
  }
  int ws = 0;
  while (waitpid(pid, &ws, 0) < 0 && errno == EINTR) {
  }
  const std::string err = read_all(err_file);
  if (!WIFEXITED(ws) || WEXITSTATUS(ws) != 0)
    return Status::Internal("gnuplot failed: " + (err.empty() ? std::string("no message") : err));
  return Status::Ok();
}

Status render(const Figure& fig, const std::filesystem::path& base, const std::vector<Format>& formats) {
  if (fig.width < 16 || fig.height < 16 || fig.width > 20000 || fig.height > 20000)
    return Status::InvalidArgument("figure size " + std::to_string(fig.width) + "x" + std::to_string(fig.height) +
                                   " px: must be within 16..20000");
  std::error_code ec;
  if (base.has_parent_path()) std::filesystem::create_directories(base.parent_path(), ec);
  const auto gp = std::filesystem::path(base).concat(".gp");
  const std::string text = "# granlab figure; render with: gnuplot -e \"set terminal pngcairo; set output 'x.png'\" " +
                           gp.filename().string() + "\n" + script(fig);
  {
    std::ofstream out(gp);
    out << text;
    if (!out) return Status::Io("cannot write " + gp.string());
  }
  const std::string size = std::to_string(fig.width) + "," + std::to_string(fig.height);
  for (Format f : formats) {
    const bool png = f == Format::kPng;
    const auto out = std::filesystem::path(base).concat(png ? ".png" : ".svg");
    const std::string term = png ? "set terminal pngcairo enhanced font 'Sans,11' size " + size
                                 : "set terminal svg enhanced font 'Sans,11' size " + size;
    if (Status st = run_gnuplot(term + "; set output " + quote(out.string()), text); !st.ok()) return st;
  }
  return Status::Ok();
}

}  // namespace granlab::plot
