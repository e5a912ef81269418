// The queue's lease SQL: grant, check, heartbeat, expiry, release, and the
// rewind of a job's rows to its checkpoint when it is queued again. The
// policy is described in queue.h, the checks of a worker's input are in
// queue.cc.
#include "server/queue.h"
#include "server/sqlite.h"
#include "server/store_internal.h"

namespace granlab::server {

namespace {

Status lease_error(std::int64_t job_id, std::int64_t lease_id, const std::string& status) {
  return Status::FailedPrecondition("lease " + std::to_string(lease_id) + " is not the current lease of job " +
                                    std::to_string(job_id) + " (the job is " + status +
                                    "; a lease that expired was given to another worker)");
}

}  // namespace

// Deletes a job's rows that the next run will reproduce: states at or past
// the checkpoint's next_index and anything stored after the checkpoint (a
// cycle row of a cycle the checkpoint does not include). Without a checkpoint
// the job restarts from scratch and every row goes. Then refreshes the job's
// cached progress columns.
Status rewind_to_checkpoint(Database::Writer& w, std::int64_t job_id) {
  Db& db = w.db();
  std::int64_t next_index = 0, ck_seq = -1;
  {
    GL_ASSIGN(Stmt st, db.prepare("SELECT next_index, seq FROM checkpoints WHERE job_id = ?"));
    GL_ASSIGN(bool row, st.bind(1, job_id).step());
    if (row) {
      next_index = st.i64(0);
      ck_seq = st.i64(1);
    }
  }
  {
    GL_ASSIGN(Stmt st, db.prepare("DELETE FROM states WHERE job_id = ?1 AND (idx >= ?2 OR seq > ?3)"));
    GL_TRY(st.bind(1, job_id).bind(2, next_index).bind(3, ck_seq).run());
  }
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "DELETE FROM histograms WHERE job_id = ?1 AND idx NOT IN "
                           "(SELECT idx FROM states WHERE job_id = ?1)"));
    GL_TRY(st.bind(1, job_id).run());
  }
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "DELETE FROM snapshots WHERE job_id = ?1 AND (seq > ?2 OR idx NOT IN "
                           "(SELECT idx FROM states WHERE job_id = ?1))"));
    GL_TRY(st.bind(1, job_id).bind(2, ck_seq).run());
  }
  {
    GL_ASSIGN(Stmt st, db.prepare("DELETE FROM cycles WHERE job_id = ?1 AND seq > ?2"));
    GL_TRY(st.bind(1, job_id).bind(2, ck_seq).run());
  }
  GL_ASSIGN(Stmt st, db.prepare(
                         "UPDATE jobs SET "
                         " states_done = (SELECT COUNT(*) FROM states WHERE job_id = ?1),"
                         " state_wall_s = COALESCE((SELECT SUM(wall_s) FROM states WHERE job_id = ?1), 0),"
                         " last_idx = COALESCE((SELECT MAX(idx) FROM states WHERE job_id = ?1), -1),"
                         " last_cycle = COALESCE((SELECT cycle FROM states WHERE job_id = ?1 ORDER BY idx DESC LIMIT 1), 0),"
                         " last_eps_yy = (SELECT eps_yy FROM states WHERE job_id = ?1 ORDER BY idx DESC LIMIT 1),"
                         " last_sigma_yy_mpa = (SELECT sigma_yy_mpa FROM states WHERE job_id = ?1 ORDER BY idx DESC LIMIT 1),"
                         " job_json = NULL, profile_json = NULL, limit_cycle = NULL "
                         "WHERE id = ?1"));
  return st.bind(1, job_id).run();
}

// Why a worker of `physics_version` gets no job although others are queued:
// the physics versions they were queued for, the most common first.
Result<std::string> Queue::no_work_for(Db& db, const std::string& physics_version) {
  GL_ASSIGN(Stmt st, db.prepare(
                         "SELECT physics_version, COUNT(*) AS n FROM jobs WHERE status = 'queued' "
                         "GROUP BY physics_version ORDER BY n DESC, physics_version LIMIT 4"));
  std::string versions;
  std::int64_t total = 0;
  int listed = 0;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    total += st.i64(1);
    if (++listed <= 3) versions += (versions.empty() ? "" : ", ") + st.text(0) + " (" + std::to_string(st.i64(1)) + ")";
    else versions += ", ...";
  }
  if (total == 0) return std::string();
  return "no work for physics version " + physics_version + ": the " + std::to_string(total) +
         " queued job(s) are of physics version(s) " + versions +
         "; run a worker built from sources and flags of that version (granlab-worker --version)";
}

