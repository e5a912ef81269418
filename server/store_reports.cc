// ReportStore: rows through group commit, checkpoints, complete and fail.
#include "server/store_reports.h"

#include <algorithm>
#include <chrono>
#include <type_traits>

#include "server/sqlite.h"
#include "server/store_internal.h"

namespace granlab::server {

namespace {

// Finds a re-sent row by (job_id, key).
constexpr const char* kStateStored = "SELECT 1 FROM states WHERE job_id = ? AND idx = ?";
constexpr const char* kCycleStored = "SELECT 1 FROM cycles WHERE job_id = ? AND cycle = ?";
constexpr const char* kSnapshotStored = "SELECT 1 FROM snapshots WHERE job_id = ? AND idx = ?";

constexpr const char* kInsertState =
    "INSERT INTO states(job_id, idx, cycle, phase, eps_yy, sigma_yy_mpa, sigma_xx_mpa, "
    "sigma_xx_lw_mpa, coordination, coordination_no_rattlers, porosity, entropy, "
    "mean_overlap, max_overlap, steps, converged, wall_s, json, seq) "
    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)";
constexpr const char* kInsertCycle =
    "INSERT INTO cycles(job_id, cycle, mu_m, cohesion_mpa, mu_m_c0, k_final_mpa, k0_mpa, "
    "a_mpa, alpha, coordination, porosity, entropy, complete, stationary, json, seq) "
    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)";

}  // namespace

std::int64_t ReportRow::key() const {
  return std::visit(
      [](const auto& c) -> std::int64_t {
        if constexpr (std::is_same_v<std::decay_t<decltype(c)>, CycleColumns>) return c.cycle;
        else return c.idx;
      },
      columns);
}

std::string ReportRow::what() const {
  const std::string k = std::to_string(key());
  if (std::holds_alternative<StateColumns>(columns)) return "state " + k;
  if (std::holds_alternative<CycleColumns>(columns)) return "cycle " + k;
  return "snapshot of state " + k;
}

Status ReportStore::report_batch(std::int64_t job_id, std::int64_t lease_id, const std::vector<ReportRow>& rows) {
  PendingBatch me{job_id, lease_id, &rows, Status::Ok()};
  std::unique_lock<std::mutex> lk(group_mu_);
  group_queue_.push_back(&me);
  while (!me.done) {
    if (group_leader_) {
      group_cv_.wait(lk);
      continue;
    }
    // Lead: take everything queued so far (this batch among it) and commit
    // it as one group; batches queued meanwhile go with the next leader.
    group_leader_ = true;
    std::vector<PendingBatch*> group;
    group.swap(group_queue_);
    lk.unlock();
    commit_group(group);
    lk.lock();
    for (PendingBatch* b : group) b->done = true;
    group_leader_ = false;
    group_cv_.notify_all();
  }
  return me.result;
}

GroupCommitStats ReportStore::group_commit_stats() {
  std::lock_guard<std::mutex> lk(group_mu_);
  return group_stats_;
}

