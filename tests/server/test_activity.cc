// The operator's view (server/activity.h): workers counted once per worker
// over the window, rates and the writer's busy share from the store's
// counters, queue depth from the store.
#include <gtest/gtest.h>

#include "server/activity.h"
#include "store_fixture.h"

namespace granlab::server {
namespace {

TEST(Activity, CountsWorkersOnceAndRatesFromTheStoresCounters) {
  testing::Fixture f;
  f.submit(3);
  f.lease();  // one running, two queued
  Activity a;
  const double t0 = 1000;
  a.leased("w1", 1, t0);
  a.job_call(1, t0 + 1);   // w1 again, through its job
  a.leased("w2", 0, t0 + 2);  // idle, polling
  a.job_call(77, t0 + 3);  // a job leased before a restart: counted by its id
  a.leased("w-old", 0, t0 - 120);
  GroupCommitStats s;
  a.sample(s, t0);
  s.commits = 50;
  s.batches = 100;
  s.rows = 2000;
  s.commit_s = 2.5;
  s.max_commit_s = 0.2;
  a.sample(s, t0 + 10);
  auto v = a.view(*f.store, t0 + 10, 60);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_EQ(v->workers, 3);  // w1, w2 and job 77; w-old is past the window
  EXPECT_DOUBLE_EQ(v->window_s, 10);
  EXPECT_DOUBLE_EQ(v->rows_per_s, 200);
  EXPECT_DOUBLE_EQ(v->batches_per_s, 10);
  EXPECT_DOUBLE_EQ(v->commits_per_s, 5);
  EXPECT_DOUBLE_EQ(v->rows_per_commit, 40);
  EXPECT_DOUBLE_EQ(v->commit_mean_ms, 50);
  EXPECT_DOUBLE_EQ(v->commit_max_ms, 200);
  EXPECT_DOUBLE_EQ(v->writer_busy, 0.25);
  EXPECT_EQ(v->rows_total, 2000);
  EXPECT_EQ(v->queued, 2);
  EXPECT_EQ(v->running, 1);
  EXPECT_NE(Activity::line(*v).find("3 worker(s), 200 rows/s in 5.0 commits/s (40 rows each, mean 50.0 ms"),
            std::string::npos)
      << Activity::line(*v);
}

// The store's group commit counts what it stored: rows, batches, commits.
TEST(Activity, TheStoreCountsItsGroupCommits) {
  testing::Fixture f;
  f.submit(1);
  auto g = f.lease();
  std::vector<std::string> rows;
  for (int i = 0; i < 5; ++i) rows.push_back(testing::state_json(i));
  std::vector<Queue::BatchRow> b;
  for (int i = 0; i < 5; ++i) b.push_back({ReportKind::kState, i, &rows[i]});
  ASSERT_TRUE(f.queue.report_batch(g.job_id, g.lease_id, b).ok());
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kCycle, 1, testing::cycle_json(1)).ok());
  const GroupCommitStats s = f.store->reports().group_commit_stats();
  EXPECT_EQ(s.rows, 6);
  EXPECT_EQ(s.batches, 2);
  EXPECT_EQ(s.commits, 2);  // one caller at a time: a group each
  EXPECT_GT(s.commit_s, 0);
  EXPECT_GE(s.commit_s, s.max_commit_s);
}

}  // namespace
}  // namespace granlab::server
