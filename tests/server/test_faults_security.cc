// Security with the real executables (docs/architecture.md, Secure by
// default). The RPC rules themselves (no/wrong token -> UNAUTHENTICATED, other
// users' sweeps ->
// PERMISSION_DENIED, worker tokens cannot submit, user tokens cannot lease,
// no non-loopback listening without TLS) are in test_rpc.cc; this file runs
// them once more against a granlab-server process started with
// `--auth required --log-level trace`, with tokens made by `granlab-server
// token add`, a local pool and a worker of its own, then greps every log
// (server at trace level, pool workers, own worker, CLI) for every token.
#include <gtest/gtest.h>

#include <dirent.h>

#include "fault_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;

std::string token_add(const TempDir& dir, const std::string& db, const std::string& name, const std::string& role) {
  const std::string out = dir.file("token-" + name);
  const std::string cmd = std::string(GRANLAB_SERVER_BIN) + " token add " + name + " " + role + " --db " + db + " >" +
                          out + " 2>>" + dir.file("token-add.log");
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::string t = slurp(out);
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r')) t.pop_back();
  return t;
}

// GRANLAB_TOKEN of the server's pool workers, read from /proc/PID/environ.
std::vector<std::string> pool_tokens(pid_t server) {
  std::vector<std::string> out;
  DIR* d = ::opendir("/proc");
  if (!d) return out;
  while (dirent* e = ::readdir(d)) {
    const int pid = std::atoi(e->d_name);
    if (pid <= 0) continue;
    const std::string stat = slurp("/proc/" + std::to_string(pid) + "/stat");
    const auto rp = stat.rfind(')');
    if (rp == std::string::npos) continue;
    std::istringstream in(stat.substr(rp + 2));
    std::string state;
    int ppid = 0;
    in >> state >> ppid;
    if (ppid != server) continue;
    std::ifstream env("/proc/" + std::to_string(pid) + "/environ", std::ios::binary);
    for (std::string kv; std::getline(env, kv, '\0');)
      if (kv.rfind("GRANLAB_TOKEN=", 0) == 0) out.push_back(kv.substr(14));
  }
  ::closedir(d);
  return out;
}

