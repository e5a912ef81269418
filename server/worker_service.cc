// granlab.v1.Worker, the workers' service: lease, heartbeat, report rows,
// checkpoints, complete, fail, release. Worker tokens (or an admin) only;
// the queue checks the lease of every call.
#include <spdlog/spdlog.h>

#include <atomic>
#include <csignal>
#include <cstdlib>

#include "dem/protocol.h"
#include "server/log_text.h"
#include "server/rpc_core.h"

namespace granlab::server::rpc {
namespace {

// GRANLAB_FAULT_KILL_AFTER_BATCH=N: the server SIGKILLs itself after
// committing its N-th batch and before acknowledging it, the one moment a
// random kill rarely hits (the fault test of a lost acknowledgement). 0: off.
long kill_after_batch_from_env() {
  const char* v = std::getenv("GRANLAB_FAULT_KILL_AFTER_BATCH");
  if (!v || !*v) return 0;
  const long n = std::strtol(v, nullptr, 10);
  if (n > 0) spdlog::warn("fault injection: the server kills itself after committing batch {}", n);
  return n > 0 ? n : 0;
}

class WorkerService final : public v1::Worker::Service {
 public:
  explicit WorkerService(Core& c) : c_(c), kill_after_batch_(kill_after_batch_from_env()) {}

  grpc::Status Lease(ServerContext* ctx, const v1::LeaseRequest* req, v1::LeaseResponse* resp) override {
    Identity who;
    if (auto s = c_.worker(ctx, who); !s.ok()) return s;
    // A worker older than physics versions sends only its build; the jobs
    // queued before them carry that build as their physics version.
    const std::string& physics = req->physics_version().empty() ? req->code_version() : req->physics_version();
    auto g = c_.queue.lease(req->worker_host(), req->worker_id(), who.name, physics, req->code_version());
    if (!g.ok()) return to_grpc(g.status());
    c_.activity.leased(req->worker_id().empty() ? req->worker_host() : req->worker_id(), g->has_job ? g->job_id : 0,
                       wall_clock());
    resp->set_lease_seconds(c_.opt.queue.lease_seconds);
    if (!g->has_job) {
      resp->set_no_work(g->no_work);
      return grpc::Status::OK;
    }
    spdlog::info("job {} {} host '{}' (credential {}){}", g->job_id,
                 g->again ? "leased again (the first reply was lost) to" : "leased to", log_text(req->worker_host()),
                 who.name,
                 g->checkpoint_bytes == 0 ? std::string()
                                          : fmt::format(", resuming at state {} ({} bytes{})", g->next_index,
                                                        g->checkpoint_bytes,
                                                        g->checkpoint.empty() ? ", to download" : ""));
    resp->set_has_job(true);
    resp->set_job_id(g->job_id);
    resp->set_lease_id(g->lease_id);
    resp->set_scene_json(g->scene_json);
    resp->set_checkpoint(std::move(g->checkpoint));
    resp->set_next_index(g->next_index);
    resp->set_checkpoint_bytes(g->checkpoint_bytes);
    return grpc::Status::OK;
  }

  grpc::Status Heartbeat(ServerContext* ctx, const v1::HeartbeatRequest* req,
                         v1::HeartbeatResponse* resp) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    auto r = c_.queue.heartbeat(req->job_id(), req->lease_id());
    if (!r.ok()) return to_grpc(r.status());
    resp->set_cancelled(*r);
    return grpc::Status::OK;
  }

