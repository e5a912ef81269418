// The RPC edge: authentication, ownership, request validation, and the
// mapping of store Status codes to gRPC codes. Everything below the edge
// (sweep expansion, queue, store) is gRPC-free.
#include "server/server.h"

#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <google/protobuf/util/json_util.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <fstream>
#include <sstream>

#include <unistd.h>

#include "granlab.grpc.pb.h"
#include "server/sqlite.h"
#include "server/tables.h"
#include "server/unix_listener.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using grpc::ServerContext;
using grpc::StatusCode;

grpc::Status to_grpc(const Status& s) {
  switch (s.code()) {
    case granlab::StatusCode::kOk: return grpc::Status::OK;
    case granlab::StatusCode::kInvalidArgument: return {StatusCode::INVALID_ARGUMENT, s.message()};
    case granlab::StatusCode::kFailedPrecondition: return {StatusCode::FAILED_PRECONDITION, s.message()};
    default:
      // A busy or full store is the server's passing condition, not a bug:
      // the client may retry (workers do, with backoff, keeping their rows).
      if (is_store_busy(s)) {
        spdlog::warn("{}", s.message());
        return {StatusCode::UNAVAILABLE, s.message()};
      }
      if (is_store_full(s)) {
        spdlog::warn("{}", s.message());
        return {StatusCode::RESOURCE_EXHAUSTED, s.message()};
      }
      spdlog::error("internal error: {}", s.ToString());
      return {StatusCode::INTERNAL, s.ToString()};
  }
}

grpc::Status invalid(const std::string& m) { return {StatusCode::INVALID_ARGUMENT, m}; }
grpc::Status not_found(const std::string& m) { return {StatusCode::NOT_FOUND, m}; }
grpc::Status denied(const std::string& m) { return {StatusCode::PERMISSION_DENIED, m}; }

grpc::Status positive_id(const char* field, std::int64_t v) {
  if (v <= 0) return invalid(std::string(field) + " = " + std::to_string(v) + ": must be a positive id");
  return grpc::Status::OK;
}

v1::JobStatus to_proto(JobState s) { return static_cast<v1::JobStatus>(static_cast<int>(s)); }

void fill_job(const JobRow& r, v1::Job* j) {
  j->set_id(r.id);
  j->set_sweep_id(r.sweep_id);
  j->set_scene_json(r.scene_json);
  j->set_scene_hash(r.scene_hash);
  j->set_seed(r.seed);
  j->set_status(to_proto(r.status));
  j->set_attempts(r.attempts);
  j->set_worker_host(r.worker_host);
  j->set_states_done(r.states_done);
  j->set_cycle(r.cycle);
  j->set_cycles_planned(r.cycles_planned);
  j->set_error(r.error);
  j->set_eps_yy(r.eps_yy.value_or(0));
  j->set_sigma_yy_mpa(r.sigma_yy_mpa.value_or(0));
  j->set_eta_s(r.eta_s);
  j->set_code_version(r.code_version);
  j->set_wall_s(r.wall_s);
}

void fill_sweep(const SweepRow& r, v1::Sweep* s) {
  s->set_id(r.id);
  s->set_name(r.name);
  s->set_owner(r.owner);
  s->set_jobs(r.jobs);
  s->set_queued(r.queued);
  s->set_running(r.running);
  s->set_done(r.done);
  s->set_failed(r.failed);
  s->set_cancelled(r.cancelled);
  s->set_created_at(r.created_at);
  // The spec was stored by this server as protobuf JSON; unknown fields from
  // a newer server are ignored rather than failing the whole call.
  google::protobuf::util::JsonParseOptions o;
  o.ignore_unknown_fields = true;
  if (!google::protobuf::util::JsonStringToMessage(r.spec_json, s->mutable_spec(), o).ok())
    spdlog::warn("sweep {}: stored spec is not readable", r.id);
}

