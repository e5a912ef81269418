// Status mapping, message fillers, and who a caller is and what it may see.
#include "server/rpc_core.h"

#include <charconv>

#include <google/protobuf/util/json_util.h>
#include <spdlog/spdlog.h>

#include <algorithm>

#include "server/sqlite.h"

#include <unistd.h>

namespace granlab::server::rpc {
namespace {
v1::JobStatus to_proto(JobState s) { return static_cast<v1::JobStatus>(static_cast<int>(s)); }
}  // namespace

// The gRPC code of each class (store_fault.h) is chosen for what a caller
// should do. Busy and full pass: UNAVAILABLE and RESOURCE_EXHAUSTED, retried
// by workers with no cap. A read-only, failing or unopenable store, and a
// bug, are INTERNAL, not UNAVAILABLE: they last until an administrator acts,
// so workers retry them only a few times (a remount may fix it at once)
// before giving up the call, instead of forever. Not FAILED_PRECONDITION
// either: to a worker that means "the lease is no longer yours". A damaged
// store is DATA_LOSS, gRPC's code for corruption; workers treat it as INTERNAL.
grpc::Status to_grpc(const Status& s) {
  if (s.ok()) return grpc::Status::OK;
  const ClientError e = client_error(s);
  switch (e.code) {
    case granlab::StatusCode::kInvalidArgument: return {StatusCode::INVALID_ARGUMENT, e.message};
    case granlab::StatusCode::kFailedPrecondition: return {StatusCode::FAILED_PRECONDITION, e.message};
    case granlab::StatusCode::kUnavailable: return {StatusCode::UNAVAILABLE, e.message};
    case granlab::StatusCode::kResourceExhausted: return {StatusCode::RESOURCE_EXHAUSTED, e.message};
    case granlab::StatusCode::kDataLoss: return {StatusCode::DATA_LOSS, e.message};
    default: return {StatusCode::INTERNAL, e.message};
  }
}

grpc::Status invalid(const std::string& m) { return {StatusCode::INVALID_ARGUMENT, m}; }
grpc::Status not_found(const std::string& m) { return {StatusCode::NOT_FOUND, m}; }
grpc::Status denied(const std::string& m) { return {StatusCode::PERMISSION_DENIED, m}; }

grpc::Status positive_id(const char* field, std::int64_t v) {
  if (v <= 0) return invalid(std::string(field) + " = " + std::to_string(v) + ": must be a positive id");
  return grpc::Status::OK;
}

grpc::Status read_page(const ServerOptions& opt, std::int32_t page_size, const std::string& token, PageRequest& out) {
  if (page_size < 0) return invalid("page_size = " + std::to_string(page_size) + ": must be >= 0 (0 = the server's)");
  out.max_rows = page_size == 0 ? opt.page_rows : std::min<std::size_t>(opt.page_rows, page_size);
  out.max_bytes = opt.page_bytes;
  if (token.empty()) return grpc::Status::OK;
  const auto bad = [&] { return invalid("page_token = '" + token.substr(0, 40) + "': not a token this server gave"); };
  const auto dot = token.find('.');
  const std::string a = token.substr(0, dot), b = dot == std::string::npos ? "" : token.substr(dot + 1);
  auto parse = [](const std::string& s, std::int64_t& v) {
    const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    return !s.empty() && ec == std::errc() && p == s.data() + s.size();
  };
  if (!parse(a, out.after1) || (dot != std::string::npos && !parse(b, out.after2))) return bad();
  return grpc::Status::OK;
}

std::string next_page_token(const PageEnd& end, bool two_keys) {
  if (!end.more) return "";
  return std::to_string(end.last1) + (two_keys ? "." + std::to_string(end.last2) : "");
}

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
  j->set_physics_version(r.physics_version);
  j->set_worker_build(r.worker_build);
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

grpc::Status Core::authenticate(ServerContext* ctx, Identity& out) {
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
  if (!tok.ok()) {
    auth_failures.record(ctx->peer(), "refused a malformed authorization header");
    return {StatusCode::UNAUTHENTICATED, tok.status().message()};
  }
  if (tok->empty()) {
    if (tokens_required) {
      auth_failures.record(ctx->peer(), "refused a call without a token");
      return {StatusCode::UNAUTHENTICATED,
              "this server requires a token: send metadata 'authorization: Bearer <token>' (create one with "
              "`granlab-server token add NAME`)"};
    }
    if (auto s = local_peer(ctx); !s.ok()) return s;
    auto local = store.tokens().local_admin();
    if (!local.ok()) return to_grpc(local.status());
    out = *local;
    return grpc::Status::OK;
  }
  auto id = store.tokens().identify(*tok);
  if (!id.ok()) return to_grpc(id.status());
  if (!*id) {
    auth_failures.record(ctx->peer(), "rejected an unknown token");
    return {StatusCode::UNAUTHENTICATED, "unknown or revoked token"};
  }
  out = **id;
  spdlog::debug("rpc from {}: token of '{}' ({})", ctx->peer(), out.name, role_name(out.role));
  return grpc::Status::OK;
}

grpc::Status Core::local_peer(ServerContext* ctx) const {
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

grpc::Status Core::user(ServerContext* ctx, Identity& out) {
  grpc::Status s = authenticate(ctx, out);
  if (!s.ok()) return s;
  if (out.role == Role::kWorker)
    return denied("a worker token cannot call the user service (granlab.v1.Granlab); use a user token");
  return grpc::Status::OK;
}

grpc::Status Core::worker(ServerContext* ctx, Identity& out) {
  grpc::Status s = authenticate(ctx, out);
  if (!s.ok()) return s;
  if (out.role == Role::kUser)
    return denied("a user token cannot call the worker service (granlab.v1.Worker); use a worker token "
                  "(`granlab-server token add NAME --worker`)");
  return grpc::Status::OK;
}

namespace {
// A row by its id: INVALID_ARGUMENT naming `field` unless the id is
// positive, NOT_FOUND naming `what` if no such row exists.
template <class Row, class Get>
grpc::Status lookup(const char* field, const char* what, std::int64_t id, Get get, std::optional<Row>& out) {
  if (auto s = positive_id(field, id); !s.ok()) return s;
  auto r = get(id);
  if (!r.ok()) return to_grpc(r.status());
  if (!*r) return not_found(std::string(what) + " " + std::to_string(id) + " does not exist");
  out = std::move(*r);
  return grpc::Status::OK;
}
}  // namespace

grpc::Status Core::visible_sweep(const Identity& who, std::int64_t id, SweepRow& out) {
  std::optional<SweepRow> r;
  auto get = [&](std::int64_t i) { return store.sweeps().get_sweep(i); };
  if (auto s = lookup("sweep_id", "sweep", id, get, r); !s.ok()) return s;
  if (!who.is_admin() && r->owner_id != who.user_id)
    return denied("sweep " + std::to_string(id) + " belongs to another user");
  out = *r;
  return grpc::Status::OK;
}

grpc::Status Core::visible_job(const Identity& who, std::int64_t id, JobRow& out) {
  std::optional<JobRow> r;
  auto get = [&](std::int64_t i) { return store.sweeps().get_job(i); };
  if (auto s = lookup("job_id", "job", id, get, r); !s.ok()) return s;
  if (!who.is_admin()) {
    auto sweeps = store.sweeps().job_sweeps(id);
    if (!sweeps.ok()) return to_grpc(sweeps.status());
    auto mine = std::find_if(sweeps->begin(), sweeps->end(), [&](const auto& p) { return p.second == who.user_id; });
    if (mine == sweeps->end()) return denied("job " + std::to_string(id) + " belongs to another user's sweep");
    r->sweep_id = mine->first;  // report the job under the caller's own sweep
  }
  out = *r;
  return grpc::Status::OK;
}

bool Core::sleep(double s) {
  std::unique_lock<std::mutex> lk(stop_mu);
  stop_cv.wait_for(lk, std::chrono::duration<double>(s), [this] { return stopping; });
  return !stopping;
}

}  // namespace granlab::server::rpc
