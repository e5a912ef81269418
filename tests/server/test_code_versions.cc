// A job's rows all come from one physics version: a worker says its version
// when it asks for work and is leased only jobs queued for that version; one
// of another version hears why there is no work for it and polls slowly.
// (Physics-equal builds sharing jobs, and stores from before physics
// versions: test_physics_versions.cc.)
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <string>

#include "dem/scene.h"
#include "server_process.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

using testing::LiveServer;
using testing::worker_lease;

// Queues `n` jobs of the tiny scene (seeds first_seed...) stamped `version`.
void queue_jobs(LiveServer& srv, const std::string& version, int n, int first_seed) {
  std::vector<NewJob> jobs;
  for (int i = 0; i < n; ++i) {
    auto j = nlohmann::json::parse(testing::tiny_scene());
    j["seed"] = first_seed + i;
    auto sc = Scene::from_json(j);
    ASSERT_TRUE(sc.ok());
    NewJob nj;
    nj.scene_json = sc->canonical();
    nj.scene_hash = sc->hash();
    nj.seed = first_seed + i;
    jobs.push_back(nj);
  }
  Store& store = srv.store();
  ASSERT_TRUE(store.sweeps().submit_sweep(store.tokens().local_admin()->user_id, version, "{}", version, jobs).ok());
}

TEST(CodeVersions, AWorkerIsLeasedOnlyJobsOfItsOwnBuild) {
  LiveServer srv;
  queue_jobs(srv, "build-a", 2, 1);
  queue_jobs(srv, "build-c", 1, 10);
  v1::LeaseResponse lease;
  const grpc::Status unnamed = srv.worker().Lease(LiveServer::ctx().get(), v1::LeaseRequest{}, &lease);
  EXPECT_EQ(unnamed.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(unnamed.error_message().find("physics_version: empty"), std::string::npos) << unnamed.error_message();

  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), worker_lease("build-b"), &lease).ok());
  EXPECT_FALSE(lease.has_job());
  EXPECT_EQ(lease.no_work(),
            "no work for physics version build-b: the 3 queued job(s) are of physics version(s) build-a (2), build-c "
            "(1); run a worker built from sources and flags of that version (granlab-worker --version)");

  for (int i = 0; i < 2; ++i) {
    v1::LeaseResponse a;
    ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), worker_lease("build-a"), &a).ok());
    ASSERT_TRUE(a.has_job());
    EXPECT_EQ(srv.store().sweeps().get_job(a.job_id()).value()->physics_version, "build-a");
    EXPECT_EQ(srv.store().sweeps().get_job(a.job_id()).value()->worker_build, granlab::kGitDescribe);
  }
  v1::LeaseResponse none;
  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), worker_lease("build-a"), &none).ok());
  EXPECT_FALSE(none.has_job());
  EXPECT_EQ(none.no_work(),
            "no work for physics version build-a: the 1 queued job(s) are of physics version(s) build-c (1); run a "
            "worker built from sources and flags of that version (granlab-worker --version)");
  v1::LeaseResponse c;
  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), worker_lease("build-c"), &c).ok());
  ASSERT_TRUE(c.has_job());
  // An empty queue: no job and nothing to explain.
  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), worker_lease("build-c"), &none).ok());
  EXPECT_FALSE(none.has_job());
  EXPECT_EQ(none.no_work(), "");
}

// The real worker against a server whose jobs are of another build: it says
// so once, leases nothing and exits when idle; the job stays queued.
TEST(CodeVersions, AWorkerOfAnotherBuildSaysWhyItHasNoWork) {
  LiveServer srv;
  queue_jobs(srv, "an-older-build", 1, 1);
  testing::TempDir dir;
  const std::string log = dir.file("w.log");
  const std::string cmd = std::string(GRANLAB_WORKER_BIN) + " serve --server 127.0.0.1:" + std::to_string(srv.port()) +
                          " --max-idle-s 2 2> " + log;
  const int rc = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << testing::slurp(log);
  const std::string out = testing::slurp(log);
  const std::string said = std::string("no work for physics version ") + granlab::kPhysicsVersion +
                           ": the 1 queued job(s) are of physics version(s) an-older-build (1); run a worker built "
                           "from sources and flags of that version (granlab-worker --version)";
  EXPECT_NE(out.find(said), std::string::npos) << out;
  EXPECT_EQ(out.find(said), out.rfind(said)) << "said more than once: " << out;
  auto jobs = srv.store().sweeps().get_job(1);
  ASSERT_TRUE(jobs.ok() && *jobs);
  EXPECT_EQ((*jobs)->status, JobState::kQueued);
}

}  // namespace
}  // namespace granlab::server