std::string read_file(const std::string& path, Status& err) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    err = Status::Io("cannot read '" + path + "'");
    return {};
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// gRPC answers a request whose bytes do not parse as the method's message
// (truncated, garbage, invalid UTF-8 in a string field) with INTERNAL and an
// empty message (proto3 has no required fields to name), or "No payload".
// Found by the hostile-input tests; principle 5 wants INVALID_ARGUMENT.
// Every INTERNAL of our own handlers carries a message, so the rewrite only
// ever touches gRPC's own parse failures.
class ParseErrorInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit ParseErrorInterceptor(std::string method) : method_(std::move(method)) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* m) override {
    if (m->QueryInterceptionHookPoint(grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      const grpc::Status s = m->GetSendStatus();
      if (s.error_code() == StatusCode::INTERNAL && (s.error_message().empty() || s.error_message() == "No payload")) {
        spdlog::warn("{}: a request that is not a valid protobuf message; answered INVALID_ARGUMENT", method_);
        m->ModifySendStatus(invalid("request: the bytes are not a valid message for " + method_ +
                                    " (truncated, garbage, or a string field that is not UTF-8); nothing was done"));
      }
    }
    m->Proceed();
  }

 private:
  std::string method_;
};

class ParseErrorInterceptorFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override {
    return new ParseErrorInterceptor(info->method() ? info->method() : "?");
  }
};

}  // namespace

// Shared by both services: the store, the queue, auth and shutdown state.
struct Core {
  Store& store;
  ServerOptions opt;
  bool tokens_required = false;
  Queue queue;
  std::mutex stop_mu;
  std::condition_variable stop_cv;
  bool stopping = false;
  std::atomic<int> watch_streams{0};
  const UnixListener* unix_listener = nullptr;  // set when listening on a plaintext unix: socket

  Core(Store& s, ServerOptions o, bool req) : store(s), opt(std::move(o)), tokens_required(req), queue(s, opt.queue) {}

  // The caller's identity from `authorization: Bearer <token>`. Tokens are
  // never logged; a failed check logs only the peer.
  grpc::Status authenticate(ServerContext* ctx, Identity& out) {
    const auto& md = ctx->client_metadata();
    auto it = md.find("authorization");
    std::string header;
    if (it != md.end()) header.assign(it->second.data(), it->second.size());
    if (spdlog::should_log(spdlog::level::trace)) {
      // Metadata keys and sizes only: a value may be a credential.
      std::string keys;
      for (const auto& [k, v] : md) keys += fmt::format(" {}({} bytes)", std::string_view(k.data(), k.size()), v.size());
      spdlog::trace("rpc from {}: metadata{}", ctx->peer(), keys);
    }
    auto tok = bearer_token(header);
    if (!tok.ok()) return {StatusCode::UNAUTHENTICATED, tok.status().message()};
    if (tok->empty()) {
      if (tokens_required)
        return {StatusCode::UNAUTHENTICATED,
                "this server requires a token: send metadata 'authorization: Bearer <token>' (create one with "
                "`granlab-server token add NAME`)"};
      if (auto s = local_peer(ctx); !s.ok()) return s;
      auto local = store.local_admin();
      if (!local.ok()) return to_grpc(local.status());
      out = *local;
      return grpc::Status::OK;
    }
    auto id = store.identify(*tok);
    if (!id.ok()) return to_grpc(id.status());
    if (!*id) {
      spdlog::warn("rejected an unknown token from {}", ctx->peer());
      return {StatusCode::UNAUTHENTICATED, "unknown or revoked token"};
    }
    out = **id;
    spdlog::debug("rpc from {}: token of '{}' ({})", ctx->peer(), out.name, role_name(out.role));
    return grpc::Status::OK;
  }

  // A tokenless caller on a unix socket is the admin only if it runs as the
  // admin uid: the socket file's permissions may let other users in.
  grpc::Status local_peer(ServerContext* ctx) const {
    if (!unix_listener) return grpc::Status::OK;
    const long long want = opt.local_admin_uid >= 0 ? opt.local_admin_uid : static_cast<long long>(::geteuid());
    const auto uid = unix_listener->peer_uid(ctx->peer());
    if (uid && static_cast<long long>(*uid) == want) return grpc::Status::OK;
    spdlog::warn("refused a tokenless call on the unix socket from uid {} (only uid {} may call without a token)",
                 uid ? std::to_string(*uid) : "unknown", want);
    return {StatusCode::UNAUTHENTICATED,
            "a token is required: only uid " + std::to_string(want) +
                " may call this unix socket without one (send 'authorization: Bearer <token>')"};
  }