// No token, a forged one, garbage, a worker's token for a user call, a
// user's for worker calls: each refused.
void expect_bad_credentials_refused(v1::Granlab::Stub& user, v1::Worker::Stub& worker,
                                    const v1::SubmitSweepRequest& req, const std::string& alice,
                                    const std::string& forged, const std::string& worker_tok) {
  const auto ctx = [](const std::string& t) { return LiveServer::ctx(t); };
  v1::SubmitSweepResponse sweep;
  EXPECT_EQ(user.SubmitSweep(ctx("").get(), req, &sweep).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(user.SubmitSweep(ctx(forged).get(), req, &sweep).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(user.SubmitSweep(ctx("not-even-a-token").get(), req, &sweep).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(user.SubmitSweep(ctx(worker_tok).get(), req, &sweep).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  v1::LeaseResponse lease;
  EXPECT_EQ(worker.Lease(ctx(alice).get(), worker_lease(), &lease).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(worker.Lease(ctx("").get(), worker_lease(), &lease).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(worker.Lease(ctx(forged).get(), worker_lease(), &lease).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  // Nor may a user hand back (requeue) a job: Release is a worker call.
  v1::ReleaseRequest rel;
  rel.set_job_id(1);
  rel.set_lease_id(1);
  v1::ReportResponse rr;
  EXPECT_EQ(worker.Release(ctx(alice).get(), rel, &rr).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(worker.Release(ctx("").get(), rel, &rr).error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

// Bob may not read, watch or cancel alice's sweep.
void expect_others_sweep_refused(v1::Granlab::Stub& user, std::int64_t sweep_id, const std::string& bob) {
  const auto ctx = [](const std::string& t) { return LiveServer::ctx(t); };
  v1::GetSweepRequest gs;
  gs.set_sweep_id(sweep_id);
  v1::Sweep sw;
  EXPECT_EQ(user.GetSweep(ctx(bob).get(), gs, &sw).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  v1::CancelRequest c;
  c.set_sweep_id(sweep_id);
  v1::CancelResponse cr;
  EXPECT_EQ(user.Cancel(ctx(bob).get(), c, &cr).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  {
    v1::WatchRequest w;
    w.set_sweep_id(sweep_id);
    auto wctx = ctx(bob);
    auto reader = user.Watch(wctx.get(), w);
    v1::WatchEvent ev;
    EXPECT_FALSE(reader->Read(&ev));
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::PERMISSION_DENIED);
  }
}

// The trace-level server log shows its RPCs; no log holds a token or a
// recognisable part of one. logs[0] is the server's.
void expect_no_token_in_logs(const std::vector<std::pair<std::string, std::string>>& logs,
                             const std::vector<std::string>& secrets) {
  const std::string& slog = logs[0].second;
  EXPECT_NE(slog.find("[trace] rpc from"), std::string::npos) << "no trace lines: was the level applied?";
  EXPECT_NE(slog.find("[debug] rpc from"), std::string::npos) << "no debug lines: was the level applied?";
  EXPECT_NE(slog.find("authorization("), std::string::npos) << "the trace lines should show the header's size";
  for (const auto& [what, log] : logs) {
    EXPECT_FALSE(log.empty()) << what;
    for (const auto& t : secrets) EXPECT_EQ(log.find(t), std::string::npos) << "a token reached the " << what << " log";
    // Not even a recognisable part of one (the first 12 characters after the prefix).
    for (const auto& t : secrets) EXPECT_EQ(log.find(t.substr(4, 12)), std::string::npos) << what;
  }
}

TEST(FaultsSecurity, RealServerRefusesBadCredentialsAndNoTokenReachesAnyLogAtTraceLevel) {
  TempDir dir;
  const std::string db = dir.file("sec.db");
  const std::string alice = token_add(dir, db, "alice", "");
  const std::string bob = token_add(dir, db, "bob", "");
  const std::string admin = token_add(dir, db, "root", "--admin");
  const std::string worker_tok = token_add(dir, db, "node1", "--worker");
  ASSERT_EQ(alice.rfind("glt_", 0), 0u) << alice;
  const std::string forged = alice.substr(0, alice.size() - 4) + "AAAA";
  EXPECT_EQ(slurp(dir.file("token-add.log")).find("glt_"), std::string::npos) << "token add logged a token on stderr";

  ServerProc server(dir, db, 0, {"--auth", "required", "--log-level", "trace"}, "a", 1);
  ASSERT_GT(server.port(), 0) << server.log();
  auto user = user_stub(server.address());
  auto worker = v1::Worker::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  const auto ctx = [](const std::string& t) { return LiveServer::ctx(t); };

  auto req = tiny_sweep("secure", 1, 1);
  expect_bad_credentials_refused(*user, *worker, req, alice, forged, worker_tok);
  v1::SubmitSweepResponse sweep;
  ASSERT_TRUE(user->SubmitSweep(ctx(alice).get(), req, &sweep).ok());

  expect_others_sweep_refused(*user, sweep.sweep_id(), bob);
  v1::GetSweepRequest gs;
  gs.set_sweep_id(sweep.sweep_id());
  v1::Sweep sw;

  // A worker of our own with a worker token, next to the server's pool.
  Proc own = start_worker(dir, server.address(), "own", 0.2, worker_tok);
  // The pool forks its worker from a background thread: wait until it has
  // exec'd with its token in the environment.
  std::vector<std::string> pool = pool_tokens(server.proc().pid());
  for (const auto until = Clock::now() + std::chrono::seconds(10); pool.size() != 1 && Clock::now() < until;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    pool = pool_tokens(server.proc().pid());
  }
  EXPECT_EQ(pool.size(), 1u) << "could not read the pool worker's token";

  // Alice follows her sweep with the CLI (token from the environment).
  Proc watch({GRANLAB_CLI_BIN, "watch", "--plain", "--server", server.address(), std::to_string(sweep.sweep_id())},
             dir.file("watch.log"), {"GRANLAB_TOKEN=" + alice});
  auto st = watch.wait_for(120);
  ASSERT_TRUE(st.has_value()) << watch.log();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << watch.log();
  EXPECT_TRUE(user->GetSweep(ctx(admin).get(), gs, &sw).ok());
  EXPECT_EQ(sw.done(), 1);
  own.stop();
  const int rc = server.proc().stop();
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << server.log();

  std::vector<std::string> secrets = {alice, bob, admin, worker_tok, forged};
  for (const auto& p : pool) secrets.push_back(p);
  const std::vector<std::pair<std::string, std::string>> logs = {
      {"server (trace)", server.log()}, {"own worker", own.log()}, {"watch", watch.log()}};
  expect_no_token_in_logs(logs, secrets);
  std::printf("[faults] security: %zu tokens, %zu logs (server at trace), 0 leaks\n", secrets.size(), logs.size());
}

}  // namespace
}  // namespace granlab::server