  grpc::Status Report(ServerContext* ctx, const v1::ReportRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    ReportKind kind;
    if (req->kind() == v1::ReportRequest::STATE) kind = ReportKind::kState;
    else if (req->kind() == v1::ReportRequest::CYCLE) kind = ReportKind::kCycle;
    else if (req->kind() == v1::ReportRequest::SNAPSHOT) kind = ReportKind::kSnapshot;
    else return invalid("kind = " + std::to_string(req->kind()) + ": must be STATE, CYCLE or SNAPSHOT");
    spdlog::trace("report job {} {} {} ({} bytes) by '{}'", req->job_id(),
                  kind == ReportKind::kState ? "state" : kind == ReportKind::kCycle ? "cycle" : "snapshot",
                  req->index(), req->json().size(), who.name);
    return to_grpc(c_.queue.report(req->job_id(), req->lease_id(), kind, req->index(), req->json()));
  }

  grpc::Status ReportBatch(ServerContext* ctx, const v1::ReportBatchRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    std::vector<Queue::BatchRow> rows;
    rows.reserve(static_cast<std::size_t>(req->rows_size()));
    for (int i = 0; i < req->rows_size(); ++i) {
      const auto& r = req->rows(i);
      ReportKind kind;
      if (r.kind() == v1::ReportRequest::STATE) kind = ReportKind::kState;
      else if (r.kind() == v1::ReportRequest::CYCLE) kind = ReportKind::kCycle;
      else if (r.kind() == v1::ReportRequest::SNAPSHOT) kind = ReportKind::kSnapshot;
      else
        return invalid("rows[" + std::to_string(i) + "]: kind = " + std::to_string(r.kind()) +
                       ": must be STATE, CYCLE or SNAPSHOT");
      rows.push_back({kind, r.index(), &r.json()});
    }
    spdlog::trace("report batch job {}: {} row(s) ({} bytes) by '{}'", req->job_id(), rows.size(), req->ByteSizeLong(),
                  who.name);
    Status st = c_.queue.report_batch(req->job_id(), req->lease_id(), rows);
    if (st.ok() && kill_after_batch_ > 0 && ++batches_ == kill_after_batch_) {
      spdlog::warn("fault injection: batch {} committed; SIGKILL before its acknowledgement", batches_.load());
      spdlog::default_logger()->flush();
      std::raise(SIGKILL);
    }
    return to_grpc(st);
  }

  grpc::Status UploadCheckpoint(ServerContext* ctx, const v1::CheckpointRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    if (auto s = valid_checkpoint(req->job_id(), req->data()); !s.ok()) return s;
    return to_grpc(c_.queue.checkpoint(req->job_id(), req->lease_id(), req->next_index(), req->data()));
  }

  // Authenticated before the first chunk is read (a streaming handler runs
  // on the metadata), and never more than the checkpoint limit held.
  grpc::Status UploadCheckpointChunks(ServerContext* ctx, grpc::ServerReader<v1::CheckpointChunk>* reader,
                                      v1::ReportResponse*) override {
    Identity who;
    if (auto s = c_.worker(ctx, who); !s.ok()) return s;
    v1::CheckpointChunk first;
    if (!reader->Read(&first)) return invalid("checkpoint: no chunk received");
    if (auto s = positive_id("job_id", first.job_id()); !s.ok()) return s;
    const std::size_t limit = c_.opt.queue.max_checkpoint_bytes;
    if (first.total_bytes() <= 0 || static_cast<std::uint64_t>(first.total_bytes()) > limit)
      return invalid("total_bytes = " + std::to_string(first.total_bytes()) + ": must be in [1, " +
                     std::to_string(limit) + "]");
    const auto total = static_cast<std::size_t>(first.total_bytes());
    std::string data = std::move(*first.mutable_data());
    data.reserve(total);
    for (v1::CheckpointChunk chunk; data.size() <= total && reader->Read(&chunk);) data += chunk.data();
    if (data.size() != total)
      return invalid("checkpoint: " + std::to_string(data.size()) + (data.size() > total ? "+" : "") +
                     " bytes received, total_bytes said " + std::to_string(total));
    if (auto s = valid_checkpoint(first.job_id(), data); !s.ok()) return s;
    return to_grpc(c_.queue.checkpoint(first.job_id(), first.lease_id(), first.next_index(), data));
  }

