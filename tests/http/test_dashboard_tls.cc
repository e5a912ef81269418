// The dashboard off loopback: HTTPS with the server's TLS certificate, and a
// user token on every request (header or the login form's HttpOnly cookie).
#include <nlohmann/json.hpp>

#include "dashboard_fixture.h"

namespace granlab::server::testing {
namespace {

using nlohmann::json;

// A throwaway self-signed certificate for 127.0.0.1 (openssl CLI, as an
// operator would make one); false if openssl is missing.
bool make_cert(const TempDir& dir) {
  const std::string cmd = "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=127.0.0.1 -keyout " +
                          dir.file("key.pem") + " -out " + dir.file("cert.pem") + " >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}

class DashboardTls : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!make_cert(dir_)) GTEST_SKIP() << "no openssl command to make a certificate";
    store_ = fill_store(dir_.file("tls.db"));
    // 0.0.0.0: reachable from the network, so TLS and tokens are required.
    server_ = std::make_unique<DashboardProcess>(
        dir_, dir_.file("tls.db"), "0.0.0.0:0",
        std::vector<std::string>{"--tls-cert", dir_.file("cert.pem"), "--tls-key", dir_.file("key.pem")});
    ASSERT_GT(server_->port(), 0) << server_->log();
  }
  std::unique_ptr<httplib::SSLClient> client() {
    auto c = std::make_unique<httplib::SSLClient>("127.0.0.1", server_->port());
    c->enable_server_certificate_verification(false);  // self-signed, made above
    c->set_read_timeout(10, 0);
    return c;
  }

  TempDir dir_;
  DashboardStore store_;
  std::unique_ptr<DashboardProcess> server_;
};

TEST_F(DashboardTls, TokensAreRequiredByHeaderOrCookie) {
  auto cp = client();
  httplib::SSLClient& c = *cp;
  auto anon = c.Get("/api/v1/sweeps");
  ASSERT_TRUE(anon) << httplib::to_string(anon.error());
  EXPECT_EQ(anon->status, 401);
  EXPECT_NE(anon->body.find("requires a token"), std::string::npos);
  auto page = c.Get("/sweeps/1");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 303);  // pages send the browser to the login form
  EXPECT_EQ(page->get_header_value("Location"), "/login?next=/sweeps/1");

  auto alice = c.Get("/api/v1/sweeps", {{"Authorization", "Bearer " + store_.tokens.at("alice")}});
  ASSERT_TRUE(alice);
  EXPECT_EQ(alice->status, 200);
  EXPECT_EQ(json::parse(alice->body)["items"].size(), 1u);

  auto bad = c.Post("/login", "token=glt_wrong&next=/", "application/x-www-form-urlencoded");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 401);
  EXPECT_FALSE(bad->has_header("Set-Cookie"));

  auto login = c.Post("/login", "token=" + store_.tokens.at("bob") + "&next=/sweeps/2",
                      "application/x-www-form-urlencoded");
  ASSERT_TRUE(login);
  EXPECT_EQ(login->status, 303);
  EXPECT_EQ(login->get_header_value("Location"), "/sweeps/2");
  const std::string cookie = login->get_header_value("Set-Cookie");
  for (const char* flag : {"HttpOnly", "Secure", "SameSite=Strict"}) EXPECT_NE(cookie.find(flag), std::string::npos) << cookie;
  const std::string pair = cookie.substr(0, cookie.find(';'));
  auto mine = c.Get("/sweeps/2", {{"Cookie", pair}});
  ASSERT_TRUE(mine);
  EXPECT_EQ(mine->status, 200);
  auto theirs = c.Get("/sweeps/1", {{"Cookie", pair}});
  ASSERT_TRUE(theirs);
  EXPECT_EQ(theirs->status, 403);  // alice's sweep

  // A login may only lead back into the dashboard, never to another site.
  auto away = c.Post("/login", "token=" + store_.tokens.at("bob") + "&next=//evil.example/",
                     "application/x-www-form-urlencoded");
  ASSERT_TRUE(away);
  EXPECT_EQ(away->get_header_value("Location"), "/");
}

TEST(DashboardPolicyTls, PlainHttpToTheTlsPortGetsNothing) {
  TempDir dir;
  if (!make_cert(dir)) GTEST_SKIP() << "no openssl command to make a certificate";
  DashboardProcess p(dir, dir.file("p.db"), "0.0.0.0:0",
                     {"--tls-cert", dir.file("cert.pem"), "--tls-key", dir.file("key.pem")});
  ASSERT_GT(p.port(), 0) << p.log();
  httplib::Client plain("127.0.0.1", p.port());
  plain.set_read_timeout(5, 0);
  auto r = plain.Get("/api/v1/sweeps");
  EXPECT_TRUE(!r || r->status != 200);
}

}  // namespace
}  // namespace granlab::server::testing