void ReportStore::commit_group(const std::vector<PendingBatch*>& group) {
  const auto t0 = std::chrono::steady_clock::now();
  Database::Writer w = db_.write();
  Db& db = w.db();
  auto everyone = [&](const Status& st) {
    for (PendingBatch* b : group)
      if (b->result.ok()) b->result = st;
  };
  auto txn = Txn::begin(db);
  if (!txn.ok()) return everyone(txn.status());
  std::int64_t rows = 0;
  for (PendingBatch* b : group) {
    if (Status st = db.exec("SAVEPOINT batch"); !st.ok()) return everyone(st);
    b->result = store_batch(w, *b);
    // A refused batch is undone alone; the others of the group stay.
    if (!b->result.ok() && !db.exec("ROLLBACK TO batch").ok()) return everyone(b->result);
    if (Status st = db.exec("RELEASE batch"); !st.ok()) return everyone(st);
    if (b->result.ok()) rows += static_cast<std::int64_t>(b->rows->size());
  }
  if (Status st = (*txn)->commit(); !st.ok()) {
    // Nothing of the group is stored: every batch gets the commit's error
    // (the refused ones keep their own) and its worker sends it again.
    for (PendingBatch* b : group)
      if (b->result.ok()) b->result = st;
    return;
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::lock_guard<std::mutex> g(group_mu_);
  ++group_stats_.commits;
  group_stats_.batches += static_cast<std::int64_t>(group.size());
  group_stats_.rows += rows;
  group_stats_.commit_s += s;
  group_stats_.max_commit_s = std::max(group_stats_.max_commit_s, s);
}

Status ReportStore::store_batch(Database::Writer& w, const PendingBatch& b) {
  GL_ASSIGN(const JobState status, check_lease(w, b.job_id, b.lease_id));
  const std::vector<ReportRow>& rows = *b.rows;
  JobDelta delta;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (Status st = store_row(w, b.job_id, status, rows[i], delta); !st.ok())
      return Status::WithCode(st.code(), (rows.size() > 1 ? "rows[" + std::to_string(i) + "] (" + rows[i].what() +
                                                                "): "
                                                          : std::string()) +
                                             st.message());
  }
  return update_job(w, b.job_id, delta);
}

// The job row's progress columns, once per batch: the new states' count and
// wall time, the latest state's cycle, strain and stress when it is later
// than the stored one (SET expressions all see the old row, so every CASE
// compares with the previous last_idx), and a new changed_seq for Watch.
Status ReportStore::update_job(Database::Writer& w, std::int64_t job_id, const JobDelta& d) {
  if (!d.changed) return Status::Ok();
  GL_ASSIGN(Stmt st, w.db().prepare(
                         "UPDATE jobs SET states_done = states_done + ?2, state_wall_s = state_wall_s + ?3,"
                         " last_cycle = CASE WHEN ?4 > last_idx THEN ?5 ELSE last_cycle END,"
                         " last_eps_yy = CASE WHEN ?4 > last_idx THEN ?6 ELSE last_eps_yy END,"
                         " last_sigma_yy_mpa = CASE WHEN ?4 > last_idx THEN ?7 ELSE last_sigma_yy_mpa END,"
                         " last_idx = MAX(last_idx, ?4), confirmed = 1, changed_seq = ?8 WHERE id = ?1"));
  const StateColumns none;
  const StateColumns& last = d.last ? *d.last : none;
  return st.bind_all(job_id, d.states, d.wall_s, d.last ? last.idx : std::int64_t{-1}, last.cycle, last.eps_yy,
                     last.sigma_yy_mpa, d.seq)
      .run();
}

Status ReportStore::store_row(Database::Writer& w, std::int64_t job_id, JobState status, const ReportRow& row,
                              JobDelta& delta) {
  const char* stored_sql = std::holds_alternative<StateColumns>(row.columns)   ? kStateStored
                           : std::holds_alternative<CycleColumns>(row.columns) ? kCycleStored
                                                                                : kSnapshotStored;
  GL_ASSIGN(Stmt st, w.db().prepare(stored_sql));
  GL_ASSIGN(bool dup, st.bind(1, job_id).bind(2, row.key()).step());
  if (dup) return Status::Ok();  // a retry of a stored row: acknowledge, change nothing
  // A retried report of a stored row is acknowledged (above); a new row for
  // a job that is no longer running is refused.
  if (status != JobState::kRunning) return job_not_running(job_id, status, "it takes no more reports");
  return std::visit(
      [&](const auto& c) -> Status {
        using C = std::decay_t<decltype(c)>;
        if constexpr (std::is_same_v<C, StateColumns>) return insert_state(w, job_id, c, *row.json, delta);
        else if constexpr (std::is_same_v<C, CycleColumns>) return insert_cycle(w, job_id, c, *row.json, delta);
        else return insert_snapshot(w, job_id, c, *row.json);
      },
      row.columns);
}

