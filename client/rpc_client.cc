#include "client/rpc_client.h"

#include <chrono>
#include <climits>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>

#include "client/args.h"
#include "client/status_map.h"
#include "common/address.h"
#include "rpc/channel.h"

namespace granlab::cli {
namespace pb = granlab::v1;

Client::Client(const Connection& c) : conn_(c) {
  // gRPC's own log lines (handshake errors, ...) would duplicate our
  // messages; GRPC_VERBOSITY set by the user still wins.
  setenv("GRPC_VERBOSITY", "NONE", 0);
  // TLS is the connection's choice (resolve_connection): a CA file alone
  // does not turn it on here.
  auto made = rpc::channel_credentials(c.tls, c.tls ? c.ca_cert_path : "");
  if (!made.ok()) throw UsageError(made.status().message());
  std::shared_ptr<grpc::ChannelCredentials> creds = *made;
  // resolve_connection refused a clear-text token to a remote server
  // unless --insecure was given.
  if (!c.tls && !c.token.empty() && !is_loopback_address(c.server))
    std::cerr << "granlab: warning: --insecure: the token is sent to " << c.server << " without TLS\n";
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(INT_MAX);  // tables and exports can be large
  channel_ = grpc::CreateCustomChannel(c.server, creds, args);
  stub_ = pb::Granlab::NewStub(channel_);
}

std::unique_ptr<grpc::ClientContext> Client::context(double timeout_s) const {
  auto ctx = std::make_unique<grpc::ClientContext>();
  if (timeout_s > 0)
    ctx->set_deadline(std::chrono::system_clock::now() +
                      std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000)));
  if (!conn_.token.empty()) ctx->AddMetadata("authorization", "Bearer " + conn_.token);
  return ctx;
}

void Client::check(const grpc::Status& st) const {
  if (!st.ok())
    throw CommandError(exit_code_for_grpc(static_cast<int>(st.error_code())),
                       describe_failure(st, conn_.server, conn_.tls));
}

pb::Sweep Client::get_sweep(std::int64_t id) {
  pb::GetSweepRequest req;
  req.set_sweep_id(id);
  pb::Sweep out;
  check(stub_->GetSweep(unary().get(), req, &out));
  return out;
}

std::vector<pb::Job> Client::list_jobs(std::int64_t sweep_id) {
  pb::ListJobsRequest req;
  req.set_sweep_id(sweep_id);
  std::vector<pb::Job> out;
  check(for_each_page<pb::ListJobsResponse>(
      req, [&](const pb::ListJobsRequest& q, pb::ListJobsResponse& r) { return stub_->ListJobs(unary().get(), q, &r); },
      [&](const pb::ListJobsResponse& r) { out.insert(out.end(), r.jobs().begin(), r.jobs().end()); }));
  return out;
}

pb::Table Client::get_table(const std::string& table, std::int64_t sweep, std::int64_t job, double timeout_s) {
  pb::GetTableRequest req;
  req.set_table(table);
  req.set_sweep_id(sweep);
  req.set_job_id(job);
  pb::Table out;
  check(for_each_page<pb::Table>(
      req, [&](const pb::GetTableRequest& q, pb::Table& r) { return stub_->GetTable(context(timeout_s).get(), q, &r); },
      [&](const pb::Table& page) {
        if (out.columns().empty()) *out.mutable_columns() = page.columns();
        out.mutable_rows()->MergeFrom(page.rows());
      }));
  return out;
}

std::vector<pb::Row> Client::get_rows(std::int64_t job, const std::string& kind, std::int64_t index,
                                      double timeout_s) {
  pb::GetRowsRequest req;
  req.set_job_id(job);
  req.set_kind(kind);
  req.set_index(index);
  std::vector<pb::Row> out;
  check(for_each_page<pb::GetRowsResponse>(
      req,
      [&](const pb::GetRowsRequest& q, pb::GetRowsResponse& r) {
        return stub_->GetRows(context(timeout_s).get(), q, &r);
      },
      [&](const pb::GetRowsResponse& r) { out.insert(out.end(), r.rows().begin(), r.rows().end()); }));
  return out;
}

// ------------------------------------------------------------------ views

JobState state_of(pb::JobStatus s) {
  switch (s) {
    case pb::QUEUED: return JobState::kQueued;
    case pb::RUNNING: return JobState::kRunning;
    case pb::DONE: return JobState::kDone;
    case pb::FAILED: return JobState::kFailed;
    case pb::CANCELLED: return JobState::kCancelled;
    default: return JobState::kUnknown;
  }
}

SweepView view_of(const pb::Sweep& s) {
  SweepView v;
  v.id = s.id();
  v.name = s.name();
  v.jobs = s.jobs();
  v.queued = s.queued();
  v.running = s.running();
  v.done = s.done();
  v.failed = s.failed();
  v.cancelled = s.cancelled();
  return v;
}

JobView view_of(const pb::Job& j) {
  JobView v;
  v.id = j.id();
  v.state = state_of(j.status());
  v.cycle = j.cycle();
  v.cycles_planned = j.cycles_planned();
  v.states_done = j.states_done();
  v.eta_s = j.eta_s();
  v.wall_s = j.wall_s();
  v.param_list = job_params(j.scene_json());
  v.kind = job_kind(j.scene_json());
  v.params = job_params_label(j.scene_json());
  v.error = j.error();
  return v;
}

TextTable from_pb(const pb::Table& t) {
  TextTable out;
  out.columns.assign(t.columns().begin(), t.columns().end());
  for (const auto& r : t.rows()) out.rows.emplace_back(r.cells().begin(), r.cells().end());
  return out;
}

std::string first_line(const std::string& s, std::size_t max_len) {
  std::string l = s.substr(0, s.find('\n'));
  if (l.size() > max_len) l = l.substr(0, max_len - 3) + "...";
  return l;
}

}  // namespace granlab::cli
