// Signals and the log line of the worker (serve_control.h).
#include "serve_control.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

namespace granlab::serve {

void logf(const char* fmt, ...) {
  char buf[1024];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  std::fprintf(stderr, "granlab-worker[%d]: %s\n", static_cast<int>(::getpid()), buf);
}

std::string dump(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

void Control::install_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  // A signal whose action is SIG_IGN (inherited, e.g. from a shell's
  // background job) is discarded even when blocked; give both a handler so
  // sigwait sees them. The handler itself never runs: they stay blocked.
  struct sigaction sa = {};
  sa.sa_handler = [](int) {};
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  std::thread([this, set] {
    for (;;) {
      int sig = 0;
      if (sigwait(&set, &sig) != 0) continue;
      const int n = ++signals_;
      if (n == 1) {
        stop_time_ns_ = Clock::now().time_since_epoch().count();
        logf("%s: stopping (a running job first finishes its state and uploads a checkpoint)", strsignal(sig));
      } else if (n == 2) {
        logf("%s again: giving up pending uploads", strsignal(sig));
      } else {
        logf("%s a third time: exiting now", strsignal(sig));
        std::_Exit(130);
      }
      notify();
    }
  }).detach();
}

}  // namespace granlab::serve
