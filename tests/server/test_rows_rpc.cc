// GetRows over gRPC: a job's stored JSON rows, snapshots listed
// without their bulk, and the worker's SNAPSHOT reports; errors name the field.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "dem/protocol.h"
#include "dem/scene.h"
#include "dem/snapshot_json.h"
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

}  // namespace
}  // namespace granlab::server
