// Failed authentications, per peer address, for the log. A scan of tokens or
// a misconfigured script fails thousands of times a minute; one warning per
// attempt would flood the log and hide everything else. The first failure
// from an address in a window is logged; the rest are counted and summed up
// in one line when the window closes.
//
// Failures are only counted, not refused: tokens are 256-bit random (there
// is nothing to guess), and refusing an address would lock out every user
// behind the same NAT with the one who mistyped.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>

namespace granlab::server {

// "ipv4:10.1.2.3:51234" -> "ipv4:10.1.2.3", "ipv6:[::1]:5" -> "ipv6:[::1]";
// a unix peer is kept whole.
std::string peer_address(const std::string& peer);

class AuthFailureLog {
 public:
  explicit AuthFailureLog(double window_s = 60);
  ~AuthFailureLog();
  AuthFailureLog(const AuthFailureLog&) = delete;
  AuthFailureLog& operator=(const AuthFailureLog&) = delete;

  // One failure from `peer`: `what` says what was wrong (never the token).
  void record(const std::string& peer, const std::string& what);
  // Logs the summaries of windows that have closed (also done by its own
  // thread every window/4).
  void flush();
  std::int64_t total() const;

 private:
  struct Window {
    double start = 0;
    std::int64_t count = 0;
    std::string what;
  };
  void summarise(const std::string& addr, const Window& w);

  const double window_s_;
  mutable std::mutex mu_;
  std::map<std::string, Window> by_addr_;
  std::int64_t total_ = 0;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread flusher_;
};

}  // namespace granlab::server