  grpc::Status user(ServerContext* ctx, Identity& out) {
    grpc::Status s = authenticate(ctx, out);
    if (!s.ok()) return s;
    if (out.role == Role::kWorker)
      return denied("a worker token cannot call the user service (granlab.v1.Granlab); use a user token");
    return grpc::Status::OK;
  }

  // Worker RPCs: worker tokens, and admins (so a worker started by hand on a
  // loopback server needs no token).
  grpc::Status worker(ServerContext* ctx, Identity& out) {
    grpc::Status s = authenticate(ctx, out);
    if (!s.ok()) return s;
    if (out.role == Role::kUser)
      return denied("a user token cannot call the worker service (granlab.v1.Worker); use a worker token "
                    "(`granlab-server token add NAME --worker`)");
    return grpc::Status::OK;
  }

  // The sweep, if it exists and the caller may see it.
  grpc::Status visible_sweep(const Identity& who, std::int64_t id, SweepRow& out) {
    if (auto s = positive_id("sweep_id", id); !s.ok()) return s;
    auto r = store.get_sweep(id);
    if (!r.ok()) return to_grpc(r.status());
    if (!*r) return not_found("sweep " + std::to_string(id) + " does not exist");
    if (!who.is_admin() && (*r)->owner_id != who.user_id)
      return denied("sweep " + std::to_string(id) + " belongs to another user");
    out = **r;
    return grpc::Status::OK;
  }

  grpc::Status visible_job(const Identity& who, std::int64_t id, JobRow& out) {
    if (auto s = positive_id("job_id", id); !s.ok()) return s;
    auto r = store.get_job(id);
    if (!r.ok()) return to_grpc(r.status());
    if (!*r) return not_found("job " + std::to_string(id) + " does not exist");
    if (!who.is_admin()) {
      auto sweeps = store.job_sweeps(id);
      if (!sweeps.ok()) return to_grpc(sweeps.status());
      auto mine = std::find_if(sweeps->begin(), sweeps->end(), [&](const auto& p) { return p.second == who.user_id; });
      if (mine == sweeps->end()) return denied("job " + std::to_string(id) + " belongs to another user's sweep");
      (*r)->sweep_id = mine->first;  // report the job under the caller's own sweep
    }
    out = **r;
    return grpc::Status::OK;
  }

  // Sleeps up to `s` seconds; false when the server is stopping.
  bool sleep(double s) {
    std::unique_lock<std::mutex> lk(stop_mu);
    stop_cv.wait_for(lk, std::chrono::duration<double>(s), [this] { return stopping; });
    return !stopping;
  }
};

class GranlabService final : public v1::Granlab::Service {
 public:
  explicit GranlabService(Core& c) : c_(c) {}

  grpc::Status SubmitSweep(ServerContext* ctx, const v1::SubmitSweepRequest* req,
                           v1::SubmitSweepResponse* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    if (!req->has_spec()) return invalid("spec: missing");
    const v1::SweepSpec& spec = req->spec();
    auto jobs = expand_sweep(spec, c_.opt.limits);
    if (!jobs.ok()) return to_grpc(jobs.status());
    std::string spec_json;
    google::protobuf::util::JsonPrintOptions jo;
    jo.preserve_proto_field_names = true;
    if (!google::protobuf::util::MessageToJsonString(spec, &spec_json, jo).ok())
      return {StatusCode::INTERNAL, "cannot render the spec as JSON"};
    auto r = c_.store.submit_sweep(who.user_id, spec.name(), spec_json, c_.opt.code_version, *jobs, wall_clock());
    if (!r.ok()) return to_grpc(r.status());
    spdlog::info("sweep {} '{}' by {}: {} jobs ({} known, {} requeued)", r->sweep_id, spec.name(), who.name, r->jobs,
                 r->known, r->revived);
    resp->set_sweep_id(r->sweep_id);
    resp->set_jobs(r->jobs);
    resp->set_known(r->known);
    return grpc::Status::OK;
  }

