// The gRPC services over a real in-process server on 127.0.0.1:0: request
// validation, authentication and ownership, the worker protocol, Watch and
// the tables. No mocks: the stubs talk to the server over loopback TCP.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "dem/protocol.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

using testing::LiveServer;
namespace v1 = granlab::v1;
using nlohmann::json;

v1::SweepSpec tiny_spec(int seeds = 2) {
  v1::SweepSpec s;
  s.set_name("tiny");
  s.set_seeds(seeds);
  s.set_base_scene_json(testing::tiny_scene());
  return s;
}

grpc::Status submit(LiveServer& srv, const v1::SweepSpec& spec, v1::SubmitSweepResponse* out,
                    const std::string& token = "") {
  v1::SubmitSweepRequest req;
  *req.mutable_spec() = spec;
  return srv.user().SubmitSweep(LiveServer::ctx(token).get(), req, out);
}

// Submits and expects INVALID_ARGUMENT whose message contains `field`.
void expect_invalid(LiveServer& srv, const v1::SweepSpec& spec, const std::string& field) {
  v1::SubmitSweepResponse resp;
  grpc::Status s = submit(srv, spec, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << field << ": " << s.error_message();
  EXPECT_NE(s.error_message().find(field), std::string::npos) << "message does not name " << field << ": "
                                                             << s.error_message();
}

// ------------------------------------------------------------- validation

// A bad spec: tiny_spec(seeds) with edit applied, and what the error must name.
struct BadSpec {
  int seeds;
  void (*edit)(v1::SweepSpec&);
  const char* field;
};

const BadSpec kBadSpecs[] = {
    {2, [](v1::SweepSpec& s) { s.add_mu(0.5), s.add_mu(std::nan("")); }, "spec.mu[1] = nan"},
    {2, [](v1::SweepSpec& s) { s.add_mu(0.1), s.add_mu(0.2), s.add_mu(-1); }, "spec.mu[2] = -1: scene field 'mu'"},
    {2, [](v1::SweepSpec& s) { s.add_mu(std::numeric_limits<double>::infinity()); }, "spec.mu[0] = inf"},
    {2, [](v1::SweepSpec& s) { s.set_seeds(-3); }, "spec.seeds = -3"},
    {2, [](v1::SweepSpec& s) { s.set_first_seed(-1); }, "spec.first_seed = -1"},
    {2, [](v1::SweepSpec& s) { s.set_seeds(1001); }, "spec.seeds = 1001"},
    {2, [](v1::SweepSpec& s) { s.add_polydispersity(0.3), s.add_polydispersity(0.8); },
     "spec.polydispersity[1] = 0.8: scene field 'polydispersity'"},
    {2, [](v1::SweepSpec& s) { s.add_angularity(0.2), s.add_angularity(0.2); }, "spec.angularity[1] = 0.2: duplicate"},
    // 20 x 1000 = 20,000 jobs > 10,000
    {1000, [](v1::SweepSpec& s) { for (int i = 0; i < 20; ++i) s.add_mu(0.01 * i); }, "--max-jobs-per-sweep"},
    {2, [](v1::SweepSpec& s) { s.set_name(std::string(201, 'n')); }, "spec.name"},
    {2, [](v1::SweepSpec& s) { s.set_base_scene_json("{\"comment\":\"" + std::string(70000, 'x') + "\"}"); },
     "spec.base_scene_json = (70014 bytes)"},
    {2, [](v1::SweepSpec& s) { s.set_base_scene_json(R"({"width_rmax": 8, "frobnicate": 1})"); },
     "unknown scene field 'frobnicate'"},
    {2, [](v1::SweepSpec& s) { s.set_base_scene_json(R"({"width_rmax": 8,)"); }, "spec.base_scene_json"},
    {2, [](v1::SweepSpec& s) { s.set_base_scene_json("[1,2]"); }, "spec.base_scene_json"},
    {2, [](v1::SweepSpec& s) { s.set_cycles(20000); }, "spec.cycles = 20000"},
    {2, [](v1::SweepSpec& s) { s.set_cycles(3), s.set_until_stationary(true); },
     "spec.cycles = 3: must be 0 with until_stationary"},
    // Valid values, invalid combination: angularity 0.9 needs a wider box.
    {1,
     [](v1::SweepSpec& s) {
       s.set_base_scene_json(R"({"width_rmax":4,"height_rmax":28,"piston_rmax":4})");
       s.add_angularity(0.9);
     },
     "spec.angularity[0] = 0.9: scene field 'width_rmax'"},
};

TEST(Rpc, SubmitValidatesEveryClassOfBadInputAndStoresNothing) {
  LiveServer srv;
  for (const BadSpec& b : kBadSpecs) {
    auto s = tiny_spec(b.seeds);
    b.edit(s);
    expect_invalid(srv, s, b.field);
  }
  {
    v1::SubmitSweepRequest req;  // no spec at all
    v1::SubmitSweepResponse resp;
    grpc::Status st = srv.user().SubmitSweep(LiveServer::ctx().get(), req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(st.error_message(), "spec: missing");
  }
  auto n = srv.store().tables().query("SELECT (SELECT COUNT(*) FROM sweeps) + (SELECT COUNT(*) FROM jobs)");
  EXPECT_EQ(n->rows[0][0], "0") << "a rejected sweep left rows behind";
}

TEST(Rpc, OtherRequestsAreValidatedToo) {
  LiveServer srv;
  v1::CancelResponse cr;
  v1::CancelRequest both;
  both.set_sweep_id(1);
  both.set_job_id(1);
  EXPECT_EQ(srv.user().Cancel(LiveServer::ctx().get(), both, &cr).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  v1::Table t;
  v1::GetTableRequest tr;
  tr.set_table("nonsense");
  tr.set_sweep_id(1);
  auto s = srv.user().GetTable(LiveServer::ctx().get(), tr, &t);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("table = 'nonsense'"), std::string::npos);
  v1::Sweep sw;
  v1::GetSweepRequest gr;
  EXPECT_EQ(srv.user().GetSweep(LiveServer::ctx().get(), gr, &sw).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  gr.set_sweep_id(42);
  EXPECT_EQ(srv.user().GetSweep(LiveServer::ctx().get(), gr, &sw).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::ListJobsRequest lr;
  lr.set_status(static_cast<v1::JobStatus>(17));
  v1::ListJobsResponse ljr;
  EXPECT_EQ(srv.user().ListJobs(LiveServer::ctx().get(), lr, &ljr).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  v1::ReportRequest rr;
  rr.set_job_id(1);
  rr.set_kind(v1::ReportRequest::KIND_UNSPECIFIED);
  v1::ReportResponse rresp;
  s = srv.worker().Report(LiveServer::ctx().get(), rr, &rresp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("kind"), std::string::npos);
}

// ----------------------------------------------------------------- auth

struct AuthFixture {
  LiveServer srv{[] {
    ServerOptions o;
    o.auth = AuthMode::kRequired;
    return o;
  }()};
  std::string alice = *srv.store().tokens().create_token("alice", Role::kUser);
  std::string bob = *srv.store().tokens().create_token("bob", Role::kUser);
  std::string admin = *srv.store().tokens().create_token("root", Role::kAdmin);
  std::string worker = *srv.store().tokens().create_token("node1", Role::kWorker);
};

TEST(Rpc, RequiredAuthRejectsMissingAndWrongTokens) {
  AuthFixture f;
  v1::SubmitSweepResponse resp;
  grpc::Status s = submit(f.srv, tiny_spec(), &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_NE(s.error_message().find("requires a token"), std::string::npos);
  s = submit(f.srv, tiny_spec(), &resp, f.alice + "tampered");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  auto ctx = LiveServer::ctx();
  ctx->AddMetadata("authorization", "Basic dXNlcjpwYXNz");
  v1::ListSweepsResponse ls;
  EXPECT_EQ(f.srv.user().ListSweeps(ctx.get(), {}, &ls).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  v1::LeaseResponse lease;
  EXPECT_EQ(f.srv.worker().Lease(LiveServer::ctx().get(), testing::worker_lease(), &lease).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(submit(f.srv, tiny_spec(), &resp, f.alice).ok());
}

TEST(Rpc, UsersSeeOnlyTheirOwnSweepsAndAdminsSeeAll) {
  AuthFixture f;
  v1::SubmitSweepResponse mine;
  ASSERT_TRUE(submit(f.srv, tiny_spec(), &mine, f.alice).ok());
  const auto deny = grpc::StatusCode::PERMISSION_DENIED;

  v1::GetSweepRequest gs;
  gs.set_sweep_id(mine.sweep_id());
  v1::Sweep sw;
  EXPECT_EQ(f.srv.user().GetSweep(LiveServer::ctx(f.bob).get(), gs, &sw).error_code(), deny);
  ASSERT_TRUE(f.srv.user().GetSweep(LiveServer::ctx(f.alice).get(), gs, &sw).ok());
  EXPECT_EQ(sw.owner(), "alice");
  EXPECT_EQ(sw.spec().seeds(), 2);
  EXPECT_TRUE(f.srv.user().GetSweep(LiveServer::ctx(f.admin).get(), gs, &sw).ok());

  v1::CancelRequest c;
  c.set_sweep_id(mine.sweep_id());
  v1::CancelResponse cr;
  EXPECT_EQ(f.srv.user().Cancel(LiveServer::ctx(f.bob).get(), c, &cr).error_code(), deny);
  v1::WatchRequest w;
  w.set_sweep_id(mine.sweep_id());
  {
    auto ctx = LiveServer::ctx(f.bob);
    auto reader = f.srv.user().Watch(ctx.get(), w);
    v1::WatchEvent ev;
    EXPECT_FALSE(reader->Read(&ev));
    EXPECT_EQ(reader->Finish().error_code(), deny);
  }
  v1::GetTableRequest t;
  t.set_table("states");
  t.set_sweep_id(mine.sweep_id());
  v1::Table table;
  EXPECT_EQ(f.srv.user().GetTable(LiveServer::ctx(f.bob).get(), t, &table).error_code(), deny);
  v1::ListJobsRequest lj;
  v1::ListJobsResponse jobs;
  ASSERT_TRUE(f.srv.user().ListJobs(LiveServer::ctx(f.alice).get(), lj, &jobs).ok());
  ASSERT_EQ(jobs.jobs_size(), 2);
  v1::GetJobRequest gj;
  gj.set_job_id(jobs.jobs(0).id());
  v1::Job job;
  EXPECT_EQ(f.srv.user().GetJob(LiveServer::ctx(f.bob).get(), gj, &job).error_code(), deny);
  v1::CancelRequest cj;
  cj.set_job_id(jobs.jobs(0).id());
  EXPECT_EQ(f.srv.user().Cancel(LiveServer::ctx(f.bob).get(), cj, &cr).error_code(), deny);
  ASSERT_TRUE(f.srv.user().ListJobs(LiveServer::ctx(f.bob).get(), lj, &jobs).ok());
  EXPECT_EQ(jobs.jobs_size(), 0);  // bob's own jobs: none

  v1::ListSweepsRequest all;
  all.set_all_users(true);
  v1::ListSweepsResponse ls;
  EXPECT_EQ(f.srv.user().ListSweeps(LiveServer::ctx(f.bob).get(), all, &ls).error_code(), deny);
  ASSERT_TRUE(f.srv.user().ListSweeps(LiveServer::ctx(f.admin).get(), all, &ls).ok());
  EXPECT_EQ(ls.sweeps_size(), 1);
  ASSERT_TRUE(f.srv.user().ListSweeps(LiveServer::ctx(f.bob).get(), {}, &ls).ok());
  EXPECT_EQ(ls.sweeps_size(), 0);

  // The owner (and an admin) may cancel.
  ASSERT_TRUE(f.srv.user().Cancel(LiveServer::ctx(f.admin).get(), cj, &cr).ok());
  EXPECT_EQ(cr.cancelled(), 1);
  ASSERT_TRUE(f.srv.user().Cancel(LiveServer::ctx(f.alice).get(), c, &cr).ok());
  EXPECT_EQ(cr.cancelled(), 1);
}

TEST(Rpc, WorkerTokensCannotSubmitAndUserTokensCannotLease) {
  AuthFixture f;
  v1::SubmitSweepResponse resp;
  grpc::Status s = submit(f.srv, tiny_spec(), &resp, f.worker);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  v1::LeaseResponse lease;
  s = f.srv.worker().Lease(LiveServer::ctx(f.alice).get(), testing::worker_lease(), &lease);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_TRUE(f.srv.worker().Lease(LiveServer::ctx(f.worker).get(), testing::worker_lease(), &lease).ok());
  EXPECT_FALSE(lease.has_job());
  EXPECT_EQ(lease.lease_seconds(), 30);
}

TEST(Rpc, LoopbackAutoModeTreatsNoTokenAsLocalAdminButChecksGivenTokens) {
  LiveServer srv;
  v1::SubmitSweepResponse resp;
  ASSERT_TRUE(submit(srv, tiny_spec(), &resp).ok());
  v1::Sweep sw;
  v1::GetSweepRequest gs;
  gs.set_sweep_id(resp.sweep_id());
  ASSERT_TRUE(srv.user().GetSweep(LiveServer::ctx().get(), gs, &sw).ok());
  EXPECT_EQ(sw.owner(), "local");
  EXPECT_EQ(submit(srv, tiny_spec(), &resp, "glt_bogus").error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

TEST(Rpc, ServerRefusesANonLoopbackAddressWithoutTls) {
  testing::TempDir dir;
  auto store = testing::open_store(dir.file("x.db"));
  ServerOptions o;
  o.listen = "0.0.0.0:0";
  auto s = Server::start(*store, o);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.status().message().find("without TLS"), std::string::npos);
  // The executable says so and exits 2, before touching the database.
  const std::string db = dir.file("never.db");
  const std::string cmd = std::string(GRANLAB_SERVER_BIN) + " serve --workers 0 --listen 0.0.0.0:0 --db " + db +
                          " 2>" + dir.file("err.txt");
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  EXPECT_FALSE(std::filesystem::exists(db));
}

// With TLS the server may listen beyond loopback; tokens are then required
// on every port, including the plaintext loopback port of the local pool.
TEST(Rpc, TlsOnANonLoopbackAddressRequiresTokens) {
  testing::TempDir dir;
  const std::string cert = dir.file("cert.pem"), key = dir.file("key.pem");
  const std::string gen = "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost -addext "
                          "subjectAltName=IP:127.0.0.1,DNS:localhost -keyout " + key + " -out " + cert +
                          " >/dev/null 2>&1";
  if (std::system(gen.c_str()) != 0) GTEST_SKIP() << "openssl CLI not available to make a test certificate";
  ServerOptions o;
  o.listen = "0.0.0.0:0";
  o.tls_cert_file = cert;
  o.tls_key_file = key;
  o.local_plaintext_port = true;
  LiveServer srv(o);
  ASSERT_GT(srv.port(), 0);
  EXPECT_TRUE(srv.server().tokens_required());
  const std::string user_tok = *srv.store().tokens().create_token("carol", Role::kUser);
  const std::string worker_tok = *srv.store().tokens().create_token("pool", Role::kWorker);

  std::ifstream in(cert);
  std::stringstream pem;
  pem << in.rdbuf();
  grpc::SslCredentialsOptions so;
  so.pem_root_certs = pem.str();
  auto tls = grpc::CreateChannel("127.0.0.1:" + std::to_string(srv.port()), grpc::SslCredentials(so));
  auto user = v1::Granlab::NewStub(tls);
  v1::ListSweepsResponse ls;
  grpc::Status s = user->ListSweeps(LiveServer::ctx().get(), {}, &ls);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  s = user->ListSweeps(LiveServer::ctx(user_tok).get(), {}, &ls);
  EXPECT_TRUE(s.ok()) << s.error_message();

  ASSERT_NE(srv.server().local_port(), srv.port());
  auto local = v1::Worker::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(srv.server().local_port()),
                                                       grpc::InsecureChannelCredentials()));
  v1::LeaseResponse lease;
  EXPECT_EQ(local->Lease(LiveServer::ctx().get(), testing::worker_lease(), &lease).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(local->Lease(LiveServer::ctx(worker_tok).get(), testing::worker_lease(), &lease).ok());
  // Plaintext on the TLS port fails.
  auto plain = v1::Granlab::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(srv.port()), grpc::InsecureChannelCredentials()));
  EXPECT_FALSE(plain->ListSweeps(LiveServer::ctx(user_tok, 3).get(), {}, &ls).ok());
}

// ------------------------------------------------- worker protocol + watch

// Plays a worker over the real RPCs: lease, report every state and the
// cycle, checkpoint, complete.
void run_fake_worker(LiveServer& srv, int states, double mu_m) {
  v1::LeaseRequest lr = testing::worker_lease();
  lr.set_worker_host("fake-host");
  v1::LeaseResponse lease;
  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), lr, &lease).ok());
  ASSERT_TRUE(lease.has_job());
  auto sc = json::parse(lease.scene_json());
  EXPECT_EQ(sc["width_rmax"], 8.0);
  v1::ReportResponse rr;
  for (int i = 0; i < states; ++i) {
    ASSERT_TRUE(srv.report(lease, v1::ReportRequest::STATE, i, testing::state_json(i)).ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(25));  // let Watch see intermediate states
    v1::HeartbeatResponse hr;
    ASSERT_TRUE(srv.heartbeat(lease, &hr).ok());
    EXPECT_FALSE(hr.cancelled());
  }
  ASSERT_TRUE(srv.report(lease, v1::ReportRequest::CYCLE, 1, testing::cycle_json(1, mu_m)).ok());
  v1::CheckpointRequest ck;
  ck.set_job_id(lease.job_id());
  ck.set_lease_id(lease.lease_id());
  ck.set_next_index(states);
  auto scene = Scene::from_json(sc);
  ASSERT_TRUE(scene.ok());
  auto proto = Protocol::create(*scene);
  ASSERT_TRUE(proto.ok());
  ck.set_data(proto->checkpoint());  // the server refuses bytes the job could not resume from
  ASSERT_TRUE(srv.worker().UploadCheckpoint(LiveServer::ctx().get(), ck, &rr).ok());
  v1::CompleteRequest done;
  done.set_job_id(lease.job_id());
  done.set_lease_id(lease.lease_id());
  done.set_job_json(testing::job_json(states));
  ASSERT_TRUE(srv.worker().Complete(LiveServer::ctx().get(), done, &rr).ok());
  // A stale lease is refused.
  v1::LeaseResponse stale = lease;
  stale.set_lease_id(lease.lease_id() ^ 1);
  EXPECT_EQ(srv.report(stale, v1::ReportRequest::CYCLE, 1, testing::cycle_json(1, mu_m)).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
}

// A server whose Watch streams poll every 50 ms, so tests see events quickly.
ServerOptions quick_watch() {
  ServerOptions o;
  o.watch_poll_s = 0.05;
  return o;
}

// Watches the sweep of two queued jobs while a fake worker runs both: every
// job first, then events up to the finished sweep.
void expect_watch_to_the_end(LiveServer& srv, std::int64_t sweep_id) {
  v1::WatchRequest wr;
  wr.set_sweep_id(sweep_id);
  auto ctx = LiveServer::ctx("", 60);
  auto reader = srv.user().Watch(ctx.get(), wr);
  v1::WatchEvent ev;
  ASSERT_TRUE(reader->Read(&ev));
  EXPECT_EQ(ev.jobs_size(), 2);  // the first event: every job
  EXPECT_EQ(ev.sweep().queued(), 2);
  EXPECT_FALSE(ev.finished());

  std::thread worker([&] {
    run_fake_worker(srv, 4, 0.30);
    run_fake_worker(srv, 4, 0.34);
  });
  int events = 1;
  bool finished = false;
  while (reader->Read(&ev)) {
    ++events;
    if (ev.finished()) {
      finished = true;
      EXPECT_EQ(ev.sweep().done(), 2);
      EXPECT_EQ(ev.sweep().running() + ev.sweep().queued(), 0);
    }
  }
  worker.join();
  EXPECT_TRUE(reader->Finish().ok());
  EXPECT_TRUE(finished);
  EXPECT_GT(events, 2);
}

// The mohr, bulk and states tables of the finished sweep, the cycles table of job_id.
void expect_tables_summarise_it(LiveServer& srv, std::int64_t sweep_id, std::int64_t job_id) {
  v1::GetTableRequest tr;
  tr.set_table("mohr");
  tr.set_sweep_id(sweep_id);
  v1::Table t;
  ASSERT_TRUE(srv.user().GetTable(LiveServer::ctx().get(), tr, &t).ok());
  ASSERT_EQ(t.rows_size(), 1);  // one parameter point, two seeds
  auto col = [&](const std::string& name) {
    for (int i = 0; i < t.columns_size(); ++i)
      if (t.columns(i) == name) return t.rows(0).cells(i);
    ADD_FAILURE() << "no column " << name;
    return std::string();
  };
  EXPECT_EQ(col("jobs_done"), "2");
  EXPECT_EQ(col("jobs_total"), "2");
  EXPECT_NEAR(std::stod(col("mu_m_mean")), 0.32, 1e-12);
  EXPECT_NEAR(std::stod(col("mu_m_std")), std::sqrt(2) * 0.02, 1e-12);
  EXPECT_EQ(col("k_final_mpa_mean"), "");  // the fake cycles had no bulk fit
  EXPECT_EQ(col("rotation"), "true");
  tr.set_table("bulk");
  ASSERT_TRUE(srv.user().GetTable(LiveServer::ctx().get(), tr, &t).ok());
  EXPECT_EQ(t.columns(6), "k_final_mpa_mean");
  tr.set_table("states");
  ASSERT_TRUE(srv.user().GetTable(LiveServer::ctx().get(), tr, &t).ok());
  EXPECT_EQ(t.rows_size(), 8);
  EXPECT_EQ(t.columns(0), "job_id");
  tr.set_table("cycles");
  tr.set_sweep_id(0);
  tr.set_job_id(job_id);
  ASSERT_TRUE(srv.user().GetTable(LiveServer::ctx().get(), tr, &t).ok());
  ASSERT_EQ(t.rows_size(), 1);
}

TEST(Rpc, WatchFollowsASweepToTheEndAndTablesSummariseIt) {
  LiveServer srv(quick_watch());
  v1::SubmitSweepResponse resp;
  ASSERT_TRUE(submit(srv, tiny_spec(2), &resp).ok());
  EXPECT_EQ(resp.jobs(), 2);
  EXPECT_EQ(resp.known(), 0);

  ASSERT_NO_FATAL_FAILURE(expect_watch_to_the_end(srv, resp.sweep_id()));

  v1::ListJobsRequest lj;
  lj.set_sweep_id(resp.sweep_id());
  lj.set_status(v1::DONE);
  v1::ListJobsResponse jobs;
  ASSERT_TRUE(srv.user().ListJobs(LiveServer::ctx().get(), lj, &jobs).ok());
  ASSERT_EQ(jobs.jobs_size(), 2);
  EXPECT_EQ(jobs.jobs(0).states_done(), 4);
  EXPECT_EQ(jobs.jobs(0).cycle(), 1);
  EXPECT_EQ(jobs.jobs(0).worker_host(), "fake-host");
  EXPECT_EQ(jobs.jobs(0).sweep_id(), resp.sweep_id());
  EXPECT_EQ(jobs.jobs(0).eta_s(), 0);
  EXPECT_FALSE(jobs.jobs(0).code_version().empty());

  ASSERT_NO_FATAL_FAILURE(expect_tables_summarise_it(srv, resp.sweep_id(), jobs.jobs(1).id()));

  // Resubmitting the same sweep computes nothing new.
  v1::SubmitSweepResponse again;
  ASSERT_TRUE(submit(srv, tiny_spec(2), &again).ok());
  EXPECT_EQ(again.known(), again.jobs());
  // A watch of a finished sweep ends at once.
  v1::WatchRequest wr;
  wr.set_sweep_id(again.sweep_id());
  auto ctx2 = LiveServer::ctx();
  auto r2 = srv.user().Watch(ctx2.get(), wr);
  v1::WatchEvent ev;
  ASSERT_TRUE(r2->Read(&ev));
  EXPECT_TRUE(ev.finished());
  EXPECT_EQ(ev.jobs_size(), 2);
  EXPECT_FALSE(r2->Read(&ev));
  EXPECT_TRUE(r2->Finish().ok());
}

TEST(Rpc, AClientCancellingItsWatchEndsTheStreamQuietly) {
  LiveServer srv(quick_watch());
  v1::SubmitSweepResponse resp;
  ASSERT_TRUE(submit(srv, tiny_spec(1), &resp).ok());
  v1::WatchRequest wr;
  wr.set_sweep_id(resp.sweep_id());
  grpc::ClientContext ctx;
  auto reader = srv.user().Watch(&ctx, wr);
  v1::WatchEvent ev;
  ASSERT_TRUE(reader->Read(&ev));
  ctx.TryCancel();
  while (reader->Read(&ev)) {
  }
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::CANCELLED);
}

TEST(Rpc, CancelledRunningJobIsToldSoByItsHeartbeat) {
  LiveServer srv;
  v1::SubmitSweepResponse resp;
  ASSERT_TRUE(submit(srv, tiny_spec(1), &resp).ok());
  v1::LeaseResponse lease;
  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), testing::worker_lease(), &lease).ok());
  ASSERT_TRUE(lease.has_job());
  v1::CancelRequest c;
  c.set_sweep_id(resp.sweep_id());
  v1::CancelResponse cr;
  ASSERT_TRUE(srv.user().Cancel(LiveServer::ctx().get(), c, &cr).ok());
  EXPECT_EQ(cr.cancelled(), 1);
  v1::HeartbeatResponse hr;
  ASSERT_TRUE(srv.heartbeat(lease, &hr).ok());
  EXPECT_TRUE(hr.cancelled());
  v1::Job job;
  ASSERT_TRUE(srv.get_job(lease.job_id(), &job).ok());
  EXPECT_EQ(job.status(), v1::CANCELLED);
  EXPECT_NE(job.error().find("cancelled by local"), std::string::npos);
}