  grpc::Status Complete(ServerContext* ctx, const v1::CompleteRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    Status st = c_.queue.complete(req->job_id(), req->lease_id(), req->job_json(), req->profile_json());
    if (st.ok()) spdlog::info("job {} done", req->job_id());
    return to_grpc(st);
  }

  grpc::Status Fail(ServerContext* ctx, const v1::FailRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    Status st = c_.queue.fail(req->job_id(), req->lease_id(), req->error());
    if (st.ok()) spdlog::warn("job {} failed: {}", req->job_id(), log_text(req->error(), 500));
    return to_grpc(st);
  }

  grpc::Status Release(ServerContext* ctx, const v1::ReleaseRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    if (req->reason().size() > 200) return to_grpc(Status::InvalidArgument("reason: more than 200 bytes"));
    Status st = c_.queue.release(req->job_id(), req->lease_id());
    if (st.ok())
      spdlog::info("job {} released by its worker ({}): queued again from its checkpoint", req->job_id(),
                   req->reason().empty() ? std::string("no reason given") : log_text(req->reason()));
    return to_grpc(st);
  }

  grpc::Status DropCheckpoint(ServerContext* ctx, const v1::DropCheckpointRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    if (req->reason().empty()) return to_grpc(Status::InvalidArgument("reason: say why the resume failed"));
    if (req->reason().size() > 500) return to_grpc(Status::InvalidArgument("reason: more than 500 bytes"));
    Status st = c_.queue.drop_checkpoint(req->job_id(), req->lease_id(), req->reason());
    if (st.ok())
      spdlog::warn("job {}: its worker could not resume the checkpoint ({}); checkpoint and rows dropped, the job "
                   "runs again from the start",
                   req->job_id(), log_text(req->reason()));
    return to_grpc(st);
  }

  grpc::Status DownloadCheckpoint(ServerContext* ctx, const v1::DownloadCheckpointRequest* req,
                                  grpc::ServerWriter<v1::CheckpointChunk>* out) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    auto data = c_.queue.leased_checkpoint(req->job_id(), req->lease_id());
    if (!data.ok()) return to_grpc(data.status());
    constexpr std::size_t kChunk = 1u << 20;
    for (std::size_t at = 0; at < data->size(); at += kChunk) {
      v1::CheckpointChunk c;
      c.set_data(data->substr(at, kChunk));
      if (!out->Write(c)) return grpc::Status(grpc::StatusCode::CANCELLED, "the worker went away mid-download");
    }
    return grpc::Status::OK;
  }

 private:
  // A checkpoint is stored only if the job's scene could resume from it: a
  // bad one would otherwise fail every later attempt at the job.
  grpc::Status valid_checkpoint(std::int64_t job_id, const std::string& data) {
    auto job = c_.store.sweeps().get_job(job_id);
    if (!job.ok()) return to_grpc(job.status());
    if (!*job) return not_found("job " + std::to_string(job_id) + " does not exist");
    if (Status st = Protocol::check_checkpoint(data, (*job)->scene_hash); !st.ok()) {
      spdlog::warn("job {}: refused a checkpoint of {} bytes: {}", job_id, data.size(), st.message());
      return invalid(st.message() + "; nothing was stored");
    }
    return grpc::Status::OK;
  }

  grpc::Status check(ServerContext* ctx, Identity& who, std::int64_t job_id) {
    if (auto s = c_.worker(ctx, who); !s.ok()) return s;
    if (auto s = positive_id("job_id", job_id); !s.ok()) return s;
    c_.activity.job_call(job_id, wall_clock());
    return grpc::Status::OK;
  }
  Core& c_;
  const long kill_after_batch_;
  std::atomic<long> batches_{0};
};

}  // namespace

std::unique_ptr<grpc::Service> make_worker_service(Core& core) { return std::make_unique<WorkerService>(core); }

}  // namespace granlab::server::rpc
