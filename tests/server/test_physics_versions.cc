// Jobs are keyed by their physics version (common/physics_key.cmake), not by
// the build: builds that compute the same numbers share results and leases,
// every build is still recorded, and a store from before physics versions
// keeps its jobs, their rows and the leases of its old workers.
#include <gtest/gtest.h>

#include "server/schema.h"
#include "server/sqlite.h"
#include "store_fixture.h"

namespace granlab::server {
namespace {

using testing::Fixture;
using testing::make_jobs;
using testing::TempDir;

TEST(PhysicsVersions, PhysicsEqualBuildsShareJobsAndEachBuildIsRecorded) {
  Fixture f;
  auto a = f.store->sweeps().submit_sweep(f.owner, "a", "{}", "p-same", make_jobs(2), "build-a");
  ASSERT_TRUE(a.ok());
  // A server of another build (a docs commit) with the same physics.
  auto b = f.store->sweeps().submit_sweep(f.owner, "b", "{}", "p-same", make_jobs(3), "build-b");
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b->known, 2);  // seeds 1 and 2 are the same jobs
  // A core change: the same scenes are new jobs.
  auto c = f.store->sweeps().submit_sweep(f.owner, "c", "{}", "p-other", make_jobs(1), "build-c");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->known, 0);
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs"), "4");
  EXPECT_EQ(f.one("SELECT group_concat(code_version, ' ') FROM (SELECT code_version FROM jobs ORDER BY id)"),
            "build-a build-a build-b build-c");

  // A worker of a third build with the same physics runs the shared jobs and
  // is recorded; the job keeps the build that queued it.
  auto g = f.queue.lease("h", "w1", "local", "p-same", "build-d");
  ASSERT_TRUE(g.ok());
  ASSERT_TRUE(g->has_job);
  auto job = f.store->sweeps().get_job(g->job_id);
  ASSERT_TRUE(job.ok() && *job);
  EXPECT_EQ((*job)->physics_version, "p-same");
  EXPECT_EQ((*job)->code_version, "build-a");
  EXPECT_EQ((*job)->worker_build, "build-d");
  // It never gets the other physics' job.
  for (int i = 0; i < 2; ++i) ASSERT_TRUE(f.queue.lease("h", "w" + std::to_string(i + 2), "local", "p-same").ok());
  auto none = f.queue.lease("h", "w9", "local", "p-same");
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_job);
  EXPECT_NE(none->no_work.find("p-other (1)"), std::string::npos) << none->no_work;
}

// A schema-5 store as the last server before physics versions left it.
void make_schema5_store(const std::string& path) {
  auto db = Db::open(path, false, 5000);
  ASSERT_TRUE(db.ok());
  Db& d = **db;
  ASSERT_TRUE(d.exec("PRAGMA foreign_keys=ON; CREATE TABLE schema_version (version INTEGER NOT NULL PRIMARY KEY,"
                     " description TEXT NOT NULL, applied_at TEXT NOT NULL DEFAULT 'then')").ok());
  for (const Migration& m : migrations()) {
    if (m.version > 5) break;
    ASSERT_TRUE(d.exec(m.sql).ok()) << m.version;
    ASSERT_TRUE(d.exec("INSERT INTO schema_version(version, description) VALUES (" + std::to_string(m.version) +
                       ", 'x')").ok());
  }
  ASSERT_TRUE(d.exec("INSERT INTO sweeps(name, owner_id, spec_json, code_version) VALUES ('old', 1, '{}', '28fdae3');"
                     "INSERT INTO jobs(id, scene_json, scene_hash, seed, code_version, mu, polydispersity, angularity,"
                     " rotation, cycles_planned, until_stationary, states_per_cycle, status, states_done, last_idx)"
                     " VALUES (7, '{}', 'h-done', 1, '28fdae3', 0.3, 0.5, 0, 1, 1, 0, 10, 'done', 1, 0),"
                     "        (8, '{}', 'h-queued', 2, '28fdae3', 0.3, 0.5, 0, 1, 1, 0, 10, 'queued', 0, -1);"
                     "INSERT INTO sweep_jobs(sweep_id, job_id) VALUES (1, 7), (1, 8);"
                     "INSERT INTO states(job_id, idx, cycle, phase, steps, converged, wall_s, json, seq)"
                     " VALUES (7, 0, 1, 'load', 10, 1, 0.5, '{}', 1);"
                     "INSERT INTO cycles(job_id, cycle, mu_m, complete, stationary, json, seq)"
                     " VALUES (7, 1, 0.42, 1, 0, '{}', 2);").ok());
}

TEST(PhysicsVersions, AStoreFromBeforePhysicsVersionsKeepsItsJobsAndOldWorkers) {
  TempDir dir;
  const std::string path = dir.file("old.db");
  make_schema5_store(path);
  auto store = Store::open(path, {.clock = [] { return 1.0e9; }});
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  Store& s = **store;
  EXPECT_EQ(*s.schema_version(), Store::latest_schema_version());
  auto one = [&](const std::string& sql) {
    auto t = s.tables().query(sql);
    EXPECT_TRUE(t.ok()) << sql << ": " << t.status().ToString();
    return t.ok() && !t->rows.empty() ? t->rows[0][0] : std::string("?");
  };
  // The jobs, their ids and rows are kept; an old job's physics version is
  // its build, which is what an old worker (code_version only) asks for.
  EXPECT_EQ(one("SELECT group_concat(id || ':' || physics_version || ':' || code_version, ' ') FROM jobs"),
            "7:28fdae3:28fdae3 8:28fdae3:28fdae3");
  EXPECT_EQ(one("SELECT COUNT(*) FROM v_states WHERE job_id = 7"), "1");
  EXPECT_EQ(one("SELECT mu_m FROM v_job_summary WHERE job_id = 7"), "0.42");
  EXPECT_EQ(one("SELECT COUNT(*) FROM v_cycle_table"), "1");
  // Every row still refers to a job of the rebuilt table.
  EXPECT_EQ(one("SELECT COUNT(*) FROM pragma_foreign_key_check"), "0");
  Queue q{s, QueueOptions{}};
  auto mine = q.lease("h", "w", "local", granlab::kPhysicsVersion, granlab::kGitDescribe);
  ASSERT_TRUE(mine.ok());
  EXPECT_FALSE(mine->has_job) << "a new build must not run an old build's queued job";
  auto old = q.lease("h", "w-old", "local", "28fdae3", "28fdae3");
  ASSERT_TRUE(old.ok());
  ASSERT_TRUE(old->has_job);
  EXPECT_EQ(old->job_id, 8);
  // The same scene submitted by the new build is a new job: other physics.
  NewJob nj;
  nj.scene_json = "{}";
  nj.scene_hash = "h-done";
  nj.cycles_planned = 1;
  auto r = s.sweeps().submit_sweep(1, "new", "{}", granlab::kPhysicsVersion, {nj});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->known, 0);
  EXPECT_EQ(one("SELECT COUNT(*) FROM jobs WHERE scene_hash = 'h-done'"), "2");
}

}  // namespace
}  // namespace granlab::server
