// The dashboard's HTTP side under the attacks a client on the network or on
// the same host can make, each against a real granlab-server process:
// memory, descriptors and time per client stay bounded, gRPC keeps
// answering, and what must be refused is (server/README.md, Dashboard).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "dashboard_fixture.h"
#include "granlab.grpc.pb.h"

namespace granlab::server::testing {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr long kMiB = 1024 * 1024;

// One of the /proc/PID/status sizes (VmRSS, VmHWM) in bytes.
long vm_bytes(pid_t pid, const std::string& key) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key + ":", 0) == 0) return std::atol(line.c_str() + key.size() + 1) * 1024;
  return -1;
}

long open_descriptors(pid_t pid) {
  long n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/fd")) ++n;
  return n;
}

// A TCP connection to 127.0.0.1:port from the loopback address `from`
// (127.0.0.0/8 is all this host's), so one test can be many clients.
int connect_from(const char* from, int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in src{};
  src.sin_family = AF_INET;
  inet_pton(AF_INET, from, &src.sin_addr);
  if (bind(fd, reinterpret_cast<sockaddr*>(&src), sizeof src) != 0) {
    close(fd);
    return -1;
  }
  sockaddr_in dst{};
  dst.sin_family = AF_INET;
  dst.sin_port = htons(static_cast<uint16_t>(port));
  dst.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&dst), sizeof dst) != 0) {
    close(fd);
    return -1;
  }
  timeval tv{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  return fd;
}

// Sends `bytes` until they are all sent or the server stops taking them.
bool send_all(int fd, const std::string& bytes) {
  size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = send(fd, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return false;
    off += static_cast<size_t>(n);
  }
  return true;
}

// Everything the server sends until it closes (or 5 s of silence).
std::string read_all(int fd) {
  std::string out;
  char buf[65536];
  for (;;) {
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<size_t>(n));
  }
  return out;
}

// A whole request on a fresh connection from `from`; the raw answer.
std::string exchange(int port, const std::string& request, const char* from = "127.0.0.1") {
  const int fd = connect_from(from, port);
  if (fd < 0) return "";
  send_all(fd, request);
  std::string r = read_all(fd);
  close(fd);
  return r;
}

int status_of(const std::string& raw) { return raw.size() > 12 ? std::atoi(raw.c_str() + 9) : 0; }

std::string get_request(int port, const std::string& target, const std::string& extra = "") {
  return "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) + "\r\n" + extra +
         "Connection: close\r\n\r\n";
}

// gRPC on the same server answers a listing within 5 s.
bool grpc_answers(int grpc_port) {
  auto ch = grpc::CreateChannel("127.0.0.1:" + std::to_string(grpc_port), grpc::InsecureChannelCredentials());
  auto stub = v1::Granlab::NewStub(ch);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  v1::ListSweepsResponse r;
  return stub->ListSweeps(&ctx, {}, &r).ok();
}

void raise_own_descriptor_limit() {
  rlimit rl{};
  getrlimit(RLIMIT_NOFILE, &rl);
  rl.rlim_cur = rl.rlim_max;
  setrlimit(RLIMIT_NOFILE, &rl);
}

