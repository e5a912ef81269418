#include "server/activity.h"

#include <algorithm>
#include <cstdio>

#include "server/store.h"

namespace granlab::server {

namespace {
constexpr double kKeepS = 3600;  // samples and workers older than this are dropped
}

void Activity::leased(const std::string& worker_id, std::int64_t job_id, double now) {
  std::lock_guard<std::mutex> lk(mu_);
  worker_seen_[worker_id] = now;
  if (job_id > 0) job_worker_[job_id] = worker_id;
}

void Activity::job_call(std::int64_t job_id, double now) {
  std::lock_guard<std::mutex> lk(mu_);
  auto it = job_worker_.find(job_id);
  // A job leased before this server started (a restart) has no known
  // worker; its job id stands for it.
  worker_seen_[it != job_worker_.end() ? it->second : "job " + std::to_string(job_id)] = now;
}

void Activity::sample(const GroupCommitStats& s, double now) {
  std::lock_guard<std::mutex> lk(mu_);
  samples_.push_back({now, s.rows, s.batches, s.commits, s.commit_s, s.max_commit_s});
  while (!samples_.empty() && samples_.front().t < now - kKeepS) samples_.pop_front();
  for (auto it = worker_seen_.begin(); it != worker_seen_.end();)
    it = it->second < now - kKeepS ? worker_seen_.erase(it) : std::next(it);
  if (job_worker_.size() > 100000) job_worker_.clear();  // bounded: only the worker count uses it
}

Result<OperatorView> Activity::view(Store& store, double now, double window_s) const {
  OperatorView v;
  v.window_s = window_s;
  {
    std::lock_guard<std::mutex> lk(mu_);
    for (const auto& [w, t] : worker_seen_) v.workers += t >= now - window_s;
    if (samples_.size() >= 2) {
      // The oldest sample inside the window (or the first one) to the newest.
      auto first = std::find_if(samples_.begin(), samples_.end(), [&](const Sample& s) { return s.t >= now - window_s; });
      if (first == samples_.end() || first == std::prev(samples_.end())) first = std::prev(samples_.end(), 2);
      const Sample& a = *first;
      const Sample& b = samples_.back();
      const double dt = std::max(1e-9, b.t - a.t);
      v.window_s = dt;
      v.rows_per_s = static_cast<double>(b.rows - a.rows) / dt;
      v.batches_per_s = static_cast<double>(b.batches - a.batches) / dt;
      v.commits_per_s = static_cast<double>(b.commits - a.commits) / dt;
      const auto commits = b.commits - a.commits;
      v.rows_per_commit = commits > 0 ? static_cast<double>(b.rows - a.rows) / static_cast<double>(commits) : 0;
      v.commit_mean_ms = commits > 0 ? 1e3 * (b.commit_s - a.commit_s) / static_cast<double>(commits) : 0;
      v.commit_max_ms = 1e3 * b.max_commit_s;
      v.writer_busy = (b.commit_s - a.commit_s) / dt;
    }
    if (!samples_.empty()) v.rows_total = samples_.back().rows;
  }
  GL_ASSIGN(TableData t, store.tables().query("SELECT status, COUNT(*) FROM jobs WHERE status IN ('queued', 'running') "
                                              "GROUP BY status"));
  for (const auto& r : t.rows) (r[0] == "queued" ? v.queued : v.running) = std::atoll(r[1].c_str());
  return v;
}

std::string Activity::line(const OperatorView& v) {
  char b[400];
  std::snprintf(b, sizeof b,
                "%d worker(s), %.0f rows/s in %.1f commits/s (%.0f rows each, mean %.1f ms, max %.1f ms since start, "
                "writer busy %.0f%%), queue %lld queued / %lld running (last %.0f s)",
                v.workers, v.rows_per_s, v.commits_per_s, v.rows_per_commit, v.commit_mean_ms, v.commit_max_ms,
                100 * v.writer_busy, static_cast<long long>(v.queued), static_cast<long long>(v.running), v.window_s);
  return b;
}

}  // namespace granlab::server
