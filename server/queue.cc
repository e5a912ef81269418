#include "server/queue.h"

#include <chrono>

#include <nlohmann/json.hpp>
#include <openssl/rand.h>
#include <spdlog/spdlog.h>

#include "server/records.h"

namespace granlab::server {

Queue::~Queue() { stop_reaper(); }

void Queue::start_reaper() {
  std::lock_guard<std::mutex> lk(reaper_mu_);
  if (reaper_.joinable()) return;
  stop_ = false;
  reaper_ = std::thread([this] { reaper_loop(); });
}

void Queue::stop_reaper() {
  {
    std::lock_guard<std::mutex> lk(reaper_mu_);
    stop_ = true;
  }
  reaper_cv_.notify_all();
  if (reaper_.joinable()) reaper_.join();
}

void Queue::reaper_loop() {
  std::unique_lock<std::mutex> lk(reaper_mu_);
  while (!stop_) {
    lk.unlock();
    auto r = expire_now();
    if (!r.ok()) spdlog::error("lease expiry pass failed: {}", r.status().message());
    lk.lock();
    reaper_cv_.wait_for(lk, std::chrono::duration<double>(opt_.reap_interval_s), [this] { return stop_; });
  }
}

Result<ExpiryResult> Queue::expire_now() {
  auto r = expire(db_.now());
  if (r.ok() && (r->requeued || r->failed))
    spdlog::warn("leases expired: {} job(s) requeued from their last checkpoint, {} failed after {} attempts",
                 r->requeued, r->failed, opt_.max_attempts);
  return r;
}

// A lease id is what lets a worker write a job's rows, so it comes from the
// operating system's CSPRNG (through OpenSSL): one id seen must not tell the
// next, as a seeded Mersenne Twister's would.
Result<std::int64_t> Queue::new_lease_id() {
  for (;;) {
    std::uint64_t bits = 0;
    if (RAND_bytes(reinterpret_cast<unsigned char*>(&bits), sizeof bits) != 1)
      return Status::Unavailable("lease: the random number generator failed; try again");
    // 63 bits: positive in an int64 (and in SQLite's INTEGER); never 0, which
    // is what an unset proto field reads as.
    const auto id = static_cast<std::int64_t>(bits >> 1);
    if (id != 0) return id;
  }
}

namespace {

// INVALID_ARGUMENT "FIELD: N bytes, at most LIMIT" for a field over its limit.
Status check_size(const char* field, const std::string& value, std::size_t limit) {
  if (value.size() <= limit) return Status::Ok();
  return Status::InvalidArgument(std::string(field) + ": " + std::to_string(value.size()) + " bytes, at most " +
                                 std::to_string(limit));
}

}  // namespace

Result<LeaseGrant> Queue::lease(const std::string& worker_host, const std::string& worker_id,
                                const std::string& leased_by, const std::string& physics_version,
                                const std::string& worker_build) {
  if (physics_version.empty())
    return Status::InvalidArgument("physics_version: empty; a worker says which physics it computes (granlab-worker "
                                   "sends its physics version, older workers their `git describe` as code_version) "
                                   "and is leased only jobs queued for it");
  GL_TRY(check_size("physics_version", physics_version, opt_.max_host_bytes));
  GL_TRY(check_size("code_version", worker_build, opt_.max_host_bytes));
  GL_TRY(check_size("worker_host", worker_host, opt_.max_host_bytes));
  GL_TRY(check_size("worker_id", worker_id, opt_.max_host_bytes));
  GL_ASSIGN(const std::int64_t lease_id, new_lease_id());
  return grant({worker_host, worker_id, leased_by, physics_version, worker_build}, lease_id);
}

namespace {

// One reported row checked and parsed into its columns.
Result<ReportRow> parse_row(const QueueOptions& opt, ReportKind kind, std::int64_t index, const std::string& json) {
  const size_t limit = kind == ReportKind::kSnapshot ? opt.max_snapshot_bytes : opt.max_report_bytes;
  GL_TRY(check_size("json", json, limit));
  if (index < 0) return Status::InvalidArgument("index = " + std::to_string(index) + ": must be >= 0");
  auto wrap = [&](auto parsed) -> Result<ReportRow> {
    if (!parsed.ok()) return Status::InvalidArgument("json: " + parsed.status().message());
    return ReportRow{std::move(*parsed), &json};
  };
  if (kind == ReportKind::kState) return wrap(parse_state_row(json, index));
  if (kind == ReportKind::kSnapshot) return wrap(parse_snapshot_row(json, index));
  return wrap(parse_cycle_row(json, index));
}

const char* kind_name(ReportKind k) {
  return k == ReportKind::kState ? "state" : k == ReportKind::kCycle ? "cycle" : "snapshot of state";
}

}  // namespace

Status Queue::report(std::int64_t job_id, std::int64_t lease_id, ReportKind kind, std::int64_t index,
                     const std::string& json) {
  GL_ASSIGN(ReportRow row, parse_row(opt_, kind, index, json));
  return reports_.report_batch(job_id, lease_id, {row});
}

Status Queue::report_batch(std::int64_t job_id, std::int64_t lease_id, const std::vector<BatchRow>& rows) {
  if (rows.empty()) return Status::InvalidArgument("rows: empty; a batch carries at least one row");
  if (rows.size() > opt_.max_batch_rows)
    return Status::InvalidArgument("rows: " + std::to_string(rows.size()) + " rows, at most " +
                                   std::to_string(opt_.max_batch_rows) + " in one batch");
  std::vector<ReportRow> parsed;
  parsed.reserve(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    auto r = parse_row(opt_, rows[i].kind, rows[i].index, *rows[i].json);
    if (!r.ok())
      return Status::WithCode(r.status().code(), "rows[" + std::to_string(i) + "] (" + kind_name(rows[i].kind) + " " +
                                                     std::to_string(rows[i].index) + "): " + r.status().message());
    parsed.push_back(std::move(*r));
  }
  return reports_.report_batch(job_id, lease_id, parsed);
}

Status Queue::checkpoint(std::int64_t job_id, std::int64_t lease_id, std::int64_t next_index,
                         const std::string& data) {
  if (data.empty()) return Status::InvalidArgument("data: the checkpoint is empty");
  if (data.size() > opt_.max_checkpoint_bytes)
    return Status::InvalidArgument("data: checkpoint of " + std::to_string(data.size()) + " bytes, at most " +
                                   std::to_string(opt_.max_checkpoint_bytes));
  if (next_index < 0) return Status::InvalidArgument("next_index = " + std::to_string(next_index) + ": must be >= 0");
  return reports_.store_checkpoint(job_id, lease_id, next_index, data);
}

Status Queue::complete(std::int64_t job_id, std::int64_t lease_id, const std::string& job_json,
                       const std::string& profile_json) {
  GL_TRY(check_size("job_json", job_json, opt_.max_report_bytes));
  GL_TRY(check_size("profile_json", profile_json, opt_.max_report_bytes));
  auto c = parse_job_row(job_json);
  if (!c.ok()) return Status::InvalidArgument("job_json: " + c.status().message());
  if (!profile_json.empty() && !nlohmann::json::accept(profile_json))
    return Status::InvalidArgument("profile_json: not valid JSON");
  return reports_.complete(job_id, lease_id, *c, job_json, profile_json);
}

Status Queue::fail(std::int64_t job_id, std::int64_t lease_id, const std::string& error) {
  GL_TRY(check_size("error", error, opt_.max_error_bytes));
  return reports_.fail(job_id, lease_id, error.empty() ? "worker reported a failure without a message" : error);
}

}  // namespace granlab::server
