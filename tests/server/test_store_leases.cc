// Leases and their expiry, on the store and queue without gRPC: requeue
// from the checkpoint, attempts, release, lost replies, expiry before the
// reaper, cancel through the heartbeat, checkpoints too large for the reply.
#include <gtest/gtest.h>
#include <sqlite3.h>

#include "server/queue.h"
#include "server/store.h"
#include "server_test_util.h"
#include "store_fixture.h"

namespace granlab::server {
namespace {

using testing::Fixture;
using testing::make_jobs;

TEST(Store, ExpiredLeaseRequeuesAndDeletesRowsPastTheCheckpoint) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  for (int i = 0; i < 3; ++i)
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, i, testing::state_json(i)).ok());
  // A checkpoint must cover stored states only.
  EXPECT_EQ(f.queue.checkpoint(g.job_id, g.lease_id, 5, "x").code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(f.queue.checkpoint(g.job_id, g.lease_id, 3, "CKPT-AT-3").ok());
  for (int i = 3; i < 6; ++i)
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, i, testing::state_json(i)).ok());
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kCycle, 1, testing::cycle_json(1)).ok());

  // Heartbeats keep the lease alive past its original expiry.
  f.now += 25;
  ASSERT_TRUE(f.queue.heartbeat(g.job_id, g.lease_id).ok());
  f.now += 25;
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT status FROM jobs"), "running");

  // The worker goes silent.
  f.now += 31;
  auto r = f.queue.expire_now();
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->requeued, 1);
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts FROM jobs"), "queued 1");
  EXPECT_NE(f.one("SELECT error FROM jobs").find("lease expired"), std::string::npos);
  EXPECT_EQ(f.one("SELECT group_concat(idx) FROM (SELECT idx FROM states ORDER BY idx)"), "0,1,2");
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM cycles"), "0");  // stored after the checkpoint
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM histograms"), "6");
  EXPECT_EQ(f.one("SELECT states_done || ' ' || last_idx FROM jobs"), "3 2");

  // The old worker's lease is dead.
  EXPECT_EQ(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 3, testing::state_json(3)).code(),
            StatusCode::kFailedPrecondition);
  EXPECT_EQ(f.queue.heartbeat(g.job_id, g.lease_id).status().code(), StatusCode::kFailedPrecondition);

  // The next lease resumes from the checkpoint and reproduces the rows.
  auto g2 = f.lease();
  ASSERT_TRUE(g2.has_job);
  EXPECT_EQ(g2.job_id, g.job_id);
  EXPECT_NE(g2.lease_id, g.lease_id);
  EXPECT_EQ(g2.checkpoint, "CKPT-AT-3");
  EXPECT_EQ(g2.next_index, 3);
  for (int i = 3; i < 6; ++i)
    ASSERT_TRUE(f.queue.report(g2.job_id, g2.lease_id, ReportKind::kState, i, testing::state_json(i)).ok());
  ASSERT_TRUE(f.queue.report(g2.job_id, g2.lease_id, ReportKind::kCycle, 1, testing::cycle_json(1)).ok());
  ASSERT_TRUE(f.queue.complete(g2.job_id, g2.lease_id, testing::job_json(6), "{\"steps\":1}").ok());
  EXPECT_EQ(f.one("SELECT status || ' ' || states_done FROM jobs"), "done 6");
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM checkpoints"), "0");  // a finished job needs none
}

TEST(Store, NoCheckpointMeansStartOverAndMaxAttemptsFails) {
  Fixture f;
  f.submit(1);
  for (int attempt = 1; attempt <= 3; ++attempt) {
    auto g = f.lease();
    ASSERT_TRUE(g.has_job) << "attempt " << attempt;
    EXPECT_TRUE(g.checkpoint.empty());
    EXPECT_EQ(g.next_index, 0);
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
    f.now += 31;
    auto r = f.queue.expire_now();
    ASSERT_TRUE(r.ok());
    if (attempt < 3) {
      EXPECT_EQ(r->requeued, 1);
      EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "0");
    } else {
      EXPECT_EQ(r->failed, 1);
    }
  }
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts FROM jobs"), "failed 3");
  EXPECT_NE(f.one("SELECT error FROM jobs").find("attempt 3 of 3"), std::string::npos);
  EXPECT_FALSE(f.lease().has_job);
  // Asking for the same job again requeues it with a fresh budget.
  auto again = f.submit(1);
  EXPECT_EQ(again.known, 0);
  EXPECT_EQ(again.revived, 1);
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts FROM jobs"), "queued 0");
}

