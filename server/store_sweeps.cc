// Sweeps and jobs: submit, read, list, cancel.
#include "server/store_sweeps.h"

#include <nlohmann/json.hpp>

#include "common/remaining_time.h"
#include "server/sqlite.h"
#include "server/store_internal.h"

namespace granlab::server {

namespace {

// The SELECT list read by read_job(); keep the two in step.
constexpr const char* kJobCols =
    "j.id, j.scene_json, j.scene_hash, j.code_version, j.seed, j.mu, j.polydispersity, j.angularity, j.rotation, "
    "j.status, j.attempts, j.worker_host, j.states_done, j.last_cycle, j.cycles_planned, j.until_stationary, "
    "j.error, j.last_eps_yy, j.last_sigma_yy_mpa, j.state_wall_s, j.job_json, j.states_per_cycle, j.changed_seq, "
    "(SELECT MIN(sj.sweep_id) FROM sweep_jobs sj WHERE sj.job_id = j.id), j.physics_version, j.worker_build";

JobRow read_job(const Stmt& st) {
  JobRow r;
  r.id = st.i64(0);
  r.scene_json = st.text(1);
  r.scene_hash = st.text(2);
  r.code_version = st.text(3);
  r.seed = st.i64(4);
  r.mu = st.f64(5);
  r.polydispersity = st.f64(6);
  r.angularity = st.f64(7);
  r.rotation = st.i64(8) != 0;
  r.status = parse_job_state(st.text(9)).value_or(JobState::kQueued);
  r.attempts = static_cast<int>(st.i64(10));
  r.worker_host = st.text(11);
  r.states_done = st.i64(12);
  r.cycle = static_cast<int>(st.i64(13));
  r.cycles_planned = static_cast<int>(st.i64(14));
  r.until_stationary = st.i64(15) != 0;
  r.error = st.text(16);
  r.eps_yy = st.opt_f64(17);
  r.sigma_yy_mpa = st.opt_f64(18);
  r.wall_s = st.f64(19);
  const double states_per_cycle = st.f64(21);
  r.changed_seq = st.i64(22);
  r.sweep_id = st.is_null(23) ? 0 : st.i64(23);
  r.physics_version = st.text(24);
  r.worker_build = st.text(25);
  if (r.status == JobState::kDone && !st.is_null(20)) {
    // The job row's own wall time includes deposition; prefer it when known.
    auto j = nlohmann::json::parse(st.text(20), nullptr, false);
    if (j.is_object() && j.contains("wall_s") && j["wall_s"].is_number()) r.wall_s = j["wall_s"].get<double>();
  }
  r.states_per_cycle = states_per_cycle;
  // ETA: 0 once finished; for a running job refine_eta() reads its states;
  // unknown (-1) otherwise, and for until_stationary jobs (length unknown).
  const bool finished = r.status == JobState::kDone || r.status == JobState::kFailed ||
                        r.status == JobState::kCancelled;
  r.eta_s = finished ? 0 : -1;
  return r;
}

// A running job's ETA from the wall times of its stored states in the
// current and the previous cycle (common/remaining_time.h).
Status refine_eta(Db& db, JobRow& r) {
  if (r.status != JobState::kRunning || r.until_stationary || r.states_done <= 0) return Status::Ok();
  GL_ASSIGN(Stmt st, db.prepare("SELECT cycle, wall_s FROM states WHERE job_id = ? AND cycle >= ? ORDER BY idx"));
  st.bind(1, r.id).bind(2, static_cast<std::int64_t>(r.cycle - 1));
  RunWalls w;
  w.cycles_planned = r.cycles_planned;
  w.states_per_cycle = r.states_per_cycle;
  w.cycle = r.cycle;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    (st.i64(0) == r.cycle ? w.current : w.previous).push_back(st.f64(1));
  }
  r.eta_s = remaining_wall_s(w);
  return Status::Ok();
}

constexpr const char* kSweepSelect =
    "SELECT s.id, s.name, u.name, s.owner_id, s.spec_json, s.code_version, s.created_at, COUNT(sj.job_id), "
    "SUM(j.status = 'queued'), SUM(j.status = 'running'), SUM(j.status = 'done'), SUM(j.status = 'failed'), "
    "SUM(j.status = 'cancelled') "
    "FROM sweeps s JOIN users u ON u.id = s.owner_id "
    "LEFT JOIN sweep_jobs sj ON sj.sweep_id = s.id LEFT JOIN jobs j ON j.id = sj.job_id ";

SweepRow read_sweep(const Stmt& st) {
  SweepRow r{.id = st.i64(0),
             .name = st.text(1),
             .owner = st.text(2),
             .owner_id = st.i64(3),
             .spec_json = st.text(4),
             .code_version = st.text(5),
             .created_at = st.text(6)};
  // Columns 7..12: COUNT and the SUMs by state, in kSweepSelect's order.
  int* counts[] = {&r.jobs, &r.queued, &r.running, &r.done, &r.failed, &r.cancelled};
  for (int k = 0; k < 6; ++k) *counts[k] = static_cast<int>(st.i64(7 + k));
  return r;
}

}  // namespace