Status ReportStore::insert_state(Database::Writer& w, std::int64_t job_id, const StateColumns& c,
                                 const std::string& json, JobDelta& delta) {
  Db& db = w.db();
  const std::int64_t seq = w.next_seq();
  {
    GL_ASSIGN(Stmt st, db.prepare(kInsertState));
    GL_TRY(st.bind_all(job_id, c.idx, c.cycle, c.phase, c.eps_yy, c.sigma_yy_mpa, c.sigma_xx_mpa, c.sigma_xx_lw_mpa,
                       c.coordination, c.coordination_no_rattlers, c.porosity, c.entropy, c.mean_overlap,
                       c.max_overlap, c.steps, c.converged, c.wall_s, json, seq).run());
  }
  {
    GL_ASSIGN(Stmt st, db.prepare("INSERT INTO histograms(job_id, idx, kind, counts) VALUES (?, ?, ?, ?)"));
    GL_TRY(st.bind(1, job_id).bind(2, c.idx).bind(3, "angle").bind(4, c.angle_counts_json).run());
  }
  {
    GL_ASSIGN(Stmt st, db.prepare("INSERT INTO histograms(job_id, idx, kind, counts) VALUES (?, ?, ?, ?)"));
    GL_TRY(st.bind(1, job_id).bind(2, c.idx).bind(3, "overlap").bind(4, c.overlap_counts_json).run());
  }
  delta.changed = true;
  delta.seq = seq;
  ++delta.states;
  delta.wall_s += c.wall_s;
  if (!delta.last || c.idx > delta.last->idx) delta.last = &c;
  return Status::Ok();
}

Status ReportStore::insert_cycle(Database::Writer& w, std::int64_t job_id, const CycleColumns& c,
                                 const std::string& json, JobDelta& delta) {
  const std::int64_t seq = w.next_seq();
  GL_ASSIGN(Stmt st, w.db().prepare(kInsertCycle));
  GL_TRY(st.bind_all(job_id, c.cycle, c.mu_m, c.cohesion_mpa, c.mu_m_c0, c.k_final_mpa, c.k0_mpa, c.a_mpa, c.alpha,
                     c.coordination, c.porosity, c.entropy, c.complete, c.stationary, json, seq).run());
  delta.changed = true;
  delta.seq = seq;
  return Status::Ok();
}

Status ReportStore::insert_snapshot(Database::Writer& w, std::int64_t job_id, const SnapshotColumns& c,
                                    const std::string& json) {
  Db& db = w.db();
  {
    GL_ASSIGN(Stmt st, db.prepare("SELECT cycle FROM states WHERE job_id = ? AND idx = ?"));
    GL_ASSIGN(bool have, st.bind(1, job_id).bind(2, c.idx).step());
    if (!have)
      return Status::FailedPrecondition("snapshot of state " + std::to_string(c.idx) +
                                        ": that state is not stored; report it first");
    if (st.i64(0) != c.cycle)
      return Status::InvalidArgument("json: key 'cycle' = " + std::to_string(c.cycle) + " but state " +
                                     std::to_string(c.idx) + " is in cycle " + std::to_string(st.i64(0)));
  }
  GL_ASSIGN(Stmt st, db.prepare("INSERT INTO snapshots(job_id, idx, cycle, label, json, seq) VALUES (?, ?, ?, ?, ?, ?)"));
  return st.bind_all(job_id, c.idx, c.cycle, c.label, json, w.next_seq()).run();
}