// A worker whose Lease reply was lost asks again (same worker id) and gets
// the same grant back, with a fresh expiry; once it has confirmed the lease
// (a heartbeat or a row) asking again is asking for another job.
TEST(Store, AWorkerThatLostItsLeaseReplyGetsTheSameGrantAgain) {
  Fixture f;
  f.submit(3);
  auto first = f.queue.lease("host-a", "wA", "local", "test-version");
  ASSERT_TRUE(first.ok() && first->has_job);
  EXPECT_FALSE(first->again);
  f.now += 20;
  auto again = f.queue.lease("host-a", "wA", "local", "test-version");
  ASSERT_TRUE(again.ok() && again->has_job);
  EXPECT_TRUE(again->again);
  EXPECT_EQ(again->job_id, first->job_id);
  EXPECT_EQ(again->lease_id, first->lease_id);
  EXPECT_EQ(std::atof(f.one("SELECT lease_expires FROM jobs WHERE id = " + std::to_string(first->job_id)).c_str()),
            f.now + 30);
  // Another worker, or another credential with the same worker id, gets another job.
  auto other = f.queue.lease("host-b", "wB", "local", "test-version");
  auto cred = f.queue.lease("host-a", "wA", "someone-else", "test-version");
  ASSERT_TRUE(other.ok() && other->has_job && cred.ok() && cred->has_job);
  EXPECT_NE(other->job_id, first->job_id);
  EXPECT_NE(cred->job_id, first->job_id);
  EXPECT_NE(cred->job_id, other->job_id);
  ASSERT_TRUE(f.queue.heartbeat(first->job_id, first->lease_id).ok());
  auto next = f.queue.lease("host-a", "wA", "local", "test-version");
  ASSERT_TRUE(next.ok());
  EXPECT_FALSE(next->has_job);  // all three are leased; the confirmed one is not handed out again
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs WHERE status = 'running'"), "3");
}

// A lease that expires unconfirmed (no heartbeat, no row: the reply was
// lost) is not counted as an attempt; a confirmed one is. A job whose leases
// keep expiring unconfirmed fails after 3 per allowed attempt.
TEST(Store, ALeaseThatExpiresUnconfirmedIsNotCountedAsAnAttempt) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  f.now += 31;
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || unheard_leases FROM jobs"), "queued 0 1");
  EXPECT_NE(f.one("SELECT error FROM jobs").find("lease expired before its first heartbeat"), std::string::npos)
      << f.one("SELECT error FROM jobs");
  g = f.lease();
  ASSERT_TRUE(f.queue.heartbeat(g.job_id, g.lease_id).ok());
  f.now += 31;
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || unheard_leases FROM jobs"), "queued 1 1");
  for (int i = 2; i <= kUnheardLeasesPerAttempt * f.qopt.max_attempts; ++i) {
    ASSERT_TRUE(f.lease().has_job) << i;
    f.now += 31;
    ASSERT_TRUE(f.queue.expire_now().ok());
  }
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || unheard_leases FROM jobs"), "failed 1 9");
  EXPECT_NE(f.one("SELECT error FROM jobs").find("(9 of 9 such leases)"), std::string::npos)
      << f.one("SELECT error FROM jobs");
}

// Past its expiry a lease is over even before the reaper has looked: a late
// heartbeat does not bring it back, and no row is taken under it.
TEST(Store, AnExpiredLeaseIsRefusedBeforeTheReaperRuns) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
  f.now += 31;
  const auto hb = f.queue.heartbeat(g.job_id, g.lease_id);
  EXPECT_EQ(hb.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(hb.status().message().find("expired 1 s ago"), std::string::npos) << hb.status().message();
  EXPECT_EQ(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 1, testing::state_json(1)).code(),
            StatusCode::kFailedPrecondition);
  EXPECT_EQ(f.queue.complete(g.job_id, g.lease_id, testing::job_json(1), "{}").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(f.one("SELECT status || ' ' || states_done FROM jobs"), "running 1");  // the reaper's to requeue
}