Result<SubmitResult> SweepStore::submit_sweep(std::int64_t owner_id, const std::string& name,
                                              const std::string& spec_json, const std::string& physics_version,
                                              const std::vector<NewJob>& jobs, const std::string& build) {
  Database::Writer w = db_.write();
  Db& db = w.db();
  const double now = w.now();
  GL_ASSIGN(auto txn, Txn::begin(db));
  SubmitResult res;
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "INSERT INTO sweeps(name, owner_id, spec_json, code_version, created_at) "
                           "VALUES (?, ?, ?, ?, ?)"));
    GL_TRY(st.bind_all(name, owner_id, spec_json, build, iso_time(now)).run());
    res.sweep_id = db.last_insert_rowid();
  }
  for (const NewJob& j : jobs) {
    std::int64_t job_id = 0;
    {
      GL_ASSIGN(Stmt st, db.prepare(
                             "INSERT INTO jobs(scene_json, scene_hash, seed, code_version, physics_version, mu, "
                             "polydispersity, angularity, rotation, cycles_planned, until_stationary, "
                             "states_per_cycle, changed_seq) "
                             "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                             "ON CONFLICT(scene_hash, physics_version) DO NOTHING"));
      GL_TRY(st.bind_all(j.scene_json, j.scene_hash, j.seed, build, physics_version, j.mu, j.polydispersity,
                         j.angularity, j.rotation, j.cycles_planned, j.until_stationary, j.states_per_cycle,
                         w.next_seq()).run());
    }
    if (db.changes() == 1) {
      job_id = db.last_insert_rowid();
    } else {
      std::string status;
      {
        GL_ASSIGN(Stmt st, db.prepare("SELECT id, status FROM jobs WHERE scene_hash = ? AND physics_version = ?"));
        GL_ASSIGN(bool row, st.bind(1, j.scene_hash).bind(2, physics_version).step());
        if (!row) return Status::Internal("job with scene hash " + j.scene_hash + " vanished");
        job_id = st.i64(0);
        status = st.text(1);
      }
      if (status == "failed" || status == "cancelled") {
        // Asking again for a job that did not finish means "run it": requeue
        // it from its last checkpoint with a fresh attempt budget.
        GL_TRY(rewind_to_checkpoint(w, job_id));
        GL_ASSIGN(Stmt st, db.prepare(
                               "UPDATE jobs SET status = 'queued', attempts = 0, unheard_leases = 0, error = '', lease_id = NULL, "
                               "lease_expires = NULL, finished_at = NULL, changed_seq = ? WHERE id = ?"));
        GL_TRY(st.bind(1, w.next_seq()).bind(2, job_id).run());
        ++res.revived;
      } else {
        ++res.known;
      }
    }
    GL_ASSIGN(Stmt st, db.prepare("INSERT OR IGNORE INTO sweep_jobs(sweep_id, job_id) VALUES (?, ?)"));
    GL_TRY(st.bind(1, res.sweep_id).bind(2, job_id).run());
    ++res.jobs;
  }
  GL_TRY(txn->commit());
  return res;
}

Result<std::optional<SweepRow>> SweepStore::get_sweep(std::int64_t id) {
  GL_ASSIGN(auto rd, db_.read());
  GL_ASSIGN(Stmt st, rd.db().prepare(std::string(kSweepSelect) + "WHERE s.id = ? GROUP BY s.id"));
  GL_ASSIGN(bool row, st.bind(1, id).step());
  if (!row) return std::optional<SweepRow>();
  return std::optional<SweepRow>(read_sweep(st));
}

Result<std::vector<SweepRow>> SweepStore::list_sweeps(std::optional<std::int64_t> owner_id, const PageRequest& page,
                                                  PageEnd* end) {
  GL_ASSIGN(auto rd, db_.read());
  std::string sql = kSweepSelect;
  sql += "WHERE s.id > ?1 ";
  if (owner_id) sql += "AND s.owner_id = ?2 ";
  sql += "GROUP BY s.id ORDER BY s.id";
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  st.bind(1, page.after1);
  if (owner_id) st.bind(2, *owner_id);
  std::vector<SweepRow> out;
  GL_ASSIGN(const bool more, read_page(st, page, [&](const Stmt& row) {
              out.push_back(read_sweep(row));
              return std::size_t{0};
            }));
  if (end) *end = {more, out.empty() ? 0 : out.back().id};
  return out;
}

Result<std::optional<JobRow>> SweepStore::get_job(std::int64_t id, std::int64_t context_sweep) {
  GL_ASSIGN(auto rd, db_.read());
  GL_ASSIGN(Stmt st, rd.db().prepare(std::string("SELECT ") + kJobCols + " FROM jobs j WHERE j.id = ?"));
  GL_ASSIGN(bool row, st.bind(1, id).step());
  if (!row) return std::optional<JobRow>();
  JobRow r = read_job(st);
  GL_TRY(refine_eta(rd.db(), r));
  if (context_sweep > 0) r.sweep_id = context_sweep;
  return std::optional<JobRow>(std::move(r));
}

Result<std::vector<JobRow>> SweepStore::list_jobs(const JobFilter& f, const PageRequest& page, PageEnd* end) {
  GL_ASSIGN(auto rd, db_.read());
  std::string sql = std::string("SELECT ") + kJobCols + " FROM jobs j WHERE j.id > :after";
  if (f.sweep_id > 0) sql += " AND j.id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = :sweep)";
  if (f.owner_id)
    sql +=
        " AND j.id IN (SELECT sj.job_id FROM sweep_jobs sj JOIN sweeps s ON s.id = sj.sweep_id "
        "WHERE s.owner_id = :owner)";
  if (f.status) sql += " AND j.status = :status";
  if (f.changed_after > 0) sql += " AND j.changed_seq > :changed";
  sql += " ORDER BY j.id";
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  int i = 1;
  st.bind(i++, page.after1);
  if (f.sweep_id > 0) st.bind(i++, f.sweep_id);
  if (f.owner_id) st.bind(i++, *f.owner_id);
  if (f.status) st.bind(i++, job_state_name(*f.status));
  if (f.changed_after > 0) st.bind(i++, f.changed_after);
  std::vector<JobRow> out;
  GL_ASSIGN(const bool more, read_page(st, page, [&](const Stmt& row) {
              out.push_back(read_job(row));
              if (f.sweep_id > 0) out.back().sweep_id = f.sweep_id;
              return std::size_t{0};
            }));
  if (end) *end = {more, out.empty() ? 0 : out.back().id};
  for (JobRow& r : out) GL_TRY(refine_eta(rd.db(), r));
  return out;
}

Result<std::vector<std::pair<std::int64_t, std::int64_t>>> SweepStore::job_sweeps(std::int64_t job_id) {
  GL_ASSIGN(auto rd, db_.read());
  return sweeps_of_job(rd.db(), job_id);
}

Result<std::vector<std::pair<std::int64_t, std::int64_t>>> sweeps_of_job(Db& db, std::int64_t job_id) {
  GL_ASSIGN(Stmt st, db.prepare("SELECT s.id, s.owner_id FROM sweep_jobs sj JOIN sweeps s ON s.id = sj.sweep_id "
                                "WHERE sj.job_id = ? ORDER BY s.id"));
  st.bind(1, job_id);
  std::vector<std::pair<std::int64_t, std::int64_t>> out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    out.emplace_back(st.i64(0), st.i64(1));
  }
  return out;
}

