// Snapshot rows in the store: stored after their state, checked,
// idempotent, listed without their bulk, and rewound with their states;
// and batches of rows, stored wholly or not at all.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "dem/protocol.h"
#include "dem/scene.h"
#include "dem/snapshot_json.h"
#include "server/queue.h"
#include "server/store.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

using nlohmann::json;
using testing::TempDir;

// A real snapshot of the tiny scene's deposit, relabelled as state `index`.
std::string snapshot_json(std::int64_t index, int cycle = 1) {
  static const json base = [] {
    auto sc = Scene::from_json(json::parse(testing::tiny_scene()));
    EXPECT_TRUE(sc.ok());
    auto p = Protocol::create(*sc);
    EXPECT_TRUE(p.ok());
    return to_json(take_snapshot(p->system(), *measure(p->system(), MeasureParams{}), 1, 0, true, "start"));
  }();
  json j = base;
  j["index"] = index;
  j["cycle"] = cycle;
  return j.dump();
}

struct Fixture {
  TempDir dir;
  double now = 1.0e9;
  std::unique_ptr<Store> store = testing::open_store(dir.file("s.db"), {.clock = [this] { return now; }});
  Queue queue{*store, QueueOptions{}};
  LeaseGrant g;
  Fixture() {
    auto sc = Scene::from_json(json::parse(testing::tiny_scene()));
    NewJob nj;
    nj.scene_json = sc->canonical();
    nj.scene_hash = sc->hash();
    nj.mu = sc->mu;
    auto r =
        store->sweeps().submit_sweep(store->tokens().local_admin()->user_id, "t", "{}", granlab::kGitDescribe, {nj});
    EXPECT_TRUE(r.ok());
    auto l = queue.lease("h", "w", "local", granlab::kGitDescribe);
    EXPECT_TRUE(l.ok() && l->has_job);
    g = *l;
  }
  Status report(ReportKind k, std::int64_t i, const std::string& j) { return queue.report(g.job_id, g.lease_id, k, i, j); }
  std::string one(const std::string& sql) {
    auto t = store->tables().query(sql);
    return t.ok() && !t->rows.empty() ? t->rows[0][0] : "<none>";
  }
};

TEST(SnapshotStore, StoredAfterItsStateIdempotentAndChecked) {
  Fixture f;
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM sqlite_master WHERE name = 'snapshots'"), "1");
  // Before its state: refused, nothing stored.
  Status s = f.report(ReportKind::kSnapshot, 0, snapshot_json(0));
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
  ASSERT_TRUE(f.report(ReportKind::kState, 0, testing::state_json(0)).ok());
  ASSERT_TRUE(f.report(ReportKind::kSnapshot, 0, snapshot_json(0)).ok()) << s.ToString();
  ASSERT_TRUE(f.report(ReportKind::kSnapshot, 0, snapshot_json(0)).ok());  // a retry
  EXPECT_EQ(f.one("SELECT COUNT(*) || ' ' || label FROM snapshots"), "1 start");
  // Malformed rows name the key; a mismatched index or cycle is refused.
  ASSERT_TRUE(f.report(ReportKind::kState, 1, testing::state_json(1)).ok());
  json bad = json::parse(snapshot_json(1));
  bad["r"][3] = -1.0;
  s = f.report(ReportKind::kSnapshot, 1, bad.dump());
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("'r[3]'"), std::string::npos) << s.message();
  s = f.report(ReportKind::kSnapshot, 2, snapshot_json(1));
  EXPECT_NE(s.message().find("'index'"), std::string::npos) << s.message();
  s = f.report(ReportKind::kSnapshot, 1, snapshot_json(1, 2));
  EXPECT_NE(s.message().find("'cycle'"), std::string::npos) << s.message();
  s = f.report(ReportKind::kSnapshot, 1, testing::state_json(1));
  EXPECT_NE(s.message().find("'type'"), std::string::npos) << s.message();
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM snapshots"), "1");
}

