// Shared helpers for the server tests: temporary directories, an in-process
// server on 127.0.0.1:0, stubs that send a bearer token, and realistic
// worker rows built with the core's own record JSON.
#pragma once

#include <gtest/gtest.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <memory>
#include <mutex>
#include <random>
#include <sstream>
#include <string>

#include "dem/records_json.h"
#include "common/version.h"
#include "granlab.grpc.pb.h"
#include "server/server.h"
#include "server/store.h"

namespace granlab::server::testing {

namespace v1 = granlab::v1;

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() / ("granlab-srv-test-" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

inline std::unique_ptr<Store> open_store(const std::string& path, Store::Options opt = {}) {
  auto s = Store::open(path, std::move(opt));
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? std::move(s).value() : nullptr;
}

// A state row as the worker sends it (granlab::to_json of a StateRecord).
inline std::string state_json(std::int64_t index, int cycle = 1, double eps = -1) {
  StateRecord r;
  r.cycle = cycle;
  r.phase = index % 4 < 2 ? Phase::kLoad : Phase::kUnload;
  r.index = index;
  r.cycle_index = index;
  r.m.eps_yy = eps >= 0 ? eps : 0.01 * static_cast<double>(index);
  r.m.sigma_yy = 1e6 * (1.0 + static_cast<double>(index));
  r.m.sigma_xx_line = 0.4e6 * (1.0 + static_cast<double>(index));
  r.m.lw_xx = 0.41e6;
  r.m.coordination = 3.9 + 0.01 * static_cast<double>(index);
  r.m.coordination_no_rattlers = 4.1;
  r.m.porosity = 0.16;
  r.m.entropy = 3.4;
  r.m.overlap_mean = 1e-3;
  r.m.overlap_max = std::nan("");  // non-finite: must travel as null
  r.m.angle_counts = {1, 2, 3, 4};
  r.m.overlap_counts = {5, 6};
  r.steps = 1000 + index;
  r.converged = index % 3 != 2;
  r.wall_s = 0.25;
  return to_json(r).dump();
}

inline std::string cycle_json(int cycle, double mu_m = 0.3) {
  CycleRecord c;
  c.cycle = cycle;
  c.mohr = MohrFit{};
  c.mohr->mu = mu_m;
  c.mohr->cohesion = 0.5e6;
  c.coordination = 3.9;
  c.porosity = 0.16;
  c.entropy = 3.45;
  c.bulk_error = "too few states";
  return to_json(c).dump();
}

inline std::string job_json(std::int64_t states, int cycles = 1) {
  JobRecord j;
  j.cycles = cycles;
  j.states = states;
  j.wall_s = 2.5;
  return to_json(j).dump();
}

// A tiny valid scene for sweeps that are never run (fast to validate).
// A Lease request as granlab-worker sends one: with its build and its
// physics version, which jobs queued by a server of the same build carry.
inline v1::LeaseRequest worker_lease(const std::string& physics_version = granlab::kPhysicsVersion) {
  v1::LeaseRequest r;
  r.set_code_version(granlab::kGitDescribe);
  r.set_physics_version(physics_version);
  return r;
}

// Captures the default logger's lines for the test's lifetime.
class LogCapture {
 public:
  LogCapture() : old_(spdlog::default_logger()) {
    auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out_);
    spdlog::set_default_logger(std::make_shared<spdlog::logger>("capture", sink));
  }
  ~LogCapture() { spdlog::set_default_logger(old_); }
  std::string text() const { return out_.str(); }

 private:
  std::ostringstream out_;
  std::shared_ptr<spdlog::logger> old_;
};

inline std::string tiny_scene() {
  return R"({"width_rmax":8,"height_rmax":28,"piston_rmax":4,"cycles":1,"strain_step":0.01,"eps_max":0.05,)"
         R"("polydispersity":0.5})";
}

// An in-process server on 127.0.0.1:0 over a fresh database.
class LiveServer {
 public:
  explicit LiveServer(ServerOptions opt = {}) {
    opt.listen = opt.listen == "127.0.0.1:50551" ? "127.0.0.1:0" : opt.listen;
    store_ = open_store(dir_.file("granlab.db"));
    auto s = Server::start(*store_, opt);
    EXPECT_TRUE(s.ok()) << s.status().ToString();
    if (s.ok()) server_ = std::move(s).value();
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(port()), grpc::InsecureChannelCredentials());
    user_ = v1::Granlab::NewStub(channel_);
    worker_ = v1::Worker::NewStub(channel_);
  }
  ~LiveServer() {
    if (server_) server_->shutdown(1.0);
  }
  int port() const { return server_ ? server_->port() : 0; }
  Store& store() { return *store_; }
  Server& server() { return *server_; }
  v1::Granlab::Stub& user() { return *user_; }
  v1::Worker::Stub& worker() { return *worker_; }
  std::string db_path() const { return dir_.file("granlab.db"); }

  // A worker's row of the job lease holds, without a token.
  grpc::Status report(const v1::LeaseResponse& lease, v1::ReportRequest::Kind kind, std::int64_t index,
                      const std::string& row) {
    v1::ReportRequest r;
    r.set_job_id(lease.job_id());
    r.set_lease_id(lease.lease_id());
    r.set_kind(kind);
    r.set_index(index);
    r.set_json(row);
    v1::ReportResponse resp;
    return worker().Report(ctx().get(), r, &resp);
  }

  grpc::Status heartbeat(const v1::LeaseResponse& lease, v1::HeartbeatResponse* out) {
    v1::HeartbeatRequest hb;
    hb.set_job_id(lease.job_id());
    hb.set_lease_id(lease.lease_id());
    return worker().Heartbeat(ctx().get(), hb, out);
  }

  grpc::Status get_job(std::int64_t id, v1::Job* out) {
    v1::GetJobRequest gj;
    gj.set_job_id(id);
    return user().GetJob(ctx().get(), gj, out);
  }

  // A context carrying `authorization: Bearer <token>` (none if empty).
  static std::unique_ptr<grpc::ClientContext> ctx(const std::string& token = "", double timeout_s = 20) {
    auto c = std::make_unique<grpc::ClientContext>();
    if (!token.empty()) c->AddMetadata("authorization", "Bearer " + token);
    c->set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1000)));
    return c;
  }

 private:
  TempDir dir_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Granlab::Stub> user_;
  std::unique_ptr<v1::Worker::Stub> worker_;
};

// Raw bytes to a method, through a generic stub (no client-side parsing);
// the reply's bytes in *resp.
inline grpc::Status raw_call(const std::shared_ptr<grpc::Channel>& ch, const std::string& method,
                             const std::string& bytes, int deadline_s = 30, grpc::ByteBuffer* resp = nullptr) {
  grpc::GenericStub generic(ch);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(deadline_s));
  grpc::Slice slice(bytes);
  grpc::ByteBuffer req(&slice, 1), ignored;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  generic.UnaryCall(&ctx, method, grpc::StubOptions(), &req, resp ? resp : &ignored, [&](grpc::Status s) {
    std::lock_guard<std::mutex> lk(mu);
    status = s;
    done = true;
    cv.notify_all();
  });
  std::unique_lock<std::mutex> lk(mu);
  cv.wait(lk, [&] { return done; });
  return status;
}

}  // namespace granlab::server::testing
