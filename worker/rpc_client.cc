#include "common/version.h"
#include "rpc_client.h"

#include "rpc/channel.h"

#include "proto/status_names.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>

namespace granlab::serve {

Disposition classify(const grpc::Status& s) {
  switch (s.error_code()) {
    case grpc::StatusCode::OK:
      return Disposition::kOk;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::UNKNOWN:
    case grpc::StatusCode::CANCELLED:
      return Disposition::kRetry;
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::NOT_FOUND:
      return Disposition::kLeaseLost;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED:
      return Disposition::kAuth;
    // Not the request's fault, so not kRejected (which fails the job): the
    // job is sound and another attempt, once the server is fixed, can finish it.
    case grpc::StatusCode::INTERNAL:
    case grpc::StatusCode::DATA_LOSS:
      return Disposition::kServerFault;
    default:  // INVALID_ARGUMENT, OUT_OF_RANGE, UNIMPLEMENTED, ALREADY_EXISTS
      return Disposition::kRejected;
  }
}

std::string describe(const grpc::Status& s) {
  std::string out = granlab::v1::grpc_code_name(s.error_code());
  if (!s.error_message().empty()) out += ": " + s.error_message();
  return out;
}

Result<std::unique_ptr<WorkerClient>> WorkerClient::connect(const ChannelOptions& opt) {
  if (opt.server.empty()) return Status::InvalidArgument("--server: empty address");
  GL_ASSIGN(auto creds, rpc::channel_credentials(opt.tls, opt.ca_cert));
  grpc::ChannelArguments args;
  // Leases carry checkpoints (up to 512 MiB by the contract), far above
  // gRPC's 4 MiB default.
  args.SetMaxReceiveMessageSize(-1);
  args.SetMaxSendMessageSize(-1);
  // gRPC's own reconnect backoff grows to 120 s by default; keep it within
  // the worker's retry backoff so a restarted server is found quickly.
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 500);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 500);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 10000);
  args.SetString(GRPC_ARG_PRIMARY_USER_AGENT_STRING, std::string("granlab-worker/") + granlab::kGitDescribe);
  auto ch = grpc::CreateCustomChannel(opt.server, creds, args);
  return std::unique_ptr<WorkerClient>(new WorkerClient(std::move(ch), opt.token));
}

WorkerClient::WorkerClient(std::shared_ptr<grpc::Channel> ch, std::string token)
    : channel_(std::move(ch)), stub_(v1::Worker::NewStub(channel_)) {
  if (!token.empty()) auth_ = "Bearer " + token;
}

void WorkerClient::prepare(grpc::ClientContext& ctx, double timeout_s) const {
  if (!auth_.empty()) ctx.AddMetadata("authorization", auth_);
  const auto ms = static_cast<std::int64_t>(std::max(0.05, timeout_s) * 1000.0);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(ms));
}

grpc::Status WorkerClient::lease(const v1::LeaseRequest& req, v1::LeaseResponse* resp, double timeout_s) {
  grpc::ClientContext ctx;
  prepare(ctx, timeout_s);
  return stub_->Lease(&ctx, req, resp);
}

grpc::Status WorkerClient::heartbeat(const v1::HeartbeatRequest& req, v1::HeartbeatResponse* resp,
                                     double timeout_s) {
  grpc::ClientContext ctx;
  prepare(ctx, timeout_s);
  return stub_->Heartbeat(&ctx, req, resp);
}

grpc::Status WorkerClient::report(const v1::ReportRequest& req, double timeout_s) {
  return acknowledged(&v1::Worker::Stub::Report, req, timeout_s);
}

grpc::Status WorkerClient::report_batch(const v1::ReportBatchRequest& req, double timeout_s) {
  return acknowledged(&v1::Worker::Stub::ReportBatch, req, timeout_s);
}

// In chunks of 1 MiB, well below the server's message limit, so a
// checkpoint of any allowed size gets through.
grpc::Status WorkerClient::upload_checkpoint(const v1::CheckpointRequest& req, double timeout_s) {
  constexpr std::size_t kChunk = 1u << 20;
  grpc::ClientContext ctx;
  prepare(ctx, timeout_s);
  v1::ReportResponse resp;
  auto writer = stub_->UploadCheckpointChunks(&ctx, &resp);
  const std::string& data = req.data();
  std::size_t at = 0;
  do {
    v1::CheckpointChunk c;
    if (at == 0) {
      c.set_job_id(req.job_id());
      c.set_lease_id(req.lease_id());
      c.set_next_index(req.next_index());
      c.set_total_bytes(static_cast<std::int64_t>(data.size()));
    }
    const std::size_t n = std::min(kChunk, data.size() - at);
    c.set_data(data.substr(at, n));
    at += n;
    if (!writer->Write(c)) break;  // the server ended the call; Finish says why
  } while (at < data.size());
  writer->WritesDone();
  return writer->Finish();
}

grpc::Status WorkerClient::complete(const v1::CompleteRequest& req, double timeout_s) {
  return acknowledged(&v1::Worker::Stub::Complete, req, timeout_s);
}

grpc::Status WorkerClient::fail(const v1::FailRequest& req, double timeout_s) {
  return acknowledged(&v1::Worker::Stub::Fail, req, timeout_s);
}

grpc::Status WorkerClient::release(const v1::ReleaseRequest& req, double timeout_s) {
  return acknowledged(&v1::Worker::Stub::Release, req, timeout_s);
}

grpc::Status WorkerClient::drop_checkpoint(const v1::DropCheckpointRequest& req, double timeout_s) {
  return acknowledged(&v1::Worker::Stub::DropCheckpoint, req, timeout_s);
}

grpc::Status WorkerClient::download_checkpoint(const v1::DownloadCheckpointRequest& req, std::int64_t bytes,
                                               std::string& out, double timeout_s) {
  grpc::ClientContext ctx;
  prepare(ctx, timeout_s);
  out.clear();
  out.reserve(static_cast<std::size_t>(bytes));
  auto reader = stub_->DownloadCheckpoint(&ctx, req);
  v1::CheckpointChunk c;
  while (reader->Read(&c)) out += c.data();
  grpc::Status s = reader->Finish();
  if (s.ok() && static_cast<std::int64_t>(out.size()) != bytes)
    return {grpc::StatusCode::DATA_LOSS, "checkpoint download: " + std::to_string(out.size()) +
                                             " bytes received, the lease said " + std::to_string(bytes)};
  return s;
}

Backoff::Backoff(double initial_s, double max_s)
    : initial_(initial_s),
      max_(max_s),
      rng_(static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count()) ^
           (static_cast<std::uint64_t>(::getpid()) << 32)) {}

double Backoff::next() {
  const double d = std::min(max_, initial_ * std::ldexp(1.0, std::min(n_, 30)));
  ++n_;
  std::uniform_real_distribution<double> u(0.8, 1.2);
  return std::clamp(d * u(rng_), initial_, max_);
}

}  // namespace granlab::serve