// The grant of a job this worker holds but never confirmed (no heartbeat, no
// row): it asks again because the reply to its Lease was lost, and gets the
// same lease back.
Result<bool> Queue::lost_grant(Database::Writer& w, const Ask& ask, LeaseGrant& g) {
  if (ask.worker_id.empty()) return false;
  GL_ASSIGN(Stmt st, w.db().prepare(
                         "SELECT id, scene_json, attempts, lease_id FROM jobs WHERE status = 'running' AND "
                         "worker_id = ? AND leased_by = ? AND physics_version = ? AND confirmed = 0 "
                         "ORDER BY id LIMIT 1"));
  GL_ASSIGN(bool row, st.bind(1, ask.worker_id).bind(2, ask.leased_by).bind(3, ask.physics_version).step());
  if (!row) return false;
  g.job_id = st.i64(0);
  g.scene_json = st.text(1);
  g.attempts = static_cast<int>(st.i64(2));
  g.lease_id = st.i64(3);
  return true;
}

// The job's checkpoint: in the grant when it is at most `inline_bytes`, else
// only its size (the worker downloads it in chunks).
Status Queue::attach_checkpoint(Database::Writer& w, LeaseGrant& g, std::size_t inline_bytes) {
  GL_ASSIGN(Stmt st, w.db().prepare("SELECT next_index, length(data) FROM checkpoints WHERE job_id = ?"));
  GL_ASSIGN(bool row, st.bind(1, g.job_id).step());
  if (!row) return Status::Ok();
  g.next_index = st.i64(0);
  g.checkpoint_bytes = st.i64(1);
  if (static_cast<std::size_t>(g.checkpoint_bytes) > inline_bytes) return Status::Ok();
  GL_ASSIGN(Stmt data, w.db().prepare("SELECT data FROM checkpoints WHERE job_id = ?"));
  GL_ASSIGN(bool again, data.bind(1, g.job_id).step());
  if (again) g.checkpoint = data.blob(0);
  return Status::Ok();
}

Result<LeaseGrant> Queue::grant(const Ask& ask, std::int64_t lease_id) {
  Database::Writer w = db_.write();
  Db& db = w.db();
  const double now = w.now();
  const int lease_seconds = opt_.lease_seconds;
  GL_ASSIGN(auto txn, Txn::begin(db));
  LeaseGrant g;
  GL_ASSIGN(const bool again, lost_grant(w, ask, g));
  if (again) {
    GL_ASSIGN(Stmt st, db.prepare("UPDATE jobs SET lease_expires = ? WHERE id = ?"));
    GL_TRY(st.bind(1, now + lease_seconds).bind(2, g.job_id).run());
  } else {
    {
      GL_ASSIGN(Stmt st, db.prepare(
                             "SELECT id, scene_json, attempts FROM jobs WHERE status = 'queued' AND physics_version = ? "
                             "ORDER BY id LIMIT 1"));
      GL_ASSIGN(bool row, st.bind(1, ask.physics_version).step());
      if (!row) {  // nothing for this physics; the transaction rolls back (it changed nothing)
        GL_ASSIGN(g.no_work, no_work_for(db, ask.physics_version));
        return g;
      }
      g.job_id = st.i64(0);
      g.scene_json = st.text(1);
      g.attempts = static_cast<int>(st.i64(2));
    }
    GL_ASSIGN(Stmt st, db.prepare(
                           "UPDATE jobs SET status = 'running', lease_id = ?, lease_expires = ?, confirmed = 0, "
                           "worker_host = ?, worker_id = ?, leased_by = ?, started_at = COALESCE(started_at, ?), "
                           "changed_seq = ?, worker_build = ? WHERE id = ?"));
    GL_TRY(st.bind_all(lease_id, now + lease_seconds, ask.worker_host, ask.worker_id, ask.leased_by, now,
                       w.next_seq(), ask.worker_build, g.job_id)
               .run());
    g.lease_id = lease_id;
  }
  GL_TRY(attach_checkpoint(w, g, opt_.inline_checkpoint_bytes));
  GL_TRY(txn->commit());
  g.has_job = true;
  g.again = again;
  return g;
}

Result<std::string> Queue::leased_checkpoint(std::int64_t job_id, std::int64_t lease_id) {
  Database::Writer w = db_.write();
  GL_ASSIGN(const JobState status, check_lease(w, job_id, lease_id));
  if (status != JobState::kRunning) return job_not_running(job_id, status, "its checkpoint is not handed out");
  GL_ASSIGN(Stmt st, w.db().prepare("SELECT data FROM checkpoints WHERE job_id = ?"));
  GL_ASSIGN(bool row, st.bind(1, job_id).step());
  if (!row) return Status::FailedPrecondition("job " + std::to_string(job_id) + " has no checkpoint");
  return st.blob(0);
}