  grpc::Status GetSweep(ServerContext* ctx, const v1::GetSweepRequest* req, v1::Sweep* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    SweepRow row;
    if (auto s = c_.visible_sweep(who, req->sweep_id(), row); !s.ok()) return s;
    fill_sweep(row, resp);
    return grpc::Status::OK;
  }

  grpc::Status ListSweeps(ServerContext* ctx, const v1::ListSweepsRequest* req,
                          v1::ListSweepsResponse* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    if (req->all_users() && !who.is_admin()) return denied("all_users: only an admin may list other users' sweeps");
    auto rows = c_.store.list_sweeps(req->all_users() ? std::nullopt : std::optional<std::int64_t>(who.user_id));
    if (!rows.ok()) return to_grpc(rows.status());
    for (const SweepRow& r : *rows) fill_sweep(r, resp->add_sweeps());
    return grpc::Status::OK;
  }

  grpc::Status GetJob(ServerContext* ctx, const v1::GetJobRequest* req, v1::Job* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    JobRow row;
    if (auto s = c_.visible_job(who, req->job_id(), row); !s.ok()) return s;
    fill_job(row, resp);
    return grpc::Status::OK;
  }

  grpc::Status ListJobs(ServerContext* ctx, const v1::ListJobsRequest* req, v1::ListJobsResponse* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    if (!v1::JobStatus_IsValid(req->status()))
      return invalid("status = " + std::to_string(req->status()) + ": not a JobStatus value");
    if (req->sweep_id() < 0) return invalid("sweep_id = " + std::to_string(req->sweep_id()) + ": must be >= 0");
    JobFilter f;
    if (req->sweep_id() > 0) {
      SweepRow row;
      if (auto s = c_.visible_sweep(who, req->sweep_id(), row); !s.ok()) return s;
      f.sweep_id = req->sweep_id();
    } else if (!who.is_admin()) {
      f.owner_id = who.user_id;  // sweep_id 0: the caller's jobs; an admin's: every job
    }
    if (req->status() != v1::JOB_STATUS_UNSPECIFIED) f.status = static_cast<JobState>(req->status());
    auto rows = c_.store.list_jobs(f);
    if (!rows.ok()) return to_grpc(rows.status());
    for (const JobRow& r : *rows) fill_job(r, resp->add_jobs());
    return grpc::Status::OK;
  }

  grpc::Status Cancel(ServerContext* ctx, const v1::CancelRequest* req, v1::CancelResponse* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    if ((req->sweep_id() != 0) == (req->job_id() != 0))
      return invalid("sweep_id / job_id: set exactly one of the two");
    Result<int> n = 0;
    if (req->sweep_id() != 0) {
      SweepRow row;
      if (auto s = c_.visible_sweep(who, req->sweep_id(), row); !s.ok()) return s;
      n = c_.store.cancel_sweep(req->sweep_id(), who.name, wall_clock());
    } else {
      JobRow row;
      if (auto s = c_.visible_job(who, req->job_id(), row); !s.ok()) return s;
      const auto owner = who.is_admin() ? std::nullopt : std::optional<std::int64_t>(who.user_id);
      n = c_.store.cancel_job(req->job_id(), owner, who.name, wall_clock());
    }
    if (!n.ok()) return to_grpc(n.status());
    spdlog::info("{} cancelled {} job(s) of {} {}", who.name, *n, req->sweep_id() ? "sweep" : "job",
                 req->sweep_id() ? req->sweep_id() : req->job_id());
    resp->set_cancelled(*n);
    return grpc::Status::OK;
  }

