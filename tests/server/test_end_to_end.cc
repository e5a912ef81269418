// End to end: the granlab-server executable with a local pool of two real
// granlab-worker processes on a temporary database. A tiny sweep goes in over
// gRPC; the stored rows must equal a standalone `granlab-worker run` of the
// same scene JSON, field for field (wall times aside: they are the only
// non-deterministic output). Skipped when the worker has no `serve` command.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "server_process.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using nlohmann::json;
using testing::LiveServer;
using testing::ServerProcess;
using testing::slurp;

// Drops the wall-time fields, recursively.
json without_wall(json j) {
  if (j.is_object()) {
    j.erase("wall_s");
    for (auto& [k, v] : j.items()) v = without_wall(v);
  }
  return j;
}

// Every stored state and cycle row of the job equals the standalone run's.
void expect_rows_match_standalone(Store& store, const v1::Job& job, const testing::TempDir& dir) {
  const std::string scene_file = dir.file("scene-" + std::to_string(job.id()) + ".json");
  std::ofstream(scene_file) << job.scene_json();
  const std::string out = dir.file("run-" + std::to_string(job.id()) + ".jsonl");
  const std::string cmd = std::string(GRANLAB_WORKER_BIN) + " run --json " + scene_file + " >" + out + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::vector<json> ref_states, ref_cycles;
  std::ifstream in(out);
  for (std::string line; std::getline(in, line);) {
    json j = json::parse(line);
    if (j["type"] == "state") ref_states.push_back(without_wall(j));
    if (j["type"] == "cycle") ref_cycles.push_back(without_wall(j));
  }
  auto states =
      store.tables().query("SELECT json FROM states WHERE job_id = " + std::to_string(job.id()) + " ORDER BY idx");
  ASSERT_TRUE(states.ok());
  ASSERT_EQ(states->rows.size(), ref_states.size()) << "job " << job.id();
  for (size_t i = 0; i < ref_states.size(); ++i)
    EXPECT_EQ(without_wall(json::parse(states->rows[i][0])), ref_states[i]) << "job " << job.id() << " state " << i;
  auto cycles =
      store.tables().query("SELECT json FROM cycles WHERE job_id = " + std::to_string(job.id()) + " ORDER BY cycle");
  ASSERT_TRUE(cycles.ok());
  ASSERT_EQ(cycles->rows.size(), ref_cycles.size());
  for (size_t i = 0; i < ref_cycles.size(); ++i)
    EXPECT_EQ(without_wall(json::parse(cycles->rows[i][0])), ref_cycles[i]) << "job " << job.id() << " cycle " << i;
  EXPECT_EQ(job.states_done(), static_cast<std::int64_t>(ref_states.size()));
}

// Waits (Watch) until the sweep has no queued or running job; returns the last event.
v1::WatchEvent watch_to_end(v1::Granlab::Stub& user, std::int64_t sweep_id) {
  v1::WatchRequest wr;
  wr.set_sweep_id(sweep_id);
  auto ctx = LiveServer::ctx("", 120);
  auto reader = user.Watch(ctx.get(), wr);
  v1::WatchEvent ev, last;
  while (reader->Read(&ev)) last = ev;
  EXPECT_TRUE(reader->Finish().ok());
  EXPECT_TRUE(last.finished());
  return last;
}

TEST(EndToEnd, LocalPoolRunsASweepAndItsRowsMatchAStandaloneRun) {
  testing::TempDir dir;
  ServerProcess server(dir, 2);
  ASSERT_GT(server.port(), 0) << "server did not start:\n" << server.log();
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(server.port()), grpc::InsecureChannelCredentials());
  auto user = v1::Granlab::NewStub(channel);

  v1::SubmitSweepRequest req;
  auto* spec = req.mutable_spec();
  spec->set_name("e2e");
  spec->set_seeds(2);
  spec->set_base_scene_json(testing::tiny_scene());
  v1::SubmitSweepResponse resp;
  grpc::Status s = user->SubmitSweep(LiveServer::ctx().get(), req, &resp);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(resp.jobs(), 2);

  const v1::WatchEvent last = watch_to_end(*user, resp.sweep_id());
  EXPECT_EQ(last.sweep().done(), 2) << server.log();

  v1::ListJobsRequest lj;
  lj.set_sweep_id(resp.sweep_id());
  v1::ListJobsResponse jobs;
  ASSERT_TRUE(user->ListJobs(LiveServer::ctx().get(), lj, &jobs).ok());
  ASSERT_EQ(jobs.jobs_size(), 2);

  // The server has the database open; a second connection reads it (WAL).
  auto store = testing::open_store(dir.file("e2e.db"));
  ASSERT_TRUE(store);
  for (const v1::Job& job : jobs.jobs()) {
    ASSERT_EQ(job.status(), v1::DONE) << job.error();
    expect_rows_match_standalone(*store, job, dir);
  }
  // The states table shows the rows' anisotropies: the view's column is the
  // row's own number, for every loaded state that has force-carrying contacts.
  auto aniso = store->tables().query(
      "SELECT COUNT(*), SUM(t.a_n = json_extract(s.json, '$.a_n')), SUM(t.q_over_p_sff IS NOT NULL) "
      "FROM v_state_table t JOIN states s ON s.job_id = t.job_id AND s.idx = t.idx WHERE t.sigma_yy_mpa > 0");
  ASSERT_TRUE(aniso.ok()) << aniso.status().ToString();
  EXPECT_NE(aniso->rows[0][0], "0");
  EXPECT_EQ(aniso->rows[0][1], aniso->rows[0][0]);
  EXPECT_EQ(aniso->rows[0][2], aniso->rows[0][0]);

  // The same sweep again: every job is known, nothing is queued.
  v1::SubmitSweepResponse again;
  ASSERT_TRUE(user->SubmitSweep(LiveServer::ctx().get(), req, &again).ok());
  EXPECT_EQ(again.jobs(), 2);
  EXPECT_EQ(again.known(), again.jobs());

  // SIGTERM: the pool stops, the server exits 0, the pool's token is gone.
  const int status = server.stop();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << server.log();
  auto tokens = store->tables().query("SELECT COUNT(*) FROM tokens");
  EXPECT_EQ(tokens->rows[0][0], "0");
  const std::string log = server.log();
  EXPECT_EQ(log.find("glt_"), std::string::npos) << "a token reached the log";
}