namespace {

// Marks cancelled the queued and running jobs among `claims` (a SELECT of
// job ids) that no sweep claims any more. Returns how many it stopped.
Result<int> stop_unclaimed(Db& db, const std::string& claims, const std::string& by, double now,
                           std::int64_t seq) {
  GL_ASSIGN(Stmt st, db.prepare(
                         "UPDATE jobs SET status = 'cancelled', error = ?, finished_at = ?, lease_expires = NULL, "
                         "changed_seq = ? WHERE status IN ('queued', 'running') AND id IN (" + claims + ") AND "
                         "NOT EXISTS (SELECT 1 FROM sweep_jobs o WHERE o.job_id = jobs.id AND o.cancelled_by IS NULL)"));
  GL_TRY(st.bind(1, "cancelled by " + by).bind(2, now).bind(3, seq).run());
  return db.changes();
}

}  // namespace

Result<int> SweepStore::cancel_sweep(std::int64_t sweep_id, const std::string& by) {
  Database::Writer w = db_.write();
  Db& db = w.db();
  GL_ASSIGN(auto txn, Txn::begin(db));
  const std::string id = std::to_string(sweep_id);
  GL_ASSIGN(Stmt st, db.prepare(
                         "UPDATE sweep_jobs SET cancelled_by = ? WHERE sweep_id = ? AND cancelled_by IS NULL AND "
                         "job_id IN (SELECT id FROM jobs WHERE status IN ('queued', 'running'))"));
  GL_TRY(st.bind(1, by).bind(2, sweep_id).run());
  const int withdrawn = db.changes();
  GL_TRY(
      stop_unclaimed(db, "SELECT job_id FROM sweep_jobs WHERE sweep_id = " + id, by, w.now(), w.next_seq()).status());
  GL_TRY(txn->commit());
  return withdrawn;
}

Result<int> SweepStore::cancel_job(std::int64_t job_id, std::optional<std::int64_t> owner_id,
                                   const std::string& by) {
  Database::Writer w = db_.write();
  Db& db = w.db();
  GL_ASSIGN(auto txn, Txn::begin(db));
  std::string sql =
      "UPDATE sweep_jobs SET cancelled_by = ? WHERE job_id = ? AND cancelled_by IS NULL AND "
      "job_id IN (SELECT id FROM jobs WHERE status IN ('queued', 'running'))";
  if (owner_id) sql += " AND sweep_id IN (SELECT id FROM sweeps WHERE owner_id = ?)";
  GL_ASSIGN(Stmt st, db.prepare(sql));
  st.bind(1, by).bind(2, job_id);
  if (owner_id) st.bind(3, *owner_id);
  GL_TRY(st.run());
  const int withdrawn = db.changes() > 0 ? 1 : 0;
  GL_TRY(stop_unclaimed(db, "SELECT " + std::to_string(job_id), by, w.now(), w.next_seq()).status());
  GL_TRY(txn->commit());
  return withdrawn;
}
}  // namespace granlab::server
