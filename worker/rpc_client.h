// The worker's gRPC client for the granlab.v1.Worker service: one channel
// (plaintext or TLS), the token as `authorization: Bearer` metadata on every
// call (CONTRACT.md: AddMetadata, never call credentials), per-call
// deadlines, and how a failed call is to be handled (retry, lease lost, ...).
// Only serve.cc and this file include the generated headers.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <random>
#include <string>

#include "common/status.h"
#include "granlab.grpc.pb.h"

namespace granlab::serve {

struct ChannelOptions {
  std::string server;
  std::string token;
  bool tls = false;
  std::string ca_cert;  // PEM file; empty = system roots
};

// What a caller does with the status of a call.
enum class Disposition {
  kOk,
  kRetry,      // transient (server down, overloaded, deadline): back off and call again
  kLeaseLost,  // FAILED_PRECONDITION / NOT_FOUND: the job is no longer ours
  kRejected,   // INVALID_ARGUMENT etc.: retrying the same request cannot help
  kAuth,       // UNAUTHENTICATED / PERMISSION_DENIED: the worker's credential is wrong
  // INTERNAL / DATA_LOSS: the server cannot serve the call (its store is
  // read-only, failing or damaged, or a bug) until an administrator acts.
  // Retried kServerFaultRetries times in case the fault passes, then given up.
  kServerFault,
};
// Retries of a call answered kServerFault before giving it up: with the
// Backoff below about 0.5 + 1 + 2 + 4 + 8 = 15.5 s, long enough for a fault
// that passes by itself, short of a lease (30 s) so the job is requeued soon.
inline constexpr int kServerFaultRetries = 5;
Disposition classify(const grpc::Status& s);
std::string describe(const grpc::Status& s);  // "UNAVAILABLE: connection refused"

class WorkerClient {
 public:
  static Result<std::unique_ptr<WorkerClient>> connect(const ChannelOptions& opt);

  grpc::Status lease(const v1::LeaseRequest& req, v1::LeaseResponse* resp, double timeout_s);
  grpc::Status heartbeat(const v1::HeartbeatRequest& req, v1::HeartbeatResponse* resp, double timeout_s);
  grpc::Status report(const v1::ReportRequest& req, double timeout_s);
  grpc::Status report_batch(const v1::ReportBatchRequest& req, double timeout_s);
  grpc::Status upload_checkpoint(const v1::CheckpointRequest& req, double timeout_s);
  grpc::Status complete(const v1::CompleteRequest& req, double timeout_s);
  grpc::Status fail(const v1::FailRequest& req, double timeout_s);
  grpc::Status release(const v1::ReleaseRequest& req, double timeout_s);
  grpc::Status drop_checkpoint(const v1::DropCheckpointRequest& req, double timeout_s);
  // The leased job's checkpoint into `out`; DATA_LOSS if fewer or more than
  // `bytes` arrive.
  grpc::Status download_checkpoint(const v1::DownloadCheckpointRequest& req, std::int64_t bytes, std::string& out,
                                   double timeout_s);

 private:
  WorkerClient(std::shared_ptr<grpc::Channel> ch, std::string token);
  void prepare(grpc::ClientContext& ctx, double timeout_s) const;
  // A unary call whose answer is only an acknowledgement (ReportResponse).
  template <class Req>
  grpc::Status acknowledged(grpc::Status (v1::Worker::Stub::*call)(grpc::ClientContext*, const Req&,
                                                                   v1::ReportResponse*),
                            const Req& req, double timeout_s) {
    grpc::ClientContext ctx;
    prepare(ctx, timeout_s);
    v1::ReportResponse resp;
    return ((*stub_).*call)(&ctx, req, &resp);
  }

  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Worker::Stub> stub_;
  std::string auth_;  // "Bearer <token>" or empty
};

// Exponential backoff with jitter: the n-th delay is d = min(max, initial *
// 2^n) times a uniform factor in [0.8, 1.2], kept within [initial, max].
class Backoff {
 public:
  Backoff(double initial_s = 0.5, double max_s = 10.0);
  double next();
  void reset() { n_ = 0; }

 private:
  double initial_, max_;
  int n_ = 0;
  std::mt19937_64 rng_;
};

}  // namespace granlab::serve
