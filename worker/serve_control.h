// The worker's process-wide stop state (signals) and the small helpers the
// lease loop (serve.cc) and a job's run (job_run.cc) share: call deadlines,
// the log line, JSON text of a row.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>

#include <nlohmann/json.hpp>

namespace granlab::serve {

using Clock = std::chrono::steady_clock;

inline double secs_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
inline std::chrono::nanoseconds dur(double s) {
  return std::chrono::nanoseconds(static_cast<std::int64_t>(std::clamp(s, 0.0, 1e6) * 1e9));
}

// Deadlines of single calls, seconds. A lease or checkpoint may carry a
// large checkpoint; give it time (at least 1 MB/s on top of a base).
constexpr double kLeaseTimeout = 60;
constexpr double kCallTimeout = 15;
inline double checkpoint_timeout(std::size_t bytes) { return 60.0 + static_cast<double>(bytes) / 1e6; }

// One line on stderr, prefixed with the worker's pid.
void logf(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

// A row's JSON text; invalid UTF-8 in strings is replaced, never thrown on.
std::string dump(const nlohmann::json& j);

// Process-wide stop state. The first SIGTERM/SIGINT asks for a graceful stop
// (finish the state, checkpoint, exit 0); the second gives up pending
// uploads; the third exits at once.
class Control {
 public:
  static Control& get() {
    static Control* c = new Control;  // never destroyed: the sigwait thread outlives main
    return *c;
  }
  // Must run before any other thread exists (gRPC's threads inherit the mask).
  void install_signals();
  bool stopping() const { return signals_.load() >= 1; }
  bool hard_stop() const { return signals_.load() >= 2; }
  double since_stop() const {
    return std::chrono::duration<double>(Clock::now().time_since_epoch() - Clock::duration(stop_time_ns_.load()))
        .count();
  }
  // Sleeps up to `s` seconds or until `wake()` holds after a notify().
  template <class Pred>
  void sleep(double s, Pred wake) {
    std::unique_lock lk(m_);
    cv_.wait_for(lk, dur(s), wake);
  }
  void notify() {
    { std::lock_guard lk(m_); }
    cv_.notify_all();
  }

 private:
  std::atomic<int> signals_{0};
  std::atomic<Clock::rep> stop_time_ns_{0};
  std::mutex m_;
  std::condition_variable cv_;
};

}  // namespace granlab::serve
