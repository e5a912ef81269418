// Connections and streams (issue: a shared server must not keep slots for
// clients that vanished, nor let one user or one scanner take it over):
// keepalive closes a connection whose peer stopped answering, Watch slots
// are capped per user as well as in all, and failed authentications from
// one address are logged once and then summed up.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>
#include <vector>

#include "fault_util.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;
using Clock = std::chrono::steady_clock;

// A TCP relay to 127.0.0.1:target that can freeze: it then neither reads nor
// writes nor closes, like a peer whose machine went away without a FIN.
class FreezableProxy {
 public:
  explicit FreezableProxy(int target) : target_(target) {
    listen_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    ::bind(listen_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    ::listen(listen_, 4);
    ::getsockname(listen_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    relay_ = std::thread([this] { loop(); });
  }
  ~FreezableProxy() {
    stop_ = true;
    relay_.join();
    for (int fd : fds_) ::close(fd);
    ::close(listen_);
  }
  int port() const { return port_; }
  void freeze() { frozen_ = true; }

 private:
  int connect_target() const {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(static_cast<uint16_t>(target_));
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) ::close(fd), std::abort();
    return fd;
  }
  void loop() {
    while (!stop_) {
      std::vector<pollfd> p{{listen_, POLLIN, 0}};
      if (!frozen_)
        for (int fd : fds_) p.push_back({fd, POLLIN, 0});
      if (::poll(p.data(), p.size(), 50) <= 0) continue;
      if (p[0].revents & POLLIN) {
        const int c = ::accept(listen_, nullptr, nullptr);
        fds_.push_back(c);
        fds_.push_back(connect_target());  // pairs: (client, server) at (2k, 2k+1)
      }
      for (size_t i = 1; i < p.size(); ++i) {
        if (!(p[i].revents & (POLLIN | POLLHUP))) continue;
        const size_t k = i - 1;
        char buf[1 << 16];
        const ssize_t n = ::read(fds_[k], buf, sizeof buf);
        if (n > 0) (void)!::write(fds_[k ^ 1], buf, static_cast<size_t>(n));
      }
    }
  }

  int target_, listen_ = -1, port_ = 0;
  std::atomic<bool> stop_{false}, frozen_{false};
  std::vector<int> fds_;
  std::thread relay_;
};

v1::SubmitSweepResponse submit_as(LiveServer& srv, const std::string& token, const std::string& name) {
  v1::SubmitSweepResponse resp;
  EXPECT_TRUE(srv.user().SubmitSweep(LiveServer::ctx(token).get(), tiny_sweep(name, 1, 1), &resp).ok());
  return resp;
}

// A Watch that has had its first event; hung up when it goes out of scope.
struct OpenWatch {
  std::unique_ptr<grpc::ClientContext> ctx;
  std::unique_ptr<grpc::ClientReader<v1::WatchEvent>> reader;
  bool first = false;
  OpenWatch(v1::Granlab::Stub& stub, const std::string& token, std::int64_t sweep) : ctx(LiveServer::ctx(token, 60)) {
    v1::WatchRequest wr;
    wr.set_sweep_id(sweep);
    reader = stub.Watch(ctx.get(), wr);
    v1::WatchEvent ev;
    first = reader->Read(&ev);
  }
  grpc::Status refused() { return first ? grpc::Status::OK : reader->Finish(); }
  ~OpenWatch() {
    ctx->TryCancel();
    if (first) (void)reader->Finish();
  }
};

// Before keepalive the server kept a frozen peer's Watch (and with it a slot
// of --max-watches) until TCP gave up, hours later.
TEST(Connections, AWatchWhosePeerVanishedFreesItsSlotInSeconds) {
  ServerOptions opt;
  opt.max_watch_streams = 1;
  opt.keepalive_s = 1;
  opt.keepalive_timeout_s = 1;
  LiveServer srv(opt);
  const auto sweep = submit_as(srv, "", "keepalive").sweep_id();
  FreezableProxy proxy(srv.port());
  auto via_proxy = v1::Granlab::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(proxy.port()), grpc::InsecureChannelCredentials()));
  auto frozen = std::make_unique<OpenWatch>(*via_proxy, "", sweep);
  ASSERT_TRUE(frozen->first);
  {
    OpenWatch second(srv.user(), "", sweep);
    EXPECT_EQ(second.refused().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  proxy.freeze();
  const auto t0 = Clock::now();
  bool freed = false;
  while (!freed && Clock::now() - t0 < std::chrono::seconds(30)) {
    OpenWatch w(srv.user(), "", sweep);
    freed = w.first;
    if (!freed) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_TRUE(freed) << "the frozen peer's Watch still holds the only slot after 30 s";
  std::printf("[connections] the frozen peer's slot was free after %.1f s (keepalive 1 s + 1 s timeout)\n",
              std::chrono::duration<double>(Clock::now() - t0).count());
  frozen.reset();
}

TEST(Connections, OneUserHoldsAtMostItsShareOfTheWatchSlots) {
  ServerOptions opt;
  opt.max_watch_streams_per_user = 2;
  LiveServer srv(opt);
  const std::string alice = *srv.store().tokens().create_token("alice", Role::kUser);
  const std::string bob = *srv.store().tokens().create_token("bob", Role::kUser);
  const auto a = submit_as(srv, alice, "alice's").sweep_id();
  const auto b = submit_as(srv, bob, "bob's").sweep_id();
  {
    OpenWatch a1(srv.user(), alice, a), a2(srv.user(), alice, a);
    ASSERT_TRUE(a1.first && a2.first);
    OpenWatch a3(srv.user(), alice, a);
    const grpc::Status s = a3.refused();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(s.error_message().find("you already have 2 watch streams open"), std::string::npos) << s.error_message();
    OpenWatch b1(srv.user(), bob, b);
    EXPECT_TRUE(b1.first) << "bob is refused because of alice's streams";
  }
  // Closed streams give their slots back (once the server's Watch loop sees
  // the hang-up, within a poll interval).
  bool again = false;
  for (auto t0 = Clock::now(); !again && Clock::now() - t0 < std::chrono::seconds(10);) {
    OpenWatch w(srv.user(), alice, a);
    again = w.first;
    if (!again) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(again);
}

TEST(Connections, FailedAuthenticationsFromOneAddressAreLoggedOnceThenSummedUp) {
  ServerOptions opt;
  opt.auth_failure_window_s = 1;
  LogCapture log;
  double attempts_s = 0;
  {
    LiveServer srv(opt);
    v1::ListSweepsResponse r;
    const auto t0 = Clock::now();
    for (int i = 0; i < 200; ++i)
      ASSERT_EQ(srv.user().ListSweeps(LiveServer::ctx("glt_not-a-token").get(), {}, &r).error_code(),
                grpc::StatusCode::UNAUTHENTICATED);
    attempts_s = std::chrono::duration<double>(Clock::now() - t0).count();
    std::this_thread::sleep_for(std::chrono::milliseconds(1600));  // the window closes; its summary is logged
  }
  // At most a first line and a summary per window the attempts spanned
  // (one more window for the boundary), however slow the machine.
  const int windows = static_cast<int>(std::ceil(attempts_s / opt.auth_failure_window_s)) + 1;
  const std::string text = log.text();
  auto count = [&](const std::string& what) {
    int n = 0;
    for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
  };
  const int firsts = count("rejected an unknown token from ipv4:127.0.0.1 (further failures");
  const int summaries = count("more failed authentication(s) from ipv4:127.0.0.1");
  EXPECT_GE(firsts, 1) << text;
  EXPECT_LE(firsts + summaries, 2 * windows) << "one line per attempt? " << attempts_s << " s of attempts\n" << text;
  EXPECT_GE(summaries, 1) << text;
  EXPECT_EQ(text.find("glt_not-a-token"), std::string::npos) << "a token in the log";
  std::printf("[connections] 200 failed authentications in %.2f s: %d first-of-window lines, %d summaries\n",
              attempts_s, firsts, summaries);
}

}  // namespace
}  // namespace granlab::server
