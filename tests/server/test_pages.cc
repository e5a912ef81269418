// Listings come in pages (issue: GetRows, GetTable, ListJobs and ListSweeps
// were built whole in memory, so one export of a long job could take the
// server's memory): keyset pages of bounded rows and bytes, followed to the
// end by the CLI and the Python client.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <string>

#include "server/queue.h"
#include "fault_util.h"
#include "server_process.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;

constexpr int kStates = 20000;

// A store with two jobs: job 1 of kStates / 10 states, job 2 of kStates
// (~650 bytes of JSON each), each with 3 cycles.
void make_jobs(const std::string& path) {
  auto store = open_store(path);
  // 22,000 synchronous reports take longer than the default 30 s lease on a
  // loaded machine; this test is about paging, not leases.
  QueueOptions qo;
  qo.lease_seconds = 3600;
  Queue q(*store, qo);
  for (int seed = 1; seed <= 2; ++seed) {
    auto j = nlohmann::json::parse(tiny_scene());
    j["seed"] = seed;
    auto sc = Scene::from_json(j);
    NewJob nj;
    nj.scene_json = sc->canonical();
    nj.scene_hash = sc->hash();
    nj.seed = seed;
    const std::int64_t owner = store->tokens().local_admin()->user_id;
    ASSERT_TRUE(store->sweeps().submit_sweep(owner, "long", "{}", granlab::kGitDescribe, {nj}).ok());
    auto g = q.lease("h", "w" + std::to_string(seed), "local", granlab::kGitDescribe);
    ASSERT_TRUE(g.ok() && g->has_job);
    const int n = seed == 1 ? kStates / 10 : kStates;
    for (int i = 0; i < n; ++i)
      ASSERT_TRUE(q.report(g->job_id, g->lease_id, ReportKind::kState, i, state_json(i, 1 + i / 7000)).ok()) << i;
    for (int c = 1; c <= 3; ++c) ASSERT_TRUE(q.report(g->job_id, g->lease_id, ReportKind::kCycle, c, cycle_json(c)).ok());
  }
}

// Every state row of the job through GetRows pages of the server's size; the
// indices in order, each once. Returns the number of pages.
int page_through_states(v1::Granlab::Stub& stub, std::int64_t job, int states) {
  v1::GetRowsRequest req;
  req.set_job_id(job);
  req.set_kind("state");
  req.set_index(-1);
  std::int64_t next = 0;
  int pages = 0;
  for (;;) {
    v1::GetRowsResponse resp;
    const grpc::Status s = stub.GetRows(LiveServer::ctx("", 60).get(), req, &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
    if (!s.ok()) return pages;
    ++pages;
    for (const auto& r : resp.rows()) EXPECT_EQ(r.index(), next++);
    if (resp.next_page_token().empty()) break;
    req.set_page_token(resp.next_page_token());
  }
  EXPECT_EQ(next, states);
  return pages;
}

// The server's memory for an export does not grow with the job: after a job
// of 2,000 states has set the high-water mark of one page, exporting one of
// 20,000 states (10x the rows) leaves the peak RSS where it was, within a
// fraction of one page. Built whole, the response grew with the job.
TEST(Pages, AJobOf20000StatesIsExportedWithAFlatServerMemoryProfile) {
  TempDir dir;
  make_jobs(dir.file("long.db"));
  ServerProcess server(dir, 0, "", "long.db");
  ASSERT_GT(server.port(), 0) << server.log();
  auto stub = v1::Granlab::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(server.port()), grpc::InsecureChannelCredentials()));
  const long start = peak_rss_kb(server.pid());
  page_through_states(*stub, 1, kStates / 10);
  page_through_states(*stub, 1, kStates / 10);
  const long after_small = peak_rss_kb(server.pid());
  const int pages = page_through_states(*stub, 2, kStates);
  const long after_large = peak_rss_kb(server.pid());
  const long json_kb =
      std::atol(sql_one(server.db(), "SELECT SUM(length(json)) / 1024 FROM states WHERE job_id = 2").c_str());
  EXPECT_GE(pages, kStates / 1000);  // at most 1000 rows a page
  // A whole response holds the job's JSON at least once (json_kb); pages of
  // 1000 rows hold a twentieth of it (the +2-3 MB measured are the store's
  // page cache filling up to its bound). Not under ASan, whose quarantine
  // keeps freed memory resident.
  if (!kUnderAsan) {
    EXPECT_LT(after_large - after_small, json_kb / 2) << "kB: the peak grew with the job";
  }
  std::printf("[pages] server peak RSS %ld kB; after 2,000 states %ld kB; after %d states (%ld kB of JSON, %d pages) "
              "%ld kB (+%ld)\n",
              start, after_small, kStates, json_kb, pages, after_large, after_large - after_small);

  // The CLI follows the pages: every state in the table, once.
  const CliResult cli = run_cli(dir, server.port(), "table states --job 2 --format csv");
  ASSERT_EQ(cli.code, 0) << cli.err;
  EXPECT_EQ(std::count(cli.out.begin(), cli.out.end(), '\n'), kStates + 1);  // with the header
}

TEST(Pages, PageSizesAndTokensAreCheckedAndListingsFollowEveryPage) {
  ServerOptions opt;
  opt.page_rows = 2;
  LiveServer srv(opt);
  for (int i = 0; i < 5; ++i) {
    v1::SubmitSweepRequest req;
    req.mutable_spec()->set_name("s" + std::to_string(i));
    req.mutable_spec()->set_first_seed(i + 1);
    req.mutable_spec()->set_cycles(1);
    req.mutable_spec()->set_base_scene_json(tiny_scene());
    v1::SubmitSweepResponse resp;
    ASSERT_TRUE(srv.user().SubmitSweep(LiveServer::ctx().get(), req, &resp).ok());
  }
  v1::ListSweepsRequest q;
  std::vector<std::int64_t> ids;
  int pages = 0;
  for (;;) {
    v1::ListSweepsResponse r;
    ASSERT_TRUE(srv.user().ListSweeps(LiveServer::ctx().get(), q, &r).ok());
    ++pages;
    EXPECT_LE(r.sweeps_size(), 2);
    for (const auto& s : r.sweeps()) ids.push_back(s.id());
    if (r.next_page_token().empty()) break;
    q.set_page_token(r.next_page_token());
  }
  EXPECT_EQ(ids, (std::vector<std::int64_t>{1, 2, 3, 4, 5}));
  EXPECT_EQ(pages, 3);
  // A larger page_size than the server's is capped; a bad token or size is refused by name.
  v1::ListJobsRequest jq;
  jq.set_page_size(1000);
  v1::ListJobsResponse jr;
  ASSERT_TRUE(srv.user().ListJobs(LiveServer::ctx().get(), jq, &jr).ok());
  EXPECT_EQ(jr.jobs_size(), 2);
  EXPECT_EQ(jr.next_page_token(), "2");
  for (const char* bad : {"x", "2.", "9999999999999999999999", "1;DROP"}) {
    jq.set_page_token(bad);
    const grpc::Status s = srv.user().ListJobs(LiveServer::ctx().get(), jq, &jr);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(s.error_message().find("page_token"), std::string::npos) << s.error_message();
  }
  jq.set_page_token("");
  jq.set_page_size(-1);
  EXPECT_EQ(srv.user().ListJobs(LiveServer::ctx().get(), jq, &jr).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

}  // namespace
}  // namespace granlab::server