bool make_cert(const TempDir& dir) {
  const std::string cmd = "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=127.0.0.1 -keyout " +
                          dir.file("key.pem") + " -out " + dir.file("cert.pem") + " >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}

// What an attacker streams at the server: a header block that never ends,
// or a chunked body that never ends. `total` bytes at most.
std::string endless_header_piece() {
  std::string piece;
  while (piece.size() < 64 * 1024) piece += "X-A: b\r\n";
  return piece;
}
std::string chunk_piece() {
  return "100000\r\n" + std::string(0x100000, 'a') + "\r\n";  // 1 MiB chunks
}

// Streams `head` then `piece` repeatedly, `total` bytes in all, over a
// plain connection; how many bytes the server took before it closed.
long flood_plain(int port, const std::string& head, const std::string& piece, long total) {
  const int fd = connect_from("127.0.0.1", port);
  if (fd < 0) return -1;
  long sent = send_all(fd, head) ? static_cast<long>(head.size()) : 0;
  while (sent < total && send_all(fd, piece)) sent += static_cast<long>(piece.size());
  close(fd);
  return sent;
}

// The same over TLS (OpenSSL, no verification: the certificate is the test's own).
long flood_tls(int port, const std::string& head, const std::string& piece, long total) {
  SSL_CTX* ctx = SSL_CTX_new(TLS_client_method());
  const int fd = connect_from("127.0.0.1", port);
  SSL* ssl = SSL_new(ctx);
  SSL_set_fd(ssl, fd);
  long sent = -1;
  if (SSL_connect(ssl) == 1) {
    sent = 0;
    auto put = [&](const std::string& s) { return SSL_write(ssl, s.data(), static_cast<int>(s.size())) > 0; };
    if (put(head)) sent += static_cast<long>(head.size());
    while (sent < total && put(piece)) sent += static_cast<long>(piece.size());
  }
  SSL_free(ssl);
  close(fd);
  SSL_CTX_free(ctx);
  return sent;
}

class DashboardAttack : public ::testing::Test {
 protected:
  void SetUp() override {
    signal(SIGPIPE, SIG_IGN);  // OpenSSL writes without MSG_NOSIGNAL
    raise_own_descriptor_limit();
    store_ = fill_store(dir_.file("a.db"));
  }
  std::unique_ptr<DashboardProcess> start(std::vector<std::string> extra = {}, ServerLaunch launch = {},
                                          const std::string& http = "127.0.0.1:0") {
    auto p = std::make_unique<DashboardProcess>(dir_, dir_.file("a.db"), http, extra, launch);
    EXPECT_GT(p->port(), 0) << p->log();
    return p;
  }
  // The growth of the server's peak memory while `attack` runs.
  long peak_growth(const DashboardProcess& p, const std::function<void()>& attack) {
    // Warm up the paths a normal request takes, so their first-use memory is not counted.
    exchange(p.port(), get_request(p.port(), "/api/v1/whoami"));
    const long before = vm_bytes(p.pid(), "VmHWM");
    attack();
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const long growth = vm_bytes(p.pid(), "VmHWM") - before;
    std::printf("[attack] %s: server peak RSS %+.1f MiB\n",
                ::testing::UnitTest::GetInstance()->current_test_info()->name(), growth / double(kMiB));
    return growth;
  }

  TempDir dir_;
  DashboardStore store_;
};

// Row 1: a header block that never ends (32 MiB sent; 28fdae3: RSS +450 MB).
TEST_F(DashboardAttack, EndlessHeadersCostBoundedMemory) {
  auto p = start();
  long taken = 0;
  const long growth = peak_growth(*p, [&] {
    taken = flood_plain(p->port(), "GET /api/v1/whoami HTTP/1.1\r\nHost: 127.0.0.1\r\n", endless_header_piece(),
                        32 * kMiB);
  });
  EXPECT_LT(growth, 32 * kMiB) << "peak memory grew by " << growth / kMiB << " MiB";
  EXPECT_LT(taken, 32 * kMiB) << "the server read the whole header flood";
  EXPECT_EQ(status_of(exchange(p->port(), get_request(p->port(), "/api/v1/whoami"))), 200);
}

// Row 1 over TLS (28fdae3: 16 MiB of headers cost +224 MB).
TEST_F(DashboardAttack, EndlessHeadersOverTlsCostBoundedMemory) {
  if (!make_cert(dir_)) GTEST_SKIP() << "no openssl command to make a certificate";
  auto p = start({"--tls-cert", dir_.file("cert.pem"), "--tls-key", dir_.file("key.pem")}, {}, "0.0.0.0:0");
  long taken = 0;
  const long growth = peak_growth(*p, [&] {
    taken = flood_tls(p->port(), "GET /api/v1/whoami HTTP/1.1\r\nHost: 127.0.0.1\r\n", endless_header_piece(),
                      32 * kMiB);
  });
  EXPECT_GE(taken, 0) << "no TLS handshake";
  EXPECT_LT(growth, 32 * kMiB) << "peak memory grew by " << growth / kMiB << " MiB";
  EXPECT_LT(taken, 32 * kMiB);
}

// Row 1b: a 256 MiB chunked body to /login (28fdae3: RSS +511 MB, then 413).
TEST_F(DashboardAttack, EndlessChunkedBodyCostsBoundedMemory) {
  auto p = start();
  const std::string head = "POST /login HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(p->port()) +
                           "\r\nContent-Type: application/x-www-form-urlencoded\r\nTransfer-Encoding: chunked\r\n\r\n";
  long taken = 0;
  const long growth = peak_growth(*p, [&] { taken = flood_plain(p->port(), head, chunk_piece(), 256 * kMiB); });
  EXPECT_LT(growth, 32 * kMiB) << "peak memory grew by " << growth / kMiB << " MiB";
  EXPECT_LT(taken, 256 * kMiB);
  // The limit is the decoded body's, answered as such.
  const std::string small = head + "8000\r\n" + std::string(0x8000, 'a') + "\r\n0\r\n\r\n";
  EXPECT_EQ(status_of(exchange(p->port(), small)), 413);
}

// Row 2: gRPC on a unix socket (peer uid checked) with a TCP dashboard
// (28fdae3: any local user was the admin "local").
TEST_F(DashboardAttack, UnixSocketGrpcMeansTokensOnTheDashboard) {
  ServerLaunch l;
  l.grpc_listen = "unix:" + dir_.file("g.sock");
  auto p = start({}, l);
  const std::string anon = exchange(p->port(), get_request(p->port(), "/api/v1/whoami"));
  EXPECT_EQ(status_of(anon), 401) << anon;
  const std::string alice = exchange(
      p->port(), get_request(p->port(), "/api/v1/whoami", "Authorization: Bearer " + store_.tokens.at("alice") + "\r\n"));
  EXPECT_EQ(status_of(alice), 200) << alice;
  EXPECT_NE(alice.find("\"user\":\"alice\""), std::string::npos);
}

// Row 3: more idle connections than the process has descriptors, from 40
// client addresses (28fdae3 under ulimit -n 1024: gRPC "Too many open
// files", `granlab list` DEADLINE_EXCEEDED).
TEST_F(DashboardAttack, ConnectionFloodLeavesGrpcItsDescriptors) {
  ServerLaunch l;
  if (!std::filesystem::exists("/usr/bin/prlimit")) GTEST_SKIP() << "no /usr/bin/prlimit (util-linux)";
  l.prefix = {"/usr/bin/prlimit", "--nofile=1024:1024", "--"};
  auto p = start({}, l);
  ASSERT_GT(p->grpc_port(), 0) << p->log();
  std::vector<int> held;
  for (int a = 0; a < 40; ++a) {
    const std::string from = "127.0.0." + std::to_string(10 + a);
    for (int k = 0; k < 28; ++k) {
      const int fd = connect_from(from.c_str(), p->port());
      if (fd >= 0) held.push_back(fd);
    }
  }
  EXPECT_GE(held.size(), 1100u);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_TRUE(grpc_answers(p->grpc_port())) << p->log();
  // The dashboard holds at most its cap (a quarter of 1024) of them.
  EXPECT_LT(open_descriptors(p->pid()), 512) << "open descriptors";
  const std::string late = exchange(p->port(), get_request(p->port(), "/api/v1/whoami"), "127.0.0.99");
  EXPECT_EQ(status_of(late), 503) << late;
  for (int fd : held) close(fd);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(status_of(exchange(p->port(), get_request(p->port(), "/api/v1/whoami"), "127.0.0.99")), 200);
  EXPECT_EQ(p->log().find("Too many open files"), std::string::npos) << p->log();
  EXPECT_NE(p->log().find("refused over the limits"), std::string::npos);
}

// Row 3, one address: beyond its share a client gets 503 while others are served.
TEST_F(DashboardAttack, OneClientGetsItsShareOfConnections) {
  auto p = start({"--http-max-per-client", "4"});
  std::vector<int> held;
  for (int k = 0; k < 4; ++k) held.push_back(connect_from("127.0.0.5", p->port()));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(status_of(exchange(p->port(), get_request(p->port(), "/api/v1/whoami"), "127.0.0.5")), 503);
  EXPECT_EQ(status_of(exchange(p->port(), get_request(p->port(), "/api/v1/whoami"), "127.0.0.6")), 200);
  for (int fd : held) close(fd);
}

// Row 4: clients that trickle their headers, one byte a second (28fdae3: a
// normal request got no answer in 54 s; the timeout was per read).
TEST_F(DashboardAttack, TricklingClientsAreCutAtTheRequestDeadline) {
  auto p = start();
  std::vector<int> slow;
  for (int k = 0; k < 32; ++k) slow.push_back(connect_from("127.0.0.1", p->port()));
  const std::string req = get_request(p->port(), "/api/v1/whoami");
  const auto t0 = Clock::now();
  std::vector<double> cut(slow.size(), -1);
  bool checked = false;
  for (size_t byte = 0; byte < req.size() - 4 && Clock::now() - t0 < std::chrono::seconds(16); ++byte) {
    for (size_t k = 0; k < slow.size(); ++k)
      if (cut[k] < 0 && send(slow[k], &req[byte], 1, MSG_NOSIGNAL) != 1)
        cut[k] = std::chrono::duration<double>(Clock::now() - t0).count();
    if (!checked && Clock::now() - t0 > std::chrono::seconds(2)) {
      // While they trickle, others are answered at once, gRPC included.
      const auto a = Clock::now();
      EXPECT_EQ(status_of(exchange(p->port(), req, "127.0.0.3")), 200);
      EXPECT_LT(std::chrono::duration<double>(Clock::now() - a).count(), 2.0);
      EXPECT_TRUE(grpc_answers(p->grpc_port()));
      checked = true;
    }
    if (std::all_of(cut.begin(), cut.end(), [](double c) { return c >= 0; })) break;
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  EXPECT_TRUE(checked);
  for (size_t k = 0; k < slow.size(); ++k) {
    // Cut after the 10 s deadline: the first send after the close may still
    // succeed (the reset comes back with it), so a second later at most.
    EXPECT_GE(cut[k], 9.0) << "connection " << k;
    EXPECT_LE(cut[k], 14.0) << "connection " << k;
    close(slow[k]);
  }
}

// Row 5: DNS rebinding: a page of attacker.example that resolves to
// 127.0.0.1 (28fdae3: 200 with every job as CSV).
TEST_F(DashboardAttack, ForeignHostIsMisdirectedWithoutTokens) {
  auto p = start();
  const std::string r = exchange(p->port(), "GET /api/v1/jobs?format=csv HTTP/1.1\r\nHost: attacker.example:" +
                                                std::to_string(p->port()) +
                                                "\r\nOrigin: http://attacker.example\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(status_of(r), 421) << r;
  EXPECT_EQ(r.find("alice"), std::string::npos);
  for (const std::string host : {"localhost", "127.0.0.1", "[::1]"}) {
    const std::string ok = exchange(p->port(), "GET /api/v1/whoami HTTP/1.1\r\nHost: " + host + ":" +
                                                   std::to_string(p->port()) + "\r\nConnection: close\r\n\r\n");
    EXPECT_EQ(status_of(ok), 200) << host;
  }
}

// Row 6: a store created under umask 022 (28fdae3: 0644, readable by any local user).
TEST_F(DashboardAttack, StoreFilesAreTheServersUsersAlone) {
  const mode_t old = umask(022);
  const std::string db = dir_.file("fresh.db");
  {
    DashboardProcess p(dir_, db, "127.0.0.1:0");
    ASSERT_GT(p.port(), 0) << p.log();
    for (const std::string& f : {db, db + "-wal", db + "-shm"}) {
      struct stat st {};
      ASSERT_EQ(stat(f.c_str(), &st), 0) << f;
      EXPECT_EQ(st.st_mode & 0777, 0600u) << f;
    }
  }
  // A store the test made (0644 under this umask) is reported at start.
  chmod(dir_.file("a.db").c_str(), 0644);
  auto p = start();
  EXPECT_NE(p->log().find("readable or writable by other users"), std::string::npos) << p->log();
  umask(old);
}

std::string form_post(int port, const std::string& target, const std::string& body, const std::string& extra = "") {
  return "POST " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
         "\r\nContent-Type: application/x-www-form-urlencoded\r\n" + extra + "Content-Length: " +
         std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body;
}

std::string header_of(const std::string& raw, const std::string& name) {
  const auto at = raw.find("\r\n" + name + ": ");
  if (at == std::string::npos) return "";
  const auto start = at + name.size() + 4;
  return raw.substr(start, raw.find("\r\n", start) - start);
}

// Row 7: next=/<TAB>/evil.example (28fdae3: Location "/\t/evil.example").
TEST_F(DashboardAttack, LoginLeadsOnlyToTheDashboardsOwnPages) {
  auto p = start();
  const std::string tok = store_.tokens.at("bob");
  for (const std::string next : {"/%09/evil.example", "//evil.example", "/\\evil.example", "https://evil.example",
                                 "/sweeps/1@evil.example"}) {
    const std::string r = exchange(p->port(), form_post(p->port(), "/login", "token=" + tok + "&next=" + next));
    EXPECT_EQ(status_of(r), 303) << next;
    EXPECT_EQ(header_of(r, "Location"), "/") << next;
  }
  const std::string own = exchange(p->port(), form_post(p->port(), "/login", "token=" + tok + "&next=%2Fsweeps%2F2"));
  EXPECT_EQ(header_of(own, "Location"), "/sweeps/2");
}

// Row 8: a token in the URL, and a login forced by another site (28fdae3:
// logged in from ?token=, and a cross-site POST was accepted).
TEST_F(DashboardAttack, LoginTakesTheFormBodyFromTheDashboardOnly) {
  auto p = start();
  const std::string tok = store_.tokens.at("bob");
  const std::string in_url = exchange(p->port(), form_post(p->port(), "/login?token=" + tok, ""));
  EXPECT_EQ(status_of(in_url), 400) << in_url;
  EXPECT_EQ(header_of(in_url, "Set-Cookie"), "");
  const std::string cross = exchange(
      p->port(), form_post(p->port(), "/login", "token=" + tok, "Origin: http://evil.example\r\n"));
  EXPECT_EQ(status_of(cross), 403) << cross;
  EXPECT_EQ(header_of(cross, "Set-Cookie"), "");
  const std::string fetch = exchange(
      p->port(), form_post(p->port(), "/login", "token=" + tok, "Sec-Fetch-Site: cross-site\r\n"));
  EXPECT_EQ(status_of(fetch), 403);
  const std::string logout = exchange(p->port(), form_post(p->port(), "/logout", "", "Sec-Fetch-Site: cross-site\r\n"));
  EXPECT_EQ(status_of(logout), 403);
  const std::string same = exchange(
      p->port(), form_post(p->port(), "/login", "token=" + tok,
                           "Origin: http://127.0.0.1:" + std::to_string(p->port()) + "\r\nSec-Fetch-Site: same-origin\r\n"));
  EXPECT_EQ(status_of(same), 303) << same;
  EXPECT_NE(header_of(same, "Set-Cookie").find("HttpOnly"), std::string::npos);
}

// Row 9: a parameter name that is not UTF-8 (28fdae3: 500 with the JSON
// library's exception text in a header, security headers doubled).
TEST_F(DashboardAttack, UndecodableParametersAre400WithoutInternals) {
  auto p = start();
  for (const std::string target : {"/api/v1/sweeps?lim%ffit=1", "/api/v1/sweeps?limit=%C0%AF", "/api/v1/sweeps?x=%zz",
                                   "/api/v1/jobs/%ff"}) {
    const std::string r = exchange(p->port(), get_request(p->port(), target));
    EXPECT_EQ(status_of(r), 400) << target << "\n" << r;
    EXPECT_EQ(r.find("EXCEPTION"), std::string::npos) << r;
    EXPECT_EQ(r.find("json.exception"), std::string::npos) << r;
    const std::string body = r.substr(r.find("\r\n\r\n") + 4);
    EXPECT_FALSE(json::parse(body, nullptr, false).is_discarded()) << body;
    size_t csp = 0;
    for (size_t at = r.find("Content-Security-Policy:"); at != std::string::npos;
         at = r.find("Content-Security-Policy:", at + 1))
      ++csp;
    EXPECT_EQ(csp, 1u) << r;
  }
}

// Row 10: a job in alice's and bob's sweeps (de-duplicated), listed by bob
// (28fdae3: it showed alice's sweep id).
TEST_F(DashboardAttack, AUserSeesOnlyTheirOwnSweepIds) {
  const std::string db = dir_.file("shared.db");
  std::int64_t alice_sweep = 0, bob_sweep = 0;
  std::map<std::string, std::string> tokens;
  {
    auto store = open_store(db);
    for (const char* u : {"alice", "bob"}) tokens[u] = *store->tokens().create_token(u, Role::kUser);
    const NewJob job = make_job(0.3, 1, true, "shared");
    const std::int64_t alice = (*store->tokens().identify(tokens["alice"]))->user_id;
    const std::int64_t bob = (*store->tokens().identify(tokens["bob"]))->user_id;
    alice_sweep = store->sweeps().submit_sweep(alice, "a", R"({"name":"a"})", "v", {job})->sweep_id;
    bob_sweep = store->sweeps().submit_sweep(bob, "b", R"({"name":"b"})", "v", {job})->sweep_id;
  }
  ASSERT_NE(alice_sweep, bob_sweep);
  DashboardProcess p(dir_, db, "127.0.0.1:0");
  for (const auto& [who, want] : {std::pair<std::string, std::int64_t>{"bob", bob_sweep}, {"alice", alice_sweep}}) {
    const std::string r = exchange(
        p.port(), get_request(p.port(), "/api/v1/jobs", "Authorization: Bearer " + tokens[who] + "\r\n"));
    json j = json::parse(r.substr(r.find("\r\n\r\n") + 4), nullptr, false);
    ASSERT_EQ(j["items"].size(), 1u) << r;
    EXPECT_EQ(j["items"][0]["sweep_id"], want) << who;
  }
}

}  // namespace
}  // namespace granlab::server::testing
