// What a leased worker sends: state, cycle and snapshot rows, checkpoints,
// and the job's end (complete or fail). Every call checks the lease first.
#include <functional>
#include <mutex>

#include "server/sqlite.h"
#include "server/store.h"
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

Result<bool> Store::already_reported(std::int64_t job_id, std::int64_t lease_id, const char* stored_sql,
                                     std::int64_t key) {
  GL_ASSIGN(const JobState status, check_lease(job_id, lease_id));
  GL_ASSIGN(Stmt st, writer_->prepare(stored_sql));
  GL_ASSIGN(bool dup, st.bind(1, job_id).bind(2, key).step());
  if (dup) return true;
  // A retried report of a stored row is acknowledged (above); a new row for
  // a job that is no longer running is refused.
  if (status != JobState::kRunning) return job_not_running(job_id, status, "it takes no more reports");
  return false;
}

Status Store::report_row(std::int64_t job_id, std::int64_t lease_id, const char* stored_sql, std::int64_t key,
                         const std::function<Status(Db&)>& write) {
  std::lock_guard<std::mutex> lk(write_mu_);
  GL_ASSIGN(auto txn, Txn::begin(*writer_));
  GL_ASSIGN(bool dup, already_reported(job_id, lease_id, stored_sql, key));
  if (dup) return Status::Ok();  // a retry of a stored row: acknowledge, change nothing
  GL_TRY(write(*writer_));
  return txn->commit();
}

Status Store::report_state(std::int64_t job_id, std::int64_t lease_id, const StateColumns& c,
                           const std::string& json) {
  return report_row(job_id, lease_id, kStateStored, c.idx, [&](Db& db) -> Status {
    const std::int64_t seq = next_seq();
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
    {
      // SET expressions all see the old row, so every CASE compares with the
      // previous last_idx.
      GL_ASSIGN(Stmt st, db.prepare(
                             "UPDATE jobs SET states_done = states_done + 1, state_wall_s = state_wall_s + ?2,"
                             " last_cycle = CASE WHEN ?3 > last_idx THEN ?4 ELSE last_cycle END,"
                             " last_eps_yy = CASE WHEN ?3 > last_idx THEN ?5 ELSE last_eps_yy END,"
                             " last_sigma_yy_mpa = CASE WHEN ?3 > last_idx THEN ?6 ELSE last_sigma_yy_mpa END,"
                             " last_idx = MAX(last_idx, ?3), confirmed = 1, changed_seq = ?7 WHERE id = ?1"));
      GL_TRY(st.bind_all(job_id, c.wall_s, c.idx, c.cycle, c.eps_yy, c.sigma_yy_mpa, seq).run());
    }
    return Status::Ok();
  });
}

Status Store::report_cycle(std::int64_t job_id, std::int64_t lease_id, const CycleColumns& c,
                           const std::string& json) {
  return report_row(job_id, lease_id, kCycleStored, c.cycle, [&](Db& db) -> Status {
    const std::int64_t seq = next_seq();
    {
      GL_ASSIGN(Stmt st, db.prepare(kInsertCycle));
      GL_TRY(st.bind_all(job_id, c.cycle, c.mu_m, c.cohesion_mpa, c.mu_m_c0, c.k_final_mpa, c.k0_mpa, c.a_mpa, c.alpha,
                         c.coordination, c.porosity, c.entropy, c.complete, c.stationary, json, seq).run());
    }
    {
      GL_ASSIGN(Stmt st, db.prepare("UPDATE jobs SET confirmed = 1, changed_seq = ? WHERE id = ?"));
      GL_TRY(st.bind(1, seq).bind(2, job_id).run());
    }
    return Status::Ok();
  });
}

Status Store::report_snapshot(std::int64_t job_id, std::int64_t lease_id, const SnapshotColumns& c,
                              const std::string& json) {
  return report_row(job_id, lease_id, kSnapshotStored, c.idx, [&](Db& db) -> Status {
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
    {
      GL_ASSIGN(Stmt st,
                db.prepare("INSERT INTO snapshots(job_id, idx, cycle, label, json, seq) VALUES (?, ?, ?, ?, ?, ?)"));
      GL_TRY(st.bind_all(job_id, c.idx, c.cycle, c.label, json, next_seq()).run());
    }
    return Status::Ok();
  });
}

Status Store::store_checkpoint(std::int64_t job_id, std::int64_t lease_id, std::int64_t next_index,
                               const std::string& data, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  GL_ASSIGN(const JobState status, check_lease(job_id, lease_id));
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
    GL_TRY(st.bind(1, job_id).bind(2, next_index).bind_blob(3, data).bind(4, next_seq()).bind(5, now).run());
  }
  return txn->commit();
}

Status Store::complete(std::int64_t job_id, std::int64_t lease_id, const JobColumns& c, const std::string& job_json,
                       const std::string& profile_json, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  GL_ASSIGN(auto txn, Txn::begin(*writer_));
  GL_ASSIGN(const JobState status, check_lease(job_id, lease_id));
  if (status == JobState::kDone) return Status::Ok();  // a retried Complete
  if (status != JobState::kRunning) return job_not_running(job_id, status, "it cannot complete");
  {
    // Nothing is lost: the job row counts its states; all must be stored.
    GL_ASSIGN(Stmt st, writer_->prepare("SELECT COUNT(*) FROM states WHERE job_id = ?"));
    GL_ASSIGN(bool row, st.bind(1, job_id).step());
    const std::int64_t have = row ? st.i64(0) : 0;
    if (have != c.states)
      return Status::FailedPrecondition("job " + std::to_string(job_id) + ": the job row reports " +
                                        std::to_string(c.states) + " states but " + std::to_string(have) +
                                        " are stored; report every state before Complete");
  }
  {
    GL_ASSIGN(Stmt st, writer_->prepare(
                           "UPDATE jobs SET status = 'done', job_json = ?, profile_json = ?, limit_cycle = ?, "
                           "finished_at = ?, error = '', lease_expires = NULL, changed_seq = ? WHERE id = ?"));
    st.bind(1, job_json);
    if (profile_json.empty()) st.bind_null(2);
    else st.bind(2, profile_json);
    if (c.limit_cycle) st.bind(3, *c.limit_cycle);
    else st.bind_null(3);
    GL_TRY(st.bind(4, now).bind(5, next_seq()).bind(6, job_id).run());
  }
  {
    // A finished job is never resumed; its checkpoint would only take space.
    GL_ASSIGN(Stmt st, writer_->prepare("DELETE FROM checkpoints WHERE job_id = ?"));
    GL_TRY(st.bind(1, job_id).run());
  }
  return txn->commit();
}

Status Store::fail(std::int64_t job_id, std::int64_t lease_id, const std::string& error, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  GL_ASSIGN(auto txn, Txn::begin(*writer_));
  GL_ASSIGN(const JobState status, check_lease(job_id, lease_id));
  if (status == JobState::kFailed) return Status::Ok();  // a retried Fail
  if (status != JobState::kRunning) return job_not_running(job_id, status, "it cannot fail");
  GL_ASSIGN(Stmt st, writer_->prepare(
                         "UPDATE jobs SET status = 'failed', error = ?, finished_at = ?, lease_expires = NULL, "
                         "changed_seq = ? WHERE id = ?"));
  GL_TRY(st.bind(1, error).bind(2, now).bind(3, next_seq()).bind(4, job_id).run());
  return txn->commit();
}
}  // namespace granlab::server
