#include "client/watch.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "client/args.h"
#include "client/commands.h"
#include "client/progress.h"
#include "client/status_map.h"

namespace granlab::cli {
namespace {

namespace pb = granlab::v1;

struct Terminal {
  bool tty = false;
  int rows = 24, cols = 100;
  void probe() {
    winsize ws{};
    if (tty && ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_row > 0) {
      rows = ws.ws_row;
      cols = ws.ws_col;
    }
  }
};

std::string clock_now() {
  const std::time_t t = std::time(nullptr);
  char buf[16];
  std::strftime(buf, sizeof buf, "%H:%M:%S", std::localtime(&t));
  return buf;
}

class WatchDisplay {
 public:
  explicit WatchDisplay(bool tty) { term_.tty = tty; }

  void set_sweep(const pb::Sweep& s) {
    const SweepView v = view_of(s);
    const std::string name = v.name.empty() ? sweep_.name : v.name;  // keep a name once known
    sweep_ = v;
    sweep_.name = name;
  }
  void set_job(const pb::Job& j) {
    JobView v = view_of(j);
    auto it = jobs_.find(v.id);
    if (it != jobs_.end() && v.param_list.empty())
      v.param_list = it->second.param_list, v.params = it->second.params, v.kind = it->second.kind;
    jobs_[v.id] = v;
  }
  void set_note(std::string note) { note_ = std::move(note); }

  void draw() {
    std::vector<JobView> jobs;
    for (const auto& [id, j] : jobs_) jobs.push_back(j);
    label_varying_params(jobs);
    if (term_.tty) draw_tty(jobs);
    else draw_plain(jobs);
  }

  // Final lines (after the last frame).
  void finish() {
    if (!term_.tty) {
      std::vector<JobView> jobs;
      for (const auto& [id, j] : jobs_) jobs.push_back(j);
      label_varying_params(jobs);
      draw_plain(jobs);
    }
  }

  const SweepView& sweep() const { return sweep_; }
  const std::map<std::int64_t, JobView>& jobs() const { return jobs_; }

 private:
  void draw_tty(const std::vector<JobView>& jobs) {
    term_.probe();
    std::vector<std::string> lines = render_watch_frame(sweep_, jobs, std::max(term_.rows - 3, 3), term_.cols - 1);
    if (!note_.empty()) lines.push_back(fit_width(note_, term_.cols - 1));
    std::string out;
    if (last_lines_ > 0) out += "\r\x1b[" + std::to_string(last_lines_) + "A";
    for (const auto& l : lines) out += l + "\x1b[K\n";
    out += "\x1b[J";
    std::fwrite(out.data(), 1, out.size(), stdout);
    std::fflush(stdout);
    last_lines_ = static_cast<int>(lines.size());
  }

  // One line per change of a job's state or cycle, and per change of the totals.
  void draw_plain(const std::vector<JobView>& jobs) {
    int params_width = 0;
    for (const JobView& j : jobs) params_width = std::max(params_width, static_cast<int>(display_width(j.params)));
    for (const JobView& j : jobs) {
      const auto key = std::make_pair(static_cast<int>(j.state), j.cycle);
      auto it = printed_.find(j.id);
      if (it != printed_.end() && it->second == key) continue;
      // A queued job that was never shown is not news (the sweep line counts it).
      if (it == printed_.end() && j.state == JobState::kQueued) continue;
      printed_[j.id] = key;
      std::cout << clock_now() << render_job_line(j, 20, params_width) << "\n";
    }
    const std::string totals = render_sweep_line(sweep_, jobs, 20);
    // Only counts matter for "changed"; the ETA moves constantly.
    const std::string key = std::to_string(sweep_.queued) + "/" + std::to_string(sweep_.running) + "/" +
                            std::to_string(sweep_.done) + "/" + std::to_string(sweep_.failed) + "/" +
                            std::to_string(sweep_.cancelled);
    if (key != printed_totals_) {
      printed_totals_ = key;
      std::cout << clock_now() << " " << totals << "\n";
    }
    if (!note_.empty() && note_ != printed_note_) {
      std::cerr << clock_now() << " " << note_ << "\n";
      printed_note_ = note_;
    }
    if (note_.empty()) printed_note_.clear();
    std::cout << std::flush;
  }

  Terminal term_;
  SweepView sweep_;
  std::map<std::int64_t, JobView> jobs_;
  std::string note_;
  int last_lines_ = 0;
  std::map<std::int64_t, std::pair<int, int>> printed_;
  std::string printed_totals_, printed_note_;
};

bool transient(grpc::StatusCode c) {
  return c == grpc::StatusCode::UNAVAILABLE || c == grpc::StatusCode::DEADLINE_EXCEEDED ||
         c == grpc::StatusCode::INTERNAL || c == grpc::StatusCode::UNKNOWN || c == grpc::StatusCode::ABORTED ||
         c == grpc::StatusCode::CANCELLED || c == grpc::StatusCode::RESOURCE_EXHAUSTED;
}

bool stdout_is_tty(bool plain) {
  if (plain || !isatty(STDOUT_FILENO)) return false;
  const char* t = std::getenv("TERM");
  return !(t && std::string(t) == "dumb");
}

// The wait before the next try after a lost connection: 0.5 s, doubling up
// to 5 s, back to 0.5 s once events flow again.
struct Reconnect {
  double backoff = 0.5;
  void wait(WatchDisplay& display, const std::string& why) {
    char note[512];
    std::snprintf(note, sizeof note, "connection lost (%s); reconnecting in %s ...", why.c_str(),
                  format_duration(backoff).c_str());
    display.set_note(note);
    display.draw();
    std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<long long>(backoff * 1000)));
    backoff = std::min(backoff * 2, 5.0);
  }
};

