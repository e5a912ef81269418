#include "server/auth_failures.h"

#include <spdlog/spdlog.h>

#include <chrono>

#include "server/log_text.h"

namespace granlab::server {
namespace {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Beyond this many addresses in one window the rest share one entry, so a
// scan from many addresses cannot grow the map without bound.
constexpr std::size_t kMaxAddresses = 4096;

}  // namespace

std::string peer_address(const std::string& peer) {
  if (!peer.starts_with("ipv4:") && !peer.starts_with("ipv6:")) return peer;
  const auto colon = peer.rfind(':');
  const auto bracket = peer.rfind(']');
  if (colon == std::string::npos || colon < 5 || (bracket != std::string::npos && colon < bracket)) return peer;
  return peer.substr(0, colon);
}

AuthFailureLog::AuthFailureLog(double window_s) : window_s_(window_s) {
  flusher_ = std::thread([this] {
    std::unique_lock lk(mu_);
    while (!cv_.wait_for(lk, std::chrono::duration<double>(window_s_ / 4), [this] { return stop_; })) {
      lk.unlock();
      flush();
      lk.lock();
    }
  });
}

AuthFailureLog::~AuthFailureLog() {
  {
    std::lock_guard lk(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  flusher_.join();
  flush();
}

void AuthFailureLog::summarise(const std::string& addr, const Window& w) {
  if (w.count > 1)
    spdlog::warn("{} more failed authentication(s) from {} in the {:.0f} s after the first (last: {})", w.count - 1,
                 addr, window_s_, w.what);
}

void AuthFailureLog::record(const std::string& peer, const std::string& what) {
  std::string addr = log_text(peer_address(peer), 100);
  const double now = now_s();
  std::lock_guard lk(mu_);
  ++total_;
  if (by_addr_.size() >= kMaxAddresses && !by_addr_.count(addr)) addr = "other addresses";
  auto [it, fresh] = by_addr_.try_emplace(addr);
  Window& w = it->second;
  if (!fresh && now - w.start < window_s_) {
    ++w.count;
    w.what = what;
    return;
  }
  if (!fresh) summarise(addr, w);
  w = {now, 1, what};
  spdlog::warn("{} from {} (further failures from this address in the next {:.0f} s are summed up in one line)", what,
               addr, window_s_);
}

void AuthFailureLog::flush() {
  const double now = now_s();
  std::lock_guard lk(mu_);
  for (auto it = by_addr_.begin(); it != by_addr_.end();) {
    if (now - it->second.start >= window_s_) {
      summarise(it->first, it->second);
      it = by_addr_.erase(it);
    } else {
      ++it;
    }
  }
}

std::int64_t AuthFailureLog::total() const {
  std::lock_guard lk(mu_);
  return total_;
}

}  // namespace granlab::server
