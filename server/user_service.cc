// granlab.v1.Granlab, the users' service: submit, list, show, cancel,
// watch, tables and rows. Every method authenticates first and then checks
// that the caller may see the sweep or job it names.
#include <google/protobuf/util/json_util.h>
#include <spdlog/spdlog.h>

#include <algorithm>

#include "server/log_text.h"
#include "server/rpc_core.h"
#include "server/tables.h"

namespace granlab::server::rpc {
namespace {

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
    auto r = c_.store.sweeps().submit_sweep(who.user_id, spec.name(), spec_json, c_.opt.physics_version, *jobs);
    if (!r.ok()) return to_grpc(r.status());
    spdlog::info("sweep {} '{}' by {}: {} jobs ({} known, {} requeued)", r->sweep_id, log_text(spec.name()), who.name, r->jobs,
                 r->known, r->revived);
    resp->set_sweep_id(r->sweep_id);
    resp->set_jobs(r->jobs);
    resp->set_known(r->known);
    return grpc::Status::OK;
  }

  grpc::Status GetSweep(ServerContext* ctx, const v1::GetSweepRequest* req, v1::Sweep* resp) override {
    return get_one(ctx, req->sweep_id(), &Core::visible_sweep, &fill_sweep, resp);
  }

  grpc::Status ListSweeps(ServerContext* ctx, const v1::ListSweepsRequest* req,
                          v1::ListSweepsResponse* resp) override {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    if (req->all_users() && !who.is_admin()) return denied("all_users: only an admin may list other users' sweeps");
    PageRequest page;
    if (auto s = read_page(c_.opt, req->page_size(), req->page_token(), page); !s.ok()) return s;
    PageEnd end;
    auto rows = c_.store.sweeps().list_sweeps(
        req->all_users() ? std::nullopt : std::optional<std::int64_t>(who.user_id), page, &end);
    if (!rows.ok()) return to_grpc(rows.status());
    for (const SweepRow& r : *rows) fill_sweep(r, resp->add_sweeps());
    resp->set_next_page_token(next_page_token(end, false));
    return grpc::Status::OK;
  }

  grpc::Status GetJob(ServerContext* ctx, const v1::GetJobRequest* req, v1::Job* resp) override {
    return get_one(ctx, req->job_id(), &Core::visible_job, &fill_job, resp);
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
    PageRequest page;
    if (auto s = read_page(c_.opt, req->page_size(), req->page_token(), page); !s.ok()) return s;
    PageEnd end;
    auto rows = c_.store.sweeps().list_jobs(f, page, &end);
    if (!rows.ok()) return to_grpc(rows.status());
    for (const JobRow& r : *rows) fill_job(r, resp->add_jobs());
    resp->set_next_page_token(next_page_token(end, false));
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
      n = c_.store.sweeps().cancel_sweep(req->sweep_id(), who.name);
    } else {
      JobRow row;
      if (auto s = c_.visible_job(who, req->job_id(), row); !s.ok()) return s;
      const auto owner = who.is_admin() ? std::nullopt : std::optional<std::int64_t>(who.user_id);
      n = c_.store.sweeps().cancel_job(req->job_id(), owner, who.name);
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
    // Admission: a bounded number of streams, and of them per user; the extra
    // one is refused, not queued.
    struct Slot {
      Core& c;
      std::int64_t user;
      ~Slot() {
        --c.watch_streams;
        std::lock_guard lk(c.watch_mu);
        if (--c.watches_by_user[user] == 0) c.watches_by_user.erase(user);
      }
    } slot{c_, who.user_id};
    int mine = 0;
    {
      std::lock_guard lk(c_.watch_mu);
      mine = ++c_.watches_by_user[who.user_id];
    }
    const int n = ++c_.watch_streams;
    if (mine > c_.opt.max_watch_streams_per_user) {
      spdlog::warn("watch of sweep {} by {} refused: {} of their streams open (--max-watches-per-user {})",
                   req->sweep_id(), who.name, mine - 1, c_.opt.max_watch_streams_per_user);
      return {StatusCode::RESOURCE_EXHAUSTED,
              "you already have " + std::to_string(c_.opt.max_watch_streams_per_user) +
                  " watch streams open on this server (--max-watches-per-user); close one, or poll GetSweep"};
    }
    if (n > c_.opt.max_watch_streams) {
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
      auto sw = c_.store.sweeps().get_sweep(req->sweep_id());
      if (!sw.ok()) return to_grpc(sw.status());
      if (!*sw) return not_found("sweep " + std::to_string(req->sweep_id()) + " no longer exists");
      auto jobs = c_.store.sweeps().list_jobs({req->sweep_id(), std::nullopt, std::nullopt, seen});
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
    PageRequest page;
    if (auto s = read_page(c_.opt, req->page_size(), req->page_token(), page); !s.ok()) return s;
    auto data = build_table(c_.store, t, req->sweep_id(), req->job_id(), page);
    if (!data.ok()) return to_grpc(data.status());
    for (const auto& c : data->columns) resp->add_columns(c);
    for (const auto& r : data->rows) {
      auto* row = resp->add_rows();
      for (const auto& cell : r) row->add_cells(cell);
    }
    resp->set_next_page_token(next_page_token(data->end, true));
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
    PageRequest page;
    if (auto s = read_page(c_.opt, req->page_size(), req->page_token(), page); !s.ok()) return s;
    PageEnd end;
    auto rows = c_.store.tables().json_rows(req->job_id(), k, req->index(), page, &end);
    if (!rows.ok()) return to_grpc(rows.status());
    resp->set_next_page_token(next_page_token(end, false));
    if (req->index() >= 0 && k != "job" && rows->empty() && req->page_token().empty())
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
  // GetSweep, GetJob: one row the caller may see, by its id.
  template <class Row, class Msg>
  grpc::Status get_one(ServerContext* ctx, std::int64_t id,
                       grpc::Status (Core::*visible)(const Identity&, std::int64_t, Row&),
                       void (*fill)(const Row&, Msg*), Msg* resp) {
    Identity who;
    if (auto s = c_.user(ctx, who); !s.ok()) return s;
    Row row;
    if (auto s = (c_.*visible)(who, id, row); !s.ok()) return s;
    fill(row, resp);
    return grpc::Status::OK;
  }

  Core& c_;
};

}  // namespace

std::unique_ptr<grpc::Service> make_user_service(Core& core) { return std::make_unique<GranlabService>(core); }

}  // namespace granlab::server::rpc