TEST(SnapshotStore, ListedWithoutTheirBulkAndFetchedWhole) {
  Fixture f;
  ASSERT_TRUE(f.report(ReportKind::kState, 0, testing::state_json(0)).ok());
  ASSERT_TRUE(f.report(ReportKind::kSnapshot, 0, snapshot_json(0)).ok());
  auto list = f.store->tables().json_rows(f.g.job_id, "snapshot", -1);
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 1u);
  EXPECT_EQ((*list)[0].label, "start");
  EXPECT_TRUE((*list)[0].json.empty());
  auto one = f.store->tables().json_rows(f.g.job_id, "snapshot", 0);
  ASSERT_TRUE(one.ok());
  ASSERT_EQ(one->size(), 1u);
  EXPECT_EQ((*one)[0].json, snapshot_json(0));
  auto states = f.store->tables().json_rows(f.g.job_id, "state", -1);
  ASSERT_TRUE(states.ok());
  EXPECT_EQ(states->size(), 1u);
  EXPECT_EQ(f.store->tables().json_rows(f.g.job_id, "picture", -1).status().code(), StatusCode::kInvalidArgument);
}

TEST(SnapshotStore, ARewoundJobLosesTheSnapshotsOfTheStatesItLoses) {
  Fixture f;
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(f.report(ReportKind::kState, i, testing::state_json(i)).ok());
  ASSERT_TRUE(f.report(ReportKind::kSnapshot, 0, snapshot_json(0)).ok());
  ASSERT_TRUE(f.queue.checkpoint(f.g.job_id, f.g.lease_id, 2, "CK").ok());
  ASSERT_TRUE(f.report(ReportKind::kSnapshot, 2, snapshot_json(2)).ok());
  f.now += 31;  // the worker goes silent
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT group_concat(idx) FROM snapshots"), "0");
}

// A batch is one transaction: all its rows or none, a bad row named by its
// place; a resent or overlapping batch stores only the rows not stored yet.
TEST(SnapshotStore, ABatchIsStoredWhollyOrNotAtAllAndResendingItStoresNothingTwice) {
  Fixture f;
  const LeaseGrant& g = f.g;
  std::vector<std::string> rows;
  for (int i = 0; i < 6; ++i) rows.push_back(testing::state_json(i));
  auto batch = [&](int from, int to) {
    std::vector<Queue::BatchRow> b;
    for (int i = from; i < to; ++i) b.push_back({ReportKind::kState, i, &rows[i]});
    return b;
  };
  ASSERT_TRUE(f.queue.report_batch(g.job_id, g.lease_id, batch(0, 3)).ok());
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "3");
  // The same batch again (its acknowledgement was lost), then one that
  // overlaps it: only states 3 and 4 are new.
  ASSERT_TRUE(f.queue.report_batch(g.job_id, g.lease_id, batch(0, 3)).ok());
  ASSERT_TRUE(f.queue.report_batch(g.job_id, g.lease_id, batch(2, 5)).ok());
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "5");
  EXPECT_EQ(f.one("SELECT states_done || ' ' || last_idx FROM jobs"), "5 4");
  // A bad row refuses the whole batch, named by its place; state 5, before
  // it in the batch, is not stored either.
  const std::string bad = "{\"type\": \"state\"";
  std::vector<Queue::BatchRow> b = batch(5, 6);
  b.push_back({ReportKind::kState, 6, &bad});
  Status s = f.queue.report_batch(g.job_id, g.lease_id, b);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("rows[1] (state 6): json: "), std::string::npos) << s.message();
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "5");
  // A row the store refuses (a snapshot of a state not stored) rolls the
  // earlier rows back too.
  const std::string snap = snapshot_json(7, 1);
  b = batch(5, 6);
  b.push_back({ReportKind::kSnapshot, 7, &snap});
  s = f.queue.report_batch(g.job_id, g.lease_id, b);
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
  EXPECT_NE(s.message().find("rows[1] (snapshot of state 7): "), std::string::npos) << s.message();
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "5");
  // A snapshot may follow its state in the same batch.
  const std::string snap5 = snapshot_json(5, 1);
  b = batch(5, 6);
  b.push_back({ReportKind::kSnapshot, 5, &snap5});
  ASSERT_TRUE(f.queue.report_batch(g.job_id, g.lease_id, b).ok());
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM snapshots"), "1");
  EXPECT_EQ(f.queue.report_batch(g.job_id, g.lease_id, {}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(f.queue.report_batch(g.job_id, g.lease_id + 1, batch(0, 1)).code(), StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace granlab::server
