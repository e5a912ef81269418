// Snapshot rows in the store: stored after their state, checked,
// idempotent, listed without their bulk, and rewound with their states.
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
    return to_json(take_snapshot(p->system(), 1, 0, true, "start"));
  }();
  json j = base;
  j["index"] = index;
  j["cycle"] = cycle;
  return j.dump();
}

struct Fixture {
  TempDir dir;
  std::unique_ptr<Store> store = testing::open_store(dir.file("s.db"));
  double now = 1.0e9;
  Queue queue{*store, QueueOptions{}, [this] { return now; }};
  LeaseGrant g;
  Fixture() {
    auto sc = Scene::from_json(json::parse(testing::tiny_scene()));
    NewJob nj;
    nj.scene_json = sc->canonical();
    nj.scene_hash = sc->hash();
    nj.mu = sc->mu;
    auto r = store->submit_sweep(store->local_admin()->user_id, "t", "{}", granlab::kGitDescribe, {nj}, now);
    EXPECT_TRUE(r.ok());
    auto l = queue.lease("h", "w", "local", granlab::kGitDescribe);
    EXPECT_TRUE(l.ok() && l->has_job);
    g = *l;
  }
  Status report(ReportKind k, std::int64_t i, const std::string& j) { return queue.report(g.job_id, g.lease_id, k, i, j); }
  std::string one(const std::string& sql) {
    auto t = store->query(sql);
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
  auto list = f.store->json_rows(f.g.job_id, "snapshot", -1);
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 1u);
  EXPECT_EQ((*list)[0].label, "start");
  EXPECT_TRUE((*list)[0].json.empty());
  auto one = f.store->json_rows(f.g.job_id, "snapshot", 0);
  ASSERT_TRUE(one.ok());
  ASSERT_EQ(one->size(), 1u);
  EXPECT_EQ((*one)[0].json, snapshot_json(0));
  auto states = f.store->json_rows(f.g.job_id, "state", -1);
  ASSERT_TRUE(states.ok());
  EXPECT_EQ(states->size(), 1u);
  EXPECT_EQ(f.store->json_rows(f.g.job_id, "picture", -1).status().code(), StatusCode::kInvalidArgument);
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

}  // namespace
}  // namespace granlab::server