Result<JobState> check_lease(Database::Writer& w, std::int64_t job_id, std::int64_t lease_id) {
  GL_ASSIGN(Stmt st, w.db().prepare("SELECT status, lease_id, lease_expires FROM jobs WHERE id = ?"));
  GL_ASSIGN(bool row, st.bind(1, job_id).step());
  if (!row) return Status::FailedPrecondition("job " + std::to_string(job_id) + " does not exist");
  const std::string s = st.text(0);
  if (st.is_null(1) || st.i64(1) != lease_id) return lease_error(job_id, lease_id, s);
  // Expired but not reaped yet (the reaper looks every second): the lease is
  // over all the same, and a late heartbeat must not bring it back.
  if (s == "running" && !st.is_null(2) && st.f64(2) < w.now())
    return Status::FailedPrecondition("lease " + std::to_string(lease_id) + " of job " + std::to_string(job_id) +
                                      " expired " + std::to_string(static_cast<long long>(w.now() - st.f64(2))) +
                                      " s ago (no heartbeat within the lease); the job is queued again");
  return parse_job_state(s).value_or(JobState::kQueued);
}

Result<bool> Queue::heartbeat(std::int64_t job_id, std::int64_t lease_id) {
  Database::Writer w = db_.write();
  GL_ASSIGN(const JobState status, check_lease(w, job_id, lease_id));
  if (status == JobState::kCancelled) return true;
  if (status != JobState::kRunning) return job_not_running(job_id, status, "there is nothing to heartbeat");
  GL_ASSIGN(Stmt st, w.db().prepare("UPDATE jobs SET lease_expires = ?, confirmed = 1 WHERE id = ?"));
  GL_TRY(st.bind(1, w.now() + opt_.lease_seconds).bind(2, job_id).run());
  return false;
}

// Whether some running job's lease ended before `now`, as a reader sees it;
// nullopt if no reader could look (the write path then reports why).
std::optional<bool> Queue::any_lease_expired(double now) {
  auto rd = db_.read();
  if (!rd.ok()) return std::nullopt;
  auto st = rd->db().prepare("SELECT EXISTS (SELECT 1 FROM jobs WHERE status = 'running' AND "
                            "lease_expires IS NOT NULL AND lease_expires < ?)");
  if (!st.ok()) return std::nullopt;
  st->bind(1, now);
  auto row = st->step();
  if (!row.ok() || !*row) return std::nullopt;
  return st->i64(0) != 0;
}

Result<ExpiryResult> Queue::expire(double now) {
  // The reaper asks every second and nearly always finds nothing. Looking on
  // a reader first (WAL: it never waits for a writer) keeps such a pass out of
  // the one writer's queue, where it would hold a real write back for a busy
  // timeout whenever another process has the database locked.
  if (any_lease_expired(now) == false) return ExpiryResult{};
  const int max_attempts = opt_.max_attempts;
  Database::Writer w = db_.write();
  Db& db = w.db();
  GL_ASSIGN(auto txn, Txn::begin(db));
  struct Expired {
    std::int64_t id;
    int attempts, unheard;
    bool heard;
    std::string host;
  };
  std::vector<Expired> expired;
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "SELECT id, attempts, unheard_leases, confirmed, worker_host FROM jobs WHERE "
                           "status = 'running' AND lease_expires IS NOT NULL AND lease_expires < ? ORDER BY id"));
    st.bind(1, now);
    for (;;) {
      GL_ASSIGN(bool row, st.step());
      if (!row) break;
      expired.push_back({st.i64(0), static_cast<int>(st.i64(1)), static_cast<int>(st.i64(2)), st.i64(3) != 0,
                         st.text(4)});
    }
  }
  ExpiryResult res;
  for (const Expired& e : expired) {
    // A lease never confirmed by a heartbeat or a row (the worker heartbeats
    // as soon as it has the reply) most likely lost its reply: not the job's fault, so no attempt
    // is counted; a job that keeps ending so is failed all the same.
    const int attempts = e.attempts + (e.heard ? 1 : 0), unheard = e.unheard + (e.heard ? 0 : 1);
    const int max_unheard = kUnheardLeasesPerAttempt * max_attempts;
    const std::string why =
        e.heard ? "lease expired: worker '" + e.host + "' stopped heartbeating (attempt " + std::to_string(attempts) +
                      " of " + std::to_string(max_attempts) + ")"
                : "lease expired before its first heartbeat: worker '" + e.host +
                      "' never confirmed the lease (the reply may have been lost); not counted as an attempt (" +
                      std::to_string(unheard) + " of " + std::to_string(max_unheard) + " such leases)";
    if (attempts >= max_attempts || unheard >= max_unheard) {
      GL_ASSIGN(Stmt st, db.prepare(
                             "UPDATE jobs SET status = 'failed', attempts = ?, unheard_leases = ?, error = ?, "
                             "lease_id = NULL, lease_expires = NULL, finished_at = ?, changed_seq = ? WHERE id = ?"));
      GL_TRY(st.bind_all(attempts, unheard, why, now, w.next_seq(), e.id).run());
      ++res.failed;
    } else {
      GL_TRY(rewind_to_checkpoint(w, e.id));
      GL_ASSIGN(Stmt st, db.prepare(
                             "UPDATE jobs SET status = 'queued', attempts = ?, unheard_leases = ?, error = ?, "
                             "lease_id = NULL, lease_expires = NULL, changed_seq = ? WHERE id = ?"));
      GL_TRY(st.bind_all(attempts, unheard, why, w.next_seq(), e.id).run());
      ++res.requeued;
    }
  }
  if (expired.empty()) return res;
  GL_TRY(txn->commit());
  return res;
}