TEST(Rpc, TheReaperRequeuesASilentWorkersJob) {
  ServerOptions o;
  o.queue.lease_seconds = 3;  // short, so the test is quick
  o.queue.reap_interval_s = 0.2;
  LiveServer srv(o);
  v1::SubmitSweepResponse resp;
  ASSERT_TRUE(submit(srv, tiny_spec(1), &resp).ok());
  v1::LeaseResponse lease;
  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), testing::worker_lease(), &lease).ok());
  ASSERT_TRUE(lease.has_job());
  EXPECT_EQ(lease.lease_seconds(), 3);
  // The worker confirms the lease (a lease never confirmed is not counted as
  // an attempt: Store.ALeaseThatExpiresUnconfirmed...) ...
  v1::HeartbeatResponse hr;
  ASSERT_TRUE(srv.heartbeat(lease, &hr).ok());
  // ... and dies without a word.
  v1::LeaseResponse again;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < deadline) {
    ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), testing::worker_lease(), &again).ok());
    if (again.has_job()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  ASSERT_TRUE(again.has_job());
  EXPECT_EQ(again.job_id(), lease.job_id());
  EXPECT_NE(again.lease_id(), lease.lease_id());
  v1::Job job;
  ASSERT_TRUE(srv.get_job(lease.job_id(), &job).ok());
  EXPECT_EQ(job.attempts(), 1);
  EXPECT_EQ(job.status(), v1::RUNNING);
}

TEST(Rpc, HealthServiceAnswers) {
  LiveServer srv;
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(srv.port()), grpc::InsecureChannelCredentials());
  // grpc.health.v1.Health/Check with an empty HealthCheckRequest: the reply
  // is HealthCheckResponse{status: SERVING = 1}, i.e. the bytes 08 01.
  grpc::ByteBuffer resp;
  const grpc::Status status = testing::raw_call(channel, "/grpc.health.v1.Health/Check", "", 5, &resp);
  ASSERT_TRUE(status.ok()) << status.error_message();
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(resp.Dump(&slices).ok());
  std::string bytes;
  for (auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));
}

}  // namespace
}  // namespace granlab::server