// A snapshot of the sweep and its jobs (the stream may carry only changes).
grpc::Status take_snapshot(Client& client, std::int64_t sweep_id, pb::Sweep& sweep, std::vector<pb::Job>& jobs) {
  pb::GetSweepRequest req;
  req.set_sweep_id(sweep_id);
  grpc::Status st = client.stub().GetSweep(client.unary().get(), req, &sweep);
  if (st.ok()) {
    pb::ListJobsRequest lreq;
    lreq.set_sweep_id(sweep_id);
    jobs.clear();
    st = for_each_page<pb::ListJobsResponse>(
        lreq,
        [&](const pb::ListJobsRequest& q, pb::ListJobsResponse& r) {
          return client.stub().ListJobs(client.unary().get(), q, &r);
        },
        [&](const pb::ListJobsResponse& r) { jobs.insert(jobs.end(), r.jobs().begin(), r.jobs().end()); });
  }
  return st;
}

// Reads the Watch stream into the display until it ends; sets `finished`
// when an event says the sweep is over.
grpc::Status follow_stream(Client& client, std::int64_t sweep_id, WatchDisplay& display, Reconnect& rc,
                           bool& finished) {
  auto ctx = client.context(0);  // a stream: no deadline
  pb::WatchRequest req;
  req.set_sweep_id(sweep_id);
  auto reader = client.stub().Watch(ctx.get(), req);
  pb::WatchEvent ev;
  while (reader->Read(&ev)) {
    rc.backoff = 0.5;
    if (ev.has_sweep()) display.set_sweep(ev.sweep());
    for (const auto& j : ev.jobs()) display.set_job(j);
    display.draw();
    // Trust the event's flag, not the totals: a large sweep's final state
    // may arrive in several events, the last one marked finished.
    if (ev.finished()) {
      finished = true;
      ctx->TryCancel();
      break;
    }
  }
  return reader->Finish();
}

// The closing lines; the exit code.
int print_summary(const WatchDisplay& display) {
  const SweepView& s = display.sweep();
  std::cout << "sweep " << s.id << " finished: " << s.done << " done, " << s.failed << " failed, " << s.cancelled
            << " cancelled (of " << s.jobs << " jobs)\n";
  if (s.done > 0) std::cout << "results: granlab table mohr --sweep " << s.id << "\n";
  if (s.failed > 0) {
    for (const auto& [id, j] : display.jobs())
      if (j.state == JobState::kFailed) {
        std::cout << "failed: job " << id << (j.error.empty() ? "" : ": " + first_line(j.error)) << "\n";
        break;
      }
    std::cout << "details: granlab show sweep " << s.id << "\n";
    return kExitServerError;
  }
  return kExitOk;
}

}  // namespace

int watch_sweep(Client& client, std::int64_t sweep_id, bool plain) {
  WatchDisplay display(stdout_is_tty(plain));
  Reconnect rc;
  bool use_polling = false;
  bool finished = false;
  bool ever_connected = false;
  while (!finished) {
    pb::Sweep sweep;
    std::vector<pb::Job> jobs;
    if (const grpc::Status st = take_snapshot(client, sweep_id, sweep, jobs); !st.ok()) {
      // Before the first contact a dead server is an error; later it is a restart.
      if (!ever_connected || !transient(st.error_code())) client.check(st);
      rc.wait(display, first_line(st.error_message(), 60));
      continue;
    }
    ever_connected = true;
    display.set_note("");
    display.set_sweep(sweep);
    for (const auto& j : jobs) display.set_job(j);
    display.draw();
    if (display.sweep().finished()) break;

    if (use_polling) {
      std::this_thread::sleep_for(std::chrono::seconds(2));
      continue;
    }
    const grpc::Status st = follow_stream(client, sweep_id, display, rc, finished);
    if (finished) break;
    if (st.ok()) continue;  // the server closed the stream: take a new snapshot and resubscribe
    if (st.error_code() == grpc::StatusCode::UNIMPLEMENTED) {
      use_polling = true;  // an older server: poll instead
      continue;
    }
    if (!transient(st.error_code())) client.check(st);
    rc.wait(display, first_line(st.error_message(), 60));
  }
  display.set_note("");
  display.draw();
  display.finish();
  return print_summary(display);
}

int run_watch(const Connection& c, const WatchOptions& o) {
  const std::int64_t id = parse_id("watch SWEEP", o.sweep);
  Client client(c);
  return watch_sweep(client, id, o.plain);
}

}  // namespace granlab::cli