  // Polls the store and sends what changed: the first event carries every
  // job, later ones the jobs whose changed_seq moved, at most kChunk jobs per
  // event (a 10,000-job sweep would otherwise exceed a client's default 4 MiB
  // message limit). Ends with finished = true once nothing is queued or
  // running. The sweep is read before the jobs, so when it says "finished"
  // every job's final change is in the job list read after it.
  grpc::Status Watch(ServerContext* ctx, const v1::WatchRequest* req,
                     grpc::ServerWriter<v1::WatchEvent>* writer) override {
    constexpr size_t kChunk = 500;
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    SweepRow sweep;
    if (auto s = c_.visible_sweep(who, req->sweep_id(), sweep); !s.ok()) return s;
    // Admission: a bounded number of streams; the extra one is refused, not queued.
    struct Slot {
      std::atomic<int>& n;
      ~Slot() { --n; }
    } slot{c_.watch_streams};
    if (const int n = ++c_.watch_streams; n > c_.opt.max_watch_streams) {
      spdlog::warn("watch of sweep {} by {} refused: {} streams open (--max-watches {})", req->sweep_id(), who.name,
                   n - 1, c_.opt.max_watch_streams);
      return {StatusCode::RESOURCE_EXHAUSTED,
              "the server already serves " + std::to_string(c_.opt.max_watch_streams) +
                  " watch streams (--max-watches); retry later, or poll GetSweep"};
    }
    std::int64_t seen = 0;
    bool first = true;
    for (;;) {
      if (ctx->IsCancelled()) return {StatusCode::CANCELLED, "watch cancelled by the client"};
      auto sw = c_.store.get_sweep(req->sweep_id());
      if (!sw.ok()) return to_grpc(sw.status());
      if (!*sw) return not_found("sweep " + std::to_string(req->sweep_id()) + " no longer exists");
      auto jobs = c_.store.list_jobs({req->sweep_id(), std::nullopt, std::nullopt, seen});
      if (!jobs.ok()) return to_grpc(jobs.status());
      const bool finished = (*sw)->queued + (*sw)->running == 0;
      if (first || !jobs->empty() || finished) {
        size_t i = 0;
        do {
          v1::WatchEvent ev;
          fill_sweep(**sw, ev.mutable_sweep());
          const size_t end = std::min(jobs->size(), i + kChunk);
          for (; i < end; ++i) {
            fill_job((*jobs)[i], ev.add_jobs());
            seen = std::max(seen, (*jobs)[i].changed_seq);
          }
          ev.set_finished(finished && i == jobs->size());
          if (!writer->Write(ev)) return {StatusCode::CANCELLED, "watch stream closed by the client"};
        } while (i < jobs->size());
      }
      if (finished) return grpc::Status::OK;
      first = false;
      if (!c_.sleep(c_.opt.watch_poll_s)) return {StatusCode::UNAVAILABLE, "server is shutting down"};
    }
  }

  grpc::Status GetTable(ServerContext* ctx, const v1::GetTableRequest* req, v1::Table* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    const std::string& t = req->table();
    if (t != "mohr" && t != "bulk" && t != "cycles" && t != "states")
      return invalid("table = '" + t.substr(0, 64) + "': must be one of " + kTableNames);
    if ((req->sweep_id() != 0) == (req->job_id() != 0)) return invalid("sweep_id / job_id: set exactly one of the two");
    if (req->sweep_id() != 0) {
      SweepRow row;
      if (auto s = c_.visible_sweep(who, req->sweep_id(), row); !s.ok()) return s;
    } else {
      JobRow row;
      if (auto s = c_.visible_job(who, req->job_id(), row); !s.ok()) return s;
    }
    auto data = build_table(c_.store, t, req->sweep_id(), req->job_id());
    if (!data.ok()) return to_grpc(data.status());
    for (const auto& c : data->columns) resp->add_columns(c);
    for (const auto& r : data->rows) {
      auto* row = resp->add_rows();
      for (const auto& cell : r) row->add_cells(cell);
    }
    return grpc::Status::OK;
  }

  grpc::Status GetRows(ServerContext* ctx, const v1::GetRowsRequest* req, v1::GetRowsResponse* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    const std::string& k = req->kind();
    if (k != "state" && k != "cycle" && k != "snapshot" && k != "job")
      return invalid("kind = '" + k.substr(0, 32) + "': must be state, cycle, snapshot or job");
    if (req->index() < -1) return invalid("index = " + std::to_string(req->index()) + ": must be >= -1");
    JobRow row;
    if (auto s = c_.visible_job(who, req->job_id(), row); !s.ok()) return s;
    auto rows = c_.store.json_rows(req->job_id(), k, req->index());
    if (!rows.ok()) return to_grpc(rows.status());
    if (req->index() >= 0 && k != "job" && rows->empty())
      return not_found("job " + std::to_string(req->job_id()) + " has no " + k + " row with index " +
                       std::to_string(req->index()));
    for (const auto& r : *rows) {
      auto* out = resp->add_rows();
      out->set_index(r.index);
      out->set_cycle(r.cycle);
      out->set_label(r.label);
      out->set_json(r.json);
    }
    return grpc::Status::OK;
  }

