// GetRows over gRPC: a job's stored JSON rows, snapshots listed
// without their bulk, and the worker's SNAPSHOT reports; errors name the field.
// The store's side of the row contract (dem/row_fields.h): the columns of its
// tables and views, and the keys the parser requires.
#include <gtest/gtest.h>

#include <set>

#include <nlohmann/json.hpp>

#include "dem/protocol.h"
#include "dem/row_fields.h"
#include "dem/scene.h"
#include "dem/snapshot_json.h"
#include "server/records.h"
#include "server/schema.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

using nlohmann::json;
using testing::LiveServer;

TEST(RowsRpc, JobRowsAndSnapshotsComeBackAsStored) {
  LiveServer srv;
  auto sc = Scene::from_json(json::parse(testing::tiny_scene()));
  ASSERT_TRUE(sc.ok());
  NewJob nj;
  nj.scene_json = sc->canonical();
  nj.scene_hash = sc->hash();
  const std::int64_t owner = srv.store().tokens().local_admin()->user_id;
  ASSERT_TRUE(srv.store().sweeps().submit_sweep(owner, "t", "{}", granlab::kPhysicsVersion, {nj}).ok());
  v1::LeaseResponse lease;
  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), testing::worker_lease(), &lease).ok());
  ASSERT_TRUE(lease.has_job());
  auto p = Protocol::create(*sc);
  ASSERT_TRUE(p.ok());
  const std::string snap = to_json(take_snapshot(p->system(), *measure(p->system(), MeasureParams{}), 1, 0, true, "start")).dump();

  auto report = [&](v1::ReportRequest::Kind kind, std::int64_t index, const std::string& j) {
    return srv.report(lease, kind, index, j);
  };
  EXPECT_EQ(report(v1::ReportRequest::SNAPSHOT, 0, snap).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  ASSERT_TRUE(report(v1::ReportRequest::STATE, 0, testing::state_json(0)).ok());
  ASSERT_TRUE(report(v1::ReportRequest::SNAPSHOT, 0, snap).ok());

  auto rows = [&](const std::string& kind, std::int64_t index, v1::GetRowsResponse* out) {
    v1::GetRowsRequest r;
    r.set_job_id(lease.job_id());
    r.set_kind(kind);
    r.set_index(index);
    return srv.user().GetRows(LiveServer::ctx().get(), r, out);
  };
  v1::GetRowsResponse got;
  ASSERT_TRUE(rows("state", -1, &got).ok());
  ASSERT_EQ(got.rows_size(), 1);
  EXPECT_EQ(got.rows(0).json(), testing::state_json(0));
  got.Clear();
  ASSERT_TRUE(rows("snapshot", -1, &got).ok());
  ASSERT_EQ(got.rows_size(), 1);
  EXPECT_EQ(got.rows(0).label(), "start");
  EXPECT_TRUE(got.rows(0).json().empty()) << "the list carries no snapshot bodies";
  got.Clear();
  ASSERT_TRUE(rows("snapshot", 0, &got).ok());
  ASSERT_EQ(got.rows_size(), 1);
  EXPECT_EQ(got.rows(0).json(), snap);
  got.Clear();
  ASSERT_TRUE(rows("job", -1, &got).ok());
  EXPECT_EQ(got.rows_size(), 0) << "no job row before Complete";

  grpc::Status s = rows("snapshot", 7, &got);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(s.error_message().find("index 7"), std::string::npos) << s.error_message();
  s = rows("pictures", -1, &got);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("kind = 'pictures'"), std::string::npos) << s.error_message();
  s = rows("state", -2, &got);
  EXPECT_NE(s.error_message().find("index = -2"), std::string::npos) << s.error_message();
  v1::GetRowsRequest other;
  other.set_job_id(999);
  other.set_kind("state");
  other.set_index(-1);
  EXPECT_EQ(srv.user().GetRows(LiveServer::ctx().get(), other, &got).error_code(), grpc::StatusCode::NOT_FOUND);
}