Result<int> Queue::release_leases(const std::string& leased_by) {
  Database::Writer w = db_.write();
  Db& db = w.db();
  GL_ASSIGN(auto txn, Txn::begin(db));
  std::vector<std::int64_t> ids;
  {
    GL_ASSIGN(Stmt st, db.prepare("SELECT id FROM jobs WHERE status = 'running' AND leased_by = ?"));
    st.bind(1, leased_by);
    for (;;) {
      GL_ASSIGN(bool row, st.step());
      if (!row) break;
      ids.push_back(st.i64(0));
    }
  }
  for (std::int64_t id : ids) GL_TRY(requeue_clean(w, id));
  GL_TRY(txn->commit());
  return static_cast<int>(ids.size());
}

Status Queue::requeue_clean(Database::Writer& w, std::int64_t job_id) {
  GL_TRY(rewind_to_checkpoint(w, job_id));
  GL_ASSIGN(Stmt st, w.db().prepare(
                         "UPDATE jobs SET status = 'queued', lease_id = NULL, lease_expires = NULL, "
                         "changed_seq = ? WHERE id = ?"));
  return st.bind(1, w.next_seq()).bind(2, job_id).run();
}

Status Queue::release(std::int64_t job_id, std::int64_t lease_id) {
  Database::Writer w = db_.write();
  GL_ASSIGN(auto txn, Txn::begin(w.db()));
  GL_ASSIGN(const JobState status, check_lease(w, job_id, lease_id));
  if (status != JobState::kRunning) return job_not_running(job_id, status, "there is nothing to release");
  GL_TRY(requeue_clean(w, job_id));
  return txn->commit();
}

Status Queue::drop_checkpoint(std::int64_t job_id, std::int64_t lease_id, const std::string& reason) {
  Database::Writer w = db_.write();
  GL_ASSIGN(auto txn, Txn::begin(w.db()));
  GL_ASSIGN(const JobState status, check_lease(w, job_id, lease_id));
  if (status != JobState::kRunning) return job_not_running(job_id, status, "it has no checkpoint to drop");
  {
    GL_ASSIGN(Stmt st, w.db().prepare("DELETE FROM checkpoints WHERE job_id = ?"));
    GL_TRY(st.bind(1, job_id).run());
  }
  GL_TRY(rewind_to_checkpoint(w, job_id));
  GL_ASSIGN(Stmt st, w.db().prepare("UPDATE jobs SET error = ?, changed_seq = ? WHERE id = ?"));
  GL_TRY(st.bind(1, "restarted from the start: " + reason).bind(2, w.next_seq()).bind(3, job_id).run());
  return txn->commit();
}

Result<int> Queue::extend_running_leases() {
  Database::Writer w = db_.write();
  GL_ASSIGN(Stmt st, w.db().prepare(
                         "UPDATE jobs SET lease_expires = MAX(COALESCE(lease_expires, 0), ?) WHERE status = 'running'"));
  GL_TRY(st.bind(1, w.now() + opt_.lease_seconds).run());
  return w.db().changes();
}
}  // namespace granlab::server