Status ReportStore::store_checkpoint(std::int64_t job_id, std::int64_t lease_id, std::int64_t next_index,
                                     const std::string& data) {
  Database::Writer w = db_.write();
  Db& db = w.db();
  GL_ASSIGN(auto txn, Txn::begin(db));
  GL_ASSIGN(const JobState status, check_lease(w, job_id, lease_id));
  if (status != JobState::kRunning) return job_not_running(job_id, status, "it takes no checkpoint");
  {
    // A checkpoint promises that states 0..next_index-1 are stored: a resumed
    // run starts reporting at next_index. Refuse one that would leave a hole.
    GL_ASSIGN(Stmt st, db.prepare("SELECT COUNT(*) FROM states WHERE job_id = ? AND idx < ?"));
    GL_ASSIGN(bool row, st.bind(1, job_id).bind(2, next_index).step());
    const std::int64_t have = row ? st.i64(0) : 0;
    if (have != next_index)
      return Status::FailedPrecondition("checkpoint of job " + std::to_string(job_id) + " has next_index " +
                                        std::to_string(next_index) + " but only " + std::to_string(have) +
                                        " of states 0.." + std::to_string(next_index - 1) +
                                        " are stored; report every state before checkpointing");
  }
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "INSERT INTO checkpoints(job_id, next_index, data, seq, created_at) VALUES (?, ?, ?, ?, ?) "
                           "ON CONFLICT(job_id) DO UPDATE SET next_index = excluded.next_index, "
                           "data = excluded.data, seq = excluded.seq, created_at = excluded.created_at"));
    GL_TRY(st.bind(1, job_id).bind(2, next_index).bind_blob(3, data).bind(4, w.next_seq()).bind(5, w.now()).run());
  }
  return txn->commit();
}

Status ReportStore::complete(std::int64_t job_id, std::int64_t lease_id, const JobColumns& c,
                             const std::string& job_json, const std::string& profile_json) {
  Database::Writer w = db_.write();
  Db& db = w.db();
  GL_ASSIGN(auto txn, Txn::begin(db));
  GL_ASSIGN(const JobState status, check_lease(w, job_id, lease_id));
  if (status == JobState::kDone) return Status::Ok();  // a retried Complete
  if (status != JobState::kRunning) return job_not_running(job_id, status, "it cannot complete");
  {
    // Nothing is lost: the job row counts its states; all must be stored.
    GL_ASSIGN(Stmt st, db.prepare("SELECT COUNT(*) FROM states WHERE job_id = ?"));
    GL_ASSIGN(bool row, st.bind(1, job_id).step());
    const std::int64_t have = row ? st.i64(0) : 0;
    if (have != c.states)
      return Status::FailedPrecondition("job " + std::to_string(job_id) + ": the job row reports " +
                                        std::to_string(c.states) + " states but " + std::to_string(have) +
                                        " are stored; report every state before Complete");
  }
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "UPDATE jobs SET status = 'done', job_json = ?, profile_json = ?, limit_cycle = ?, "
                           "finished_at = ?, error = '', lease_expires = NULL, changed_seq = ? WHERE id = ?"));
    st.bind(1, job_json);
    if (profile_json.empty()) st.bind_null(2);
    else st.bind(2, profile_json);
    if (c.limit_cycle) st.bind(3, *c.limit_cycle);
    else st.bind_null(3);
    GL_TRY(st.bind(4, w.now()).bind(5, w.next_seq()).bind(6, job_id).run());
  }
  {
    // A finished job is never resumed; its checkpoint would only take space.
    GL_ASSIGN(Stmt st, db.prepare("DELETE FROM checkpoints WHERE job_id = ?"));
    GL_TRY(st.bind(1, job_id).run());
  }
  return txn->commit();
}

Status ReportStore::fail(std::int64_t job_id, std::int64_t lease_id, const std::string& error) {
  Database::Writer w = db_.write();
  Db& db = w.db();
  GL_ASSIGN(auto txn, Txn::begin(db));
  GL_ASSIGN(const JobState status, check_lease(w, job_id, lease_id));
  if (status == JobState::kFailed) return Status::Ok();  // a retried Fail
  if (status != JobState::kRunning) return job_not_running(job_id, status, "it cannot fail");
  GL_ASSIGN(Stmt st, db.prepare(
                         "UPDATE jobs SET status = 'failed', error = ?, finished_at = ?, lease_expires = NULL, "
                         "changed_seq = ? WHERE id = ?"));
  GL_TRY(st.bind(1, error).bind(2, w.now()).bind(3, w.next_seq()).bind(4, job_id).run());
  return txn->commit();
}
}  // namespace granlab::server