 private:
  Core& c_;
};

class WorkerService final : public v1::Worker::Service {
 public:
  explicit WorkerService(Core& c) : c_(c) {}

  grpc::Status Lease(ServerContext* ctx, const v1::LeaseRequest* req, v1::LeaseResponse* resp) override {
    Identity who;
    if (auto s = c_.worker(ctx, who); !s.ok()) return s;
    auto g = c_.queue.lease(req->worker_host(), req->worker_id(), who.name);
    if (!g.ok()) return to_grpc(g.status());
    resp->set_lease_seconds(c_.opt.queue.lease_seconds);
    if (!g->has_job) return grpc::Status::OK;
    spdlog::info("job {} leased to host '{}' (credential {}){}", g->job_id, req->worker_host(), who.name,
                 g->checkpoint.empty() ? std::string()
                                       : fmt::format(", resuming at state {}", g->next_index));
    resp->set_has_job(true);
    resp->set_job_id(g->job_id);
    resp->set_lease_id(g->lease_id);
    resp->set_scene_json(g->scene_json);
    resp->set_checkpoint(std::move(g->checkpoint));
    resp->set_next_index(g->next_index);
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

  grpc::Status UploadCheckpoint(ServerContext* ctx, const v1::CheckpointRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    return to_grpc(c_.queue.checkpoint(req->job_id(), req->lease_id(), req->next_index(), req->data()));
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
    if (st.ok()) spdlog::warn("job {} failed: {}", req->job_id(), req->error().substr(0, 500));
    return to_grpc(st);
  }

  grpc::Status Release(ServerContext* ctx, const v1::ReleaseRequest* req, v1::ReportResponse*) override {
    Identity who;
    if (auto s = check(ctx, who, req->job_id()); !s.ok()) return s;
    if (req->reason().size() > 200) return to_grpc(Status::InvalidArgument("reason: more than 200 bytes"));
    Status st = c_.queue.release(req->job_id(), req->lease_id());
    if (st.ok())
      spdlog::info("job {} released by its worker ({}): queued again from its checkpoint", req->job_id(),
                   req->reason().empty() ? "no reason given" : req->reason());
    return to_grpc(st);
  }

 private:
  grpc::Status check(ServerContext* ctx, Identity& who, std::int64_t job_id) {
    if (auto s = c_.worker(ctx, who); !s.ok()) return s;
    return positive_id("job_id", job_id);
  }
  Core& c_;
};

struct Server::Impl {
  std::unique_ptr<Core> core;
  std::unique_ptr<GranlabService> user_svc;
  std::unique_ptr<WorkerService> worker_svc;
  std::unique_ptr<grpc::Server> server;
  // After `server`, so it is destroyed first: its accept thread feeds the server.
  std::unique_ptr<UnixListener> unix_listener;
  int port = 0, local_port = 0;
  std::once_flag shutdown_once;
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Server::~Server() { shutdown(0.5); }

int Server::port() const { return impl_->port; }
int Server::local_port() const { return impl_->local_port ? impl_->local_port : impl_->port; }
bool Server::tokens_required() const { return impl_->core->tokens_required; }
Queue& Server::queue() { return impl_->core->queue; }

Result<std::unique_ptr<Server>> Server::start(Store& store, ServerOptions opt) {
  const bool tls = !opt.tls_cert_file.empty() || !opt.tls_key_file.empty();
  if (tls && (opt.tls_cert_file.empty() || opt.tls_key_file.empty()))
    return Status::InvalidArgument("--tls-cert and --tls-key: give both or neither");
  auto required = check_listen_policy(opt.listen, tls, opt.auth);
  if (!required.ok()) return required.status();
  if (opt.queue.lease_seconds < 1 || opt.queue.lease_seconds > 86400)
    return Status::InvalidArgument("--lease-seconds = " + std::to_string(opt.queue.lease_seconds) +
                                   ": must be in [1, 86400]");
  if (opt.queue.max_attempts < 1 || opt.queue.max_attempts > 1000)
    return Status::InvalidArgument("--max-attempts = " + std::to_string(opt.queue.max_attempts) +
                                   ": must be in [1, 1000]");
  if (opt.max_watch_streams < 1)
    return Status::InvalidArgument("--max-watches = " + std::to_string(opt.max_watch_streams) + ": must be >= 1");
  if (opt.limits.max_jobs < 1)
    return Status::InvalidArgument("--max-jobs-per-sweep = " + std::to_string(opt.limits.max_jobs) + ": must be >= 1");

  std::shared_ptr<grpc::ServerCredentials> creds;
  if (tls) {
    Status err;
    grpc::SslServerCredentialsOptions so;
    grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
    pair.private_key = read_file(opt.tls_key_file, err);
    pair.cert_chain = read_file(opt.tls_cert_file, err);
    if (!err.ok()) return Status::Io("TLS: " + err.message());
    so.pem_key_cert_pairs.push_back(std::move(pair));
    creds = grpc::SslServerCredentials(so);
  } else {
    creds = grpc::InsecureServerCredentials();
  }

  auto impl = std::make_unique<Impl>();
  impl->core = std::make_unique<Core>(store, opt, *required);
  impl->user_svc = std::make_unique<GranlabService>(*impl->core);
  impl->worker_svc = std::make_unique<WorkerService>(*impl->core);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::ServerBuilder b;
  if (opt.listen.starts_with("unix:") && !tls) {
    auto l = UnixListener::bind(opt.listen);
    if (!l.ok()) return l.status();
    impl->unix_listener = std::move(l).value();
    impl->core->unix_listener = impl->unix_listener.get();
    impl->port = 1;  // what gRPC reports for a bound unix socket
  } else {
    b.AddListeningPort(opt.listen, creds, &impl->port);
  }
  if (tls && opt.local_plaintext_port)
    b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &impl->local_port);
  {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
    interceptors.push_back(std::make_unique<ParseErrorInterceptorFactory>());
    b.experimental().SetInterceptorCreators(std::move(interceptors));
  }
  b.RegisterService(impl->user_svc.get());
  b.RegisterService(impl->worker_svc.get());
  // Checkpoints may be up to max_checkpoint_bytes; leave room for the framing.
  b.SetMaxReceiveMessageSize(static_cast<int>(opt.queue.max_checkpoint_bytes + (16u << 20)));
  impl->server = b.BuildAndStart();
  if (!impl->server || impl->port == 0 || (tls && opt.local_plaintext_port && impl->local_port == 0))
    return Status::Io("cannot listen on '" + opt.listen + "' (address in use, or not an address of this machine?)");
  if (impl->unix_listener) impl->unix_listener->start(impl->server.get());
  if (auto n = store.extend_running_leases(wall_clock() + opt.queue.lease_seconds); n.ok() && *n > 0)
    spdlog::info("{} job(s) were running before this start; their workers have {} s to heartbeat", *n,
                 opt.queue.lease_seconds);
  impl->core->queue.start_reaper();
  spdlog::info("listening on {} (port {}), {}, tokens {}", opt.listen, impl->port, tls ? "TLS" : "plaintext",
               *required ? "required" : "optional on loopback (none = admin 'local')");
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

void Server::shutdown(double grace_s) {
  std::call_once(impl_->shutdown_once, [&] {
    {
      std::lock_guard<std::mutex> lk(impl_->core->stop_mu);
      impl_->core->stopping = true;
    }
    impl_->core->stop_cv.notify_all();  // Watch loops return at once
    if (impl_->unix_listener) impl_->unix_listener->stop();
    impl_->server->Shutdown(std::chrono::system_clock::now() +
                            std::chrono::milliseconds(static_cast<int>(grace_s * 1000)));
    impl_->core->queue.stop_reaper();
  });
}

void Server::wait() { impl_->server->Wait(); }

}  // namespace granlab::server