// The reaper's pass every second finds nothing to expire nearly always: such
// a pass reads only, so another process's write lock does not hold it up (it
// would otherwise take a writer's turn for a whole busy timeout). A pass with
// a lease to expire must write, and meets the lock as any write does.
TEST(Store, AnExpiryPassWithNothingToExpireDoesNotWaitForTheWriteLock) {
  testing::TempDir dir;
  const std::string path = dir.file("s.db");
  double now = 1.0e9;
  auto store = Store::open(path, Store::Options{.busy_timeout_ms = 200, .clock = [&] { return now; }});
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  QueueOptions qopt;
  qopt.lease_seconds = 30;
  Queue queue(**store, qopt);
  ASSERT_TRUE(
      (*store)->sweeps().submit_sweep((*store)->tokens().local_admin()->user_id, "t", "{}", "v", make_jobs(1)).ok());
  auto g = queue.lease("host-a", "w1", "local", "v");
  ASSERT_TRUE(g.ok() && g->has_job);

  sqlite3* other = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &other), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(other, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr), SQLITE_OK);
  now += 29;
  auto idle = queue.expire_now();
  ASSERT_TRUE(idle.ok()) << idle.status().ToString();
  EXPECT_EQ(idle->requeued + idle->failed, 0);
  now += 2;
  auto due = queue.expire_now();
  EXPECT_EQ(due.status().code(), StatusCode::kUnavailable) << due.status().ToString();
  EXPECT_NE(due.status().message().find("store busy"), std::string::npos) << due.status().message();
  ASSERT_EQ(sqlite3_exec(other, "COMMIT", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(other);

  auto after = queue.expire_now();
  ASSERT_TRUE(after.ok()) << after.status().ToString();
  EXPECT_EQ(after->requeued, 1);
}

// A checkpoint above the queue's inline limit is not in the lease reply, only
// its size; the leaseholder downloads it whole, nobody else can.
TEST(Store, ALargeCheckpointIsDownloadedByTheLeaseholderOnly) {
  Fixture f;
  f.qopt.inline_checkpoint_bytes = 8;
  Queue q{*f.store, f.qopt};
  f.submit(1);
  auto g = q.lease("h", "w1", "local", "test-version");
  ASSERT_TRUE(g.ok() && g->has_job);
  ASSERT_TRUE(q.report(g->job_id, g->lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
  ASSERT_TRUE(q.checkpoint(g->job_id, g->lease_id, 1, "A-CHECKPOINT-20-BYTE").ok());
  ASSERT_TRUE(q.release(g->job_id, g->lease_id).ok());
  auto r = q.lease("h", "w2", "local", "test-version");
  ASSERT_TRUE(r.ok() && r->has_job);
  EXPECT_EQ(r->checkpoint, "");
  EXPECT_EQ(r->checkpoint_bytes, 20);
  EXPECT_EQ(r->next_index, 1);
  auto data = q.leased_checkpoint(r->job_id, r->lease_id);
  ASSERT_TRUE(data.ok());
  EXPECT_EQ(*data, "A-CHECKPOINT-20-BYTE");
  EXPECT_EQ(q.leased_checkpoint(r->job_id, g->lease_id).status().code(), StatusCode::kFailedPrecondition);
}

TEST(Store, ReleaseRequeuesWithoutCountingAnAttempt) {
  Fixture f;
  f.submit(2);
  const LeaseGrant g = f.lease_past_a_checkpoint();
  auto n = f.queue.release_leases("local");
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 1);
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || states_done FROM jobs WHERE id = " +
                  std::to_string(g.job_id)),
            "queued 0 1");
}

// The Release RPC's store side: one job handed back by the worker holding it.
TEST(Store, ReleaseOfOneJobRequeuesItFromItsCheckpointAtOnce) {
  Fixture f;
  f.submit(2);
  const LeaseGrant g = f.lease_past_a_checkpoint();
  // Someone else's lease id changes nothing.
  EXPECT_EQ(f.queue.release(g.job_id, g.lease_id + 1).code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(f.one("SELECT status FROM jobs WHERE id = " + std::to_string(g.job_id)), "running");
  ASSERT_TRUE(f.queue.release(g.job_id, g.lease_id).ok());
  // Queued with no attempt counted, the row past the checkpoint gone; the
  // clock has not moved, so this is not the reaper's doing.
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || states_done || ' ' || COALESCE(lease_id, 'none') "
                  "FROM jobs WHERE id = " + std::to_string(g.job_id)),
            "queued 0 1 none");
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states WHERE job_id = " + std::to_string(g.job_id)), "1");
  // A repeated release is stale; the next lease is the same job with its checkpoint.
  EXPECT_EQ(f.queue.release(g.job_id, g.lease_id).code(), StatusCode::kFailedPrecondition);
  auto again = f.lease();
  EXPECT_EQ(again.job_id, g.job_id);
  EXPECT_EQ(again.checkpoint, "ck");
  EXPECT_EQ(again.next_index, 1);
}

// A running job's ETA comes from its states' wall times (common/remaining_time.h): the
// previous cycle is the model of the rest once there is one.
TEST(Store, CancelReachesTheRunningWorkerThroughItsHeartbeat) {
  Fixture f;
  auto sw = f.submit(3);
  auto g = f.lease();
  auto n = f.store->sweeps().cancel_sweep(sw.sweep_id, "tester");
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 3);
  auto hb = f.queue.heartbeat(g.job_id, g.lease_id);
  ASSERT_TRUE(hb.ok());
  EXPECT_TRUE(*hb);
  EXPECT_EQ(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).code(),
            StatusCode::kFailedPrecondition);
  EXPECT_FALSE(f.lease().has_job);
  // Cancelled jobs are not requeued by expiry either.
  f.now += 100;
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs WHERE status = 'cancelled'"), "3");
}

}  // namespace
}  // namespace granlab::server