// A server stopped mid-job (SIGTERM: the pool's worker finishes its state,
// checkpoints, releases the job and exits) and started again
// resumes the job from its checkpoint, and the rows are still exactly those
// of an uninterrupted run.
TEST(EndToEnd, RestartMidJobResumesFromTheCheckpointWithIdenticalRows) {
  testing::TempDir dir;
  v1::SubmitSweepRequest req;
  auto* spec = req.mutable_spec();
  spec->set_name("restart");
  spec->set_seeds(1);
  spec->set_cycles(5);  // stopped in cycle 2: three more cycles of margin on a fast machine
  spec->set_base_scene_json(testing::tiny_scene());
  std::int64_t sweep_id = 0, job_id = 0;
  {
    ServerProcess server(dir, 1, "-a");
    ASSERT_GT(server.port(), 0) << server.log();
    auto user = v1::Granlab::NewStub(
        grpc::CreateChannel("127.0.0.1:" + std::to_string(server.port()), grpc::InsecureChannelCredentials()));
    v1::SubmitSweepResponse resp;
    ASSERT_TRUE(user->SubmitSweep(LiveServer::ctx().get(), req, &resp).ok());
    sweep_id = resp.sweep_id();
    // Wait until the job is well into its second cycle (a checkpoint exists).
    v1::ListJobsRequest lj;
    lj.set_sweep_id(sweep_id);
    v1::ListJobsResponse jobs;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    for (;;) {
      ASSERT_TRUE(user->ListJobs(LiveServer::ctx().get(), lj, &jobs).ok());
      ASSERT_EQ(jobs.jobs_size(), 1);
      if (jobs.jobs(0).cycle() >= 2 && jobs.jobs(0).states_done() >= 13) break;
      ASSERT_NE(jobs.jobs(0).status(), v1::DONE) << "the job finished before the test could interrupt it";
      ASSERT_LT(std::chrono::steady_clock::now(), deadline) << server.log();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    job_id = jobs.jobs(0).id();
    const int status = server.stop();
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << server.log();
    // The pool's worker hands the job back itself (Release) after its checkpoint.
    EXPECT_NE(server.log().find("job " + std::to_string(job_id) + " released by its worker"), std::string::npos)
        << server.log();
  }
  {
    auto store = testing::open_store(dir.file("e2e.db"));
    auto st = store->tables().query("SELECT status, attempts FROM jobs WHERE id = " + std::to_string(job_id));
    ASSERT_TRUE(st.ok());
    EXPECT_EQ(st->rows[0][0], "queued");
    EXPECT_EQ(st->rows[0][1], "0");  // a clean stop is not a failed attempt
    auto ck = store->tables().checkpoint_of(job_id);
    ASSERT_TRUE(ck.ok() && *ck) << "no checkpoint was stored";
    EXPECT_GE((*ck)->first, 13);
  }
  ServerProcess server(dir, 1, "-b");
  ASSERT_GT(server.port(), 0) << server.log();
  auto user = v1::Granlab::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(server.port()), grpc::InsecureChannelCredentials()));
  const v1::WatchEvent last = watch_to_end(*user, sweep_id);
  EXPECT_EQ(last.sweep().done(), 1) << server.log();
  EXPECT_NE(server.log().find("resuming at state"), std::string::npos) << server.log();
  v1::GetJobRequest gj;
  gj.set_job_id(job_id);
  v1::Job job;
  ASSERT_TRUE(user->GetJob(LiveServer::ctx().get(), gj, &job).ok());
  ASSERT_EQ(job.status(), v1::DONE) << job.error();
  auto store = testing::open_store(dir.file("e2e.db"));
  expect_rows_match_standalone(*store, job, dir);
  EXPECT_EQ(server.stop(), 0);
}

}  // namespace
}  // namespace granlab::server