std::set<std::string> keys(std::span<const rows::Field> row, rows::Kept kept) {
  std::set<std::string> out;
  for (const rows::Field& f : row)
    if (f.kept == kept) out.insert(std::string(f.key));
  return out;
}

// The columns of a table or view of a fresh store but those it adds itself.
std::set<std::string> sql_columns(Store& store, const std::string& table) {
  auto t = store.tables().query("SELECT name FROM pragma_table_info('" + table + "')");
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  std::set<std::string> out;
  if (!t.ok()) return out;
  for (const auto& r : t->rows) out.insert(r[0]);
  for (const char* own : {"job_id", "json", "seq"}) out.erase(own);
  return out;
}

// kColumn keys are the states and cycles tables' columns ("index" is idx,
// the histograms table keeps the counts, "type" picks the table), and kView
// keys are schema.cc's JSON columns, which the views have. schema.cc keeps
// its own list because a released migration must not change with the table.
TEST(RowContract, TheStoresColumnsAreTheTablesKeptKeys) {
  testing::TempDir dir;
  auto store = testing::open_store(dir.file("granlab.db"));
  ASSERT_TRUE(store);
  std::set<std::string> state_cols = keys(rows::row_fields("state"), rows::kColumn);
  for (const char* k : {"type", "index", "angle_counts", "overlap_counts"}) ASSERT_EQ(state_cols.erase(k), 1u) << k;
  state_cols.insert("idx");
  EXPECT_EQ(sql_columns(*store, "states"), state_cols);
  std::set<std::string> cycle_cols = keys(rows::row_fields("cycle"), rows::kColumn);
  ASSERT_EQ(cycle_cols.erase("type"), 1u);
  EXPECT_EQ(sql_columns(*store, "cycles"), cycle_cols);

  const auto& sv = state_json_columns();
  const auto& cv = cycle_json_columns();
  EXPECT_EQ(std::set<std::string>(sv.begin(), sv.end()), keys(rows::row_fields("state"), rows::kView));
  EXPECT_EQ(std::set<std::string>(cv.begin(), cv.end()), keys(rows::row_fields("cycle"), rows::kView));
  const std::set<std::string> v_states = sql_columns(*store, "v_states"),
                              v_cycles = sql_columns(*store, "v_cycle_table");
  for (const char* k : sv) EXPECT_TRUE(v_states.count(k)) << "v_states lacks " << k;
  for (const char* k : cv) EXPECT_TRUE(v_cycles.count(k)) << "v_cycle_table lacks " << k;
}

// Removing a kColumn key from a valid row makes the parser reject it, naming
// the key; removing any other key does not.
TEST(RowContract, TheParserRequiresExactlyTheTablesColumnKeys) {
  auto check = [](std::span<const rows::Field> fields, const std::string& text, auto parse) {
    ASSERT_TRUE(parse(text).ok()) << parse(text).status().ToString();
    for (const rows::Field& f : fields) {
      json row = json::parse(text);
      row.erase(std::string(f.key));
      const Status s = parse(row.dump()).status();
      if (f.kept == rows::kColumn) {
        EXPECT_FALSE(s.ok()) << "a row without '" << f.key << "' was accepted";
        EXPECT_NE(s.ToString().find("key '" + std::string(f.key) + "'"), std::string::npos) << s.ToString();
      } else {
        EXPECT_TRUE(s.ok()) << "a row without '" << f.key << "', which the store does not keep: " << s.ToString();
      }
    }
  };
  check(rows::row_fields("state"), testing::state_json(3), [](const std::string& t) { return parse_state_row(t, 3); });
  check(rows::row_fields("cycle"), testing::cycle_json(2), [](const std::string& t) { return parse_cycle_row(t, 2); });
  check(rows::row_fields("job"), testing::job_json(4), [](const std::string& t) { return parse_job_row(t); });
}

}  // namespace
}  // namespace granlab::server
