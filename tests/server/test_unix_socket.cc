// Local sockets and the tokenless admin (issue 15, item 3): an abstract
// socket is refused in --auth auto mode, and on a `unix:` socket only the
// admin uid may call without a token.
#include <unistd.h>

#include "fault_util.h"
#include "server_test_util.h"

namespace granlab::server::testing {
namespace {

struct UnixServer {
  TempDir dir;
  std::unique_ptr<Store> store = open_store(dir.file("granlab.db"));
  std::unique_ptr<Server> server;
  std::shared_ptr<grpc::Channel> channel;

  explicit UnixServer(long long admin_uid) {
    ServerOptions opt;
    opt.listen = "unix:" + dir.file("granlab.sock");
    opt.local_admin_uid = admin_uid;
    auto s = Server::start(*store, opt);
    EXPECT_TRUE(s.ok()) << s.status().ToString();
    if (s.ok()) server = std::move(s).value();
    channel = grpc::CreateChannel(opt.listen, grpc::InsecureChannelCredentials());
  }
  grpc::StatusCode list_sweeps(const std::string& token = "") {
    v1::ListSweepsResponse r;
    return v1::Granlab::NewStub(channel)->ListSweeps(LiveServer::ctx(token).get(), {}, &r).error_code();
  }
};

TEST(UnixSocket, AbstractSocketNeedsAuthRequired) {
  TempDir dir;
  auto store = open_store(dir.file("granlab.db"));
  ServerOptions opt;
  opt.listen = "unix-abstract:granlab-test-" + std::to_string(::getpid());
  auto refused = Server::start(*store, opt);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find("--auth required"), std::string::npos) << refused.status().message();

  opt.auth = AuthMode::kRequired;
  auto started = Server::start(*store, opt);
  ASSERT_TRUE(started.ok()) << started.status().ToString();
  EXPECT_TRUE((*started)->tokens_required());
}

TEST(UnixSocket, OwnUidIsTheTokenlessAdmin) {
  UnixServer s(-1);  // the server's own uid, which is also ours
  ASSERT_TRUE(s.server);
  EXPECT_FALSE(s.server->tokens_required());
  EXPECT_EQ(s.list_sweeps(), grpc::StatusCode::OK);
}

TEST(UnixSocket, ForeignUidNeedsAToken) {
  // Our uid is not the admin uid here: to the server we are another user.
  UnixServer s(static_cast<long long>(::geteuid()) + 1);
  ASSERT_TRUE(s.server);
  EXPECT_EQ(s.list_sweeps(), grpc::StatusCode::UNAUTHENTICATED);
  v1::LeaseResponse lease;
  EXPECT_EQ(v1::Worker::NewStub(s.channel)->Lease(LiveServer::ctx().get(), worker_lease(), &lease).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  const std::string alice = *s.store->tokens().create_token("alice", Role::kUser);
  EXPECT_EQ(s.list_sweeps(alice), grpc::StatusCode::OK);
}


// The local pool of a server on a unix socket dials that socket (it used to
// dial 127.0.0.1 at the socket's fake port 1 and never ran a job).
TEST(UnixSocket, TheLocalPoolOfAUnixSocketServerRunsItsJobs) {
  TempDir dir;
  const std::string sock = "unix:" + dir.file("pool.sock");
  Proc server({GRANLAB_SERVER_BIN, "serve", "--listen", sock, "--db", dir.file("pool.db"), "--workers", "1",
               "--port-file", dir.file("port")},
              dir.file("server.log"));
  for (int i = 0; i < 300 && !std::filesystem::exists(dir.file("port")); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(std::filesystem::exists(dir.file("port"))) << server.log();
  auto user = v1::Granlab::NewStub(grpc::CreateChannel(sock, grpc::InsecureChannelCredentials()));
  v1::SubmitSweepResponse resp;
  ASSERT_TRUE(user->SubmitSweep(LiveServer::ctx().get(), tiny_sweep("unix pool", 1, 1), &resp).ok());
  v1::Sweep sw;
  for (int i = 0; i < 600; ++i) {
    v1::GetSweepRequest q;
    q.set_sweep_id(resp.sweep_id());
    ASSERT_TRUE(user->GetSweep(LiveServer::ctx().get(), q, &sw).ok());
    if (sw.done() == 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(sw.done(), 1) << server.log();
}

}  // namespace
}  // namespace granlab::server::testing