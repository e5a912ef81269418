#include "server/store.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <chrono>
#include <cmath>
#include <ctime>
#include <map>

#include <nlohmann/json.hpp>

#include "core/eta.h"
#include "server/schema.h"
#include "server/sqlite.h"

namespace granlab::server {

const char* job_state_name(JobState s) {
  switch (s) {
    case JobState::kQueued: return "queued";
    case JobState::kRunning: return "running";
    case JobState::kDone: return "done";
    case JobState::kFailed: return "failed";
    case JobState::kCancelled: return "cancelled";
  }
  return "queued";
}

namespace {
// A retried report of a stored row is acknowledged (above each call); a new
// row for a job that is no longer running is refused.
Status no_more_reports(std::int64_t job_id, JobState status) {
  return Status::FailedPrecondition("job " + std::to_string(job_id) + " is " + job_state_name(status) +
                                    "; it takes no more reports");
}
}  // namespace

std::optional<JobState> parse_job_state(std::string_view n) {
  for (JobState s : {JobState::kQueued, JobState::kRunning, JobState::kDone, JobState::kFailed, JobState::kCancelled})
    if (n == job_state_name(s)) return s;
  return std::nullopt;
}

namespace {

// Shortest text that reads back as the same double.
std::string fmt_double(double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string cell(const Stmt& st, int c) {
  switch (st.type(c)) {
    case SQLITE_NULL: return "";
    case SQLITE_INTEGER: return std::to_string(st.i64(c));
    case SQLITE_FLOAT: return fmt_double(st.f64(c));
    default: return st.text(c);
  }
}

std::string iso_time(double unix_s) {
  const auto t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string iso_now() {
  return iso_time(std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count());
}

// The SELECT list read by read_job(); keep the two in step.
constexpr const char* kJobCols =
    "j.id, j.scene_json, j.scene_hash, j.code_version, j.seed, j.mu, j.polydispersity, j.angularity, j.rotation, "
    "j.status, j.attempts, j.worker_host, j.states_done, j.last_cycle, j.cycles_planned, j.until_stationary, "
    "j.error, j.last_eps_yy, j.last_sigma_yy_mpa, j.state_wall_s, j.job_json, j.states_per_cycle, j.changed_seq, "
    "(SELECT MIN(sj.sweep_id) FROM sweep_jobs sj WHERE sj.job_id = j.id)";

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
// current and the previous cycle (core/eta.h).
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
  SweepRow r;
  r.id = st.i64(0);
  r.name = st.text(1);
  r.owner = st.text(2);
  r.owner_id = st.i64(3);
  r.spec_json = st.text(4);
  r.code_version = st.text(5);
  r.created_at = st.text(6);
  r.jobs = static_cast<int>(st.i64(7));
  r.queued = static_cast<int>(st.i64(8));
  r.running = static_cast<int>(st.i64(9));
  r.done = static_cast<int>(st.i64(10));
  r.failed = static_cast<int>(st.i64(11));
  r.cancelled = static_cast<int>(st.i64(12));
  return r;
}

Status lease_error(std::int64_t job_id, std::int64_t lease_id, const std::string& status) {
  return Status::FailedPrecondition("lease " + std::to_string(lease_id) + " is not the current lease of job " +
                                    std::to_string(job_id) + " (the job is " + status +
                                    "; a lease that expired was given to another worker)");
}

}  // namespace

// RAII borrow of a reader connection from the pool.
class Store::ReaderLease {
 public:
  explicit ReaderLease(Store& s) : s_(s) {
    auto r = s_.acquire_reader();
    if (r.ok()) db_ = std::move(r).value();
    else status_ = r.status();
  }
  ~ReaderLease() {
    if (db_) s_.release_reader(std::move(db_));
  }
  bool ok() const { return db_ != nullptr; }
  const Status& status() const { return status_; }
  Db& db() { return *db_; }

 private:
  Store& s_;
  std::unique_ptr<Db> db_;
  Status status_;
};

Store::~Store() = default;

int Store::latest_schema_version() { return migrations().back().version; }

Result<std::unique_ptr<Store>> Store::open(const std::string& path, Options opt) {
  std::unique_ptr<Store> s(new Store());
  s->path_ = path;
  s->opt_ = opt;
  GL_ASSIGN(s->writer_, Db::open(path, false, opt.busy_timeout_ms));
  Db& db = *s->writer_;
  // WAL lets readers run while a report commits. The pragma answers the mode
  // actually in effect: anything but "wal" (e.g. "memory" for :memory:, or a
  // filesystem without shared memory) would silently lose that property.
  GL_ASSIGN(std::string mode, db.query_text("PRAGMA journal_mode=WAL"));
  if (mode != "wal")
    return Status::FailedPrecondition("database '" + path + "': could not switch to WAL journal mode (got '" + mode +
                                      "'); use a file on a local filesystem");
  GL_TRY(db.exec("PRAGMA synchronous=FULL; PRAGMA foreign_keys=ON;"));
  GL_TRY(db.exec(
      "CREATE TABLE IF NOT EXISTS schema_version ("
      " version INTEGER NOT NULL PRIMARY KEY,"
      " description TEXT NOT NULL,"
      " applied_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')))"));
  for (const Migration& m : migrations()) {
    // Read the version inside the write transaction: a second process
    // opening the same new file waits here and then sees the first's work.
    GL_ASSIGN(auto txn, Txn::begin(db));
    GL_ASSIGN(std::string cur, db.query_text("SELECT COALESCE(MAX(version), 0) FROM schema_version"));
    const int have = std::stoi(cur);
    if (have > latest_schema_version())
      return Status::FailedPrecondition("database '" + path + "' has schema version " + cur +
                                        ", newer than this server's " + std::to_string(latest_schema_version()) +
                                        "; upgrade granlab-server");
    if (have >= m.version) continue;
    if (Status st = db.exec(m.sql); !st.ok())
      return Status::Internal("migration " + std::to_string(m.version) + " (" + m.description + "): " + st.message());
    GL_ASSIGN(Stmt ins, db.prepare("INSERT INTO schema_version(version, description) VALUES (?, ?)"));
    GL_TRY(ins.bind(1, m.version).bind(2, m.description).run());
    GL_TRY(txn->commit());
  }
  GL_ASSIGN(std::string seq, db.query_text(
                                 "SELECT COALESCE(MAX(m), 0) FROM ("
                                 " SELECT MAX(seq) AS m FROM states UNION ALL SELECT MAX(seq) FROM cycles"
                                 " UNION ALL SELECT MAX(seq) FROM checkpoints UNION ALL SELECT MAX(seq) FROM snapshots"
                                 " UNION ALL SELECT MAX(changed_seq) FROM jobs)"));
  s->seq_ = std::stoll(seq);
  return s;
}

Result<std::unique_ptr<Db>> Store::acquire_reader() {
  {
    std::lock_guard<std::mutex> lk(readers_mu_);
    if (!readers_.empty()) {
      auto db = std::move(readers_.back());
      readers_.pop_back();
      return db;
    }
  }
  GL_ASSIGN(auto db, Db::open(path_, false, opt_.busy_timeout_ms));
  // A reader never writes: make SQLite enforce it.
  GL_TRY(db->exec("PRAGMA query_only=1"));
  return db;
}

void Store::release_reader(std::unique_ptr<Db> db) {
  std::lock_guard<std::mutex> lk(readers_mu_);
  if (readers_.size() < 8) readers_.push_back(std::move(db));
}

Result<int> Store::schema_version() {
  std::lock_guard<std::mutex> lk(write_mu_);
  GL_ASSIGN(std::string v, writer_->query_text("SELECT COALESCE(MAX(version), 0) FROM schema_version"));
  return std::stoi(v);
}

// ------------------------------------------------------------------ tokens

Result<std::string> Store::create_token(const std::string& name, Role role) {
  if (name.empty() || name.size() > 64)
    return Status::InvalidArgument("token name '" + name + "': must be 1 to 64 characters");
  for (char ch : name)
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '.' && ch != '_' && ch != '-' && ch != '@')
      return Status::InvalidArgument("token name '" + name + "': use letters, digits and . _ - @ only");
  GL_ASSIGN(std::string token, generate_token());
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  {
    GL_ASSIGN(Stmt st, db.prepare("INSERT INTO users(name) VALUES (?) ON CONFLICT(name) DO NOTHING"));
    GL_TRY(st.bind(1, name).run());
  }
  std::int64_t uid = 0;
  {
    GL_ASSIGN(Stmt st, db.prepare("SELECT id FROM users WHERE name = ?"));
    GL_ASSIGN(bool row, st.bind(1, name).step());
    if (!row) return Status::Internal("user '" + name + "' vanished");
    uid = st.i64(0);
  }
  {
    GL_ASSIGN(Stmt st, db.prepare("INSERT INTO tokens(user_id, role, sha256) VALUES (?, ?, ?)"));
    GL_TRY(st.bind(1, uid).bind(2, role_name(role)).bind(3, token_sha256(token)).run());
  }
  GL_TRY(txn->commit());
  return token;
}

Result<std::optional<Identity>> Store::identify(std::string_view token) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  Identity id;
  std::int64_t token_id = 0;
  {
    GL_ASSIGN(Stmt st, rd.db().prepare(
                           "SELECT u.id, u.name, t.role, t.id FROM tokens t JOIN users u ON u.id = t.user_id "
                           "WHERE t.sha256 = ?"));
    GL_ASSIGN(bool row, st.bind(1, token_sha256(token)).step());
    if (!row) return std::optional<Identity>();
    id.user_id = st.i64(0);
    id.name = st.text(1);
    GL_ASSIGN(id.role, parse_role(st.text(2)));
    token_id = st.i64(3);
  }
  // last_used_at helps an admin retire stale tokens; writing it on every RPC
  // would double the write load of a worker's reports, so at most once a
  // minute per token.
  const double now = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  std::lock_guard<std::mutex> lk(write_mu_);
  double& last = token_last_used_[token_id];
  if (now - last >= 60.0) {
    last = now;
    GL_ASSIGN(Stmt up, writer_->prepare("UPDATE tokens SET last_used_at = ? WHERE id = ?"));
    GL_TRY(up.bind(1, iso_now()).bind(2, token_id).run());
  }
  return std::optional<Identity>(id);
}

Result<Identity> Store::local_admin() {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  GL_ASSIGN(Stmt st, rd.db().prepare("SELECT id FROM users WHERE name = 'local'"));
  GL_ASSIGN(bool row, st.step());
  if (!row) return Status::Internal("the built-in user 'local' is missing from the users table");
  return Identity{st.i64(0), "local", Role::kAdmin};
}

Result<int> Store::delete_tokens_of(const std::string& name) {
  std::lock_guard<std::mutex> lk(write_mu_);
  GL_ASSIGN(Stmt st, writer_->prepare("DELETE FROM tokens WHERE user_id = (SELECT id FROM users WHERE name = ?)"));
  GL_TRY(st.bind(1, name).run());
  return writer_->changes();
}

Result<std::vector<TokenInfo>> Store::list_tokens() {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  GL_ASSIGN(Stmt st, rd.db().prepare(
                         "SELECT t.id, u.name, t.role, t.created_at, COALESCE(t.last_used_at, ''), t.sha256 "
                         "FROM tokens t JOIN users u ON u.id = t.user_id ORDER BY t.id"));
  std::vector<TokenInfo> out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    TokenInfo t;
    t.id = st.i64(0);
    t.name = st.text(1);
    GL_ASSIGN(t.role, parse_role(st.text(2)));
    t.created_at = st.text(3);
    t.last_used_at = st.text(4);
    t.sha256_prefix = st.text(5).substr(0, 12);
    out.push_back(std::move(t));
  }
  return out;
}

// ------------------------------------------------------------- sweeps, jobs

Status Store::mark_changed(std::int64_t job_id) {
  GL_ASSIGN(Stmt st, writer_->prepare("UPDATE jobs SET changed_seq = ? WHERE id = ?"));
  return st.bind(1, next_seq()).bind(2, job_id).run();
}

// Deletes a job's rows that the next run will reproduce: states at or past
// the checkpoint's next_index and anything stored after the checkpoint (a
// cycle row of a cycle the checkpoint does not include). Without a checkpoint
// the job restarts from scratch and every row goes. Then refreshes the job's
// cached progress columns.
Status Store::rewind_to_checkpoint(std::int64_t job_id) {
  Db& db = *writer_;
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

Result<SubmitResult> Store::submit_sweep(std::int64_t owner_id, const std::string& name, const std::string& spec_json,
                                         const std::string& code_version, const std::vector<NewJob>& jobs,
                                         double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  SubmitResult res;
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "INSERT INTO sweeps(name, owner_id, spec_json, code_version, created_at) "
                           "VALUES (?, ?, ?, ?, ?)"));
    GL_TRY(st.bind(1, name).bind(2, owner_id).bind(3, spec_json).bind(4, code_version).bind(5, iso_time(now)).run());
    res.sweep_id = db.last_insert_rowid();
  }
  for (const NewJob& j : jobs) {
    std::int64_t job_id = 0;
    {
      GL_ASSIGN(Stmt st, db.prepare(
                             "INSERT INTO jobs(scene_json, scene_hash, seed, code_version, mu, polydispersity, "
                             "angularity, rotation, cycles_planned, until_stationary, states_per_cycle, changed_seq) "
                             "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                             "ON CONFLICT(scene_hash, code_version) DO NOTHING"));
      GL_TRY(st.bind(1, j.scene_json)
                 .bind(2, j.scene_hash)
                 .bind(3, j.seed)
                 .bind(4, code_version)
                 .bind(5, j.mu)
                 .bind(6, j.polydispersity)
                 .bind(7, j.angularity)
                 .bind(8, j.rotation)
                 .bind(9, j.cycles_planned)
                 .bind(10, j.until_stationary)
                 .bind(11, j.states_per_cycle)
                 .bind(12, next_seq())
                 .run());
    }
    if (db.changes() == 1) {
      job_id = db.last_insert_rowid();
    } else {
      std::string status;
      {
        GL_ASSIGN(Stmt st, db.prepare("SELECT id, status FROM jobs WHERE scene_hash = ? AND code_version = ?"));
        GL_ASSIGN(bool row, st.bind(1, j.scene_hash).bind(2, code_version).step());
        if (!row) return Status::Internal("job with scene hash " + j.scene_hash + " vanished");
        job_id = st.i64(0);
        status = st.text(1);
      }
      if (status == "failed" || status == "cancelled") {
        // Asking again for a job that did not finish means "run it": requeue
        // it from its last checkpoint with a fresh attempt budget.
        GL_TRY(rewind_to_checkpoint(job_id));
        GL_ASSIGN(Stmt st, db.prepare(
                               "UPDATE jobs SET status = 'queued', attempts = 0, error = '', lease_id = NULL, "
                               "lease_expires = NULL, finished_at = NULL, changed_seq = ? WHERE id = ?"));
        GL_TRY(st.bind(1, next_seq()).bind(2, job_id).run());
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

Result<std::optional<SweepRow>> Store::get_sweep(std::int64_t id) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  GL_ASSIGN(Stmt st, rd.db().prepare(std::string(kSweepSelect) + "WHERE s.id = ? GROUP BY s.id"));
  GL_ASSIGN(bool row, st.bind(1, id).step());
  if (!row) return std::optional<SweepRow>();
  return std::optional<SweepRow>(read_sweep(st));
}

Result<std::vector<SweepRow>> Store::list_sweeps(std::optional<std::int64_t> owner_id) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  std::string sql = kSweepSelect;
  if (owner_id) sql += "WHERE s.owner_id = ? ";
  sql += "GROUP BY s.id ORDER BY s.id";
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  if (owner_id) st.bind(1, *owner_id);
  std::vector<SweepRow> out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    out.push_back(read_sweep(st));
  }
  return out;
}

Result<std::optional<JobRow>> Store::get_job(std::int64_t id, std::int64_t context_sweep) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  GL_ASSIGN(Stmt st, rd.db().prepare(std::string("SELECT ") + kJobCols + " FROM jobs j WHERE j.id = ?"));
  GL_ASSIGN(bool row, st.bind(1, id).step());
  if (!row) return std::optional<JobRow>();
  JobRow r = read_job(st);
  GL_TRY(refine_eta(rd.db(), r));
  if (context_sweep > 0) r.sweep_id = context_sweep;
  return std::optional<JobRow>(std::move(r));
}

Result<std::vector<JobRow>> Store::list_jobs(const JobFilter& f) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  std::string sql = std::string("SELECT ") + kJobCols + " FROM jobs j WHERE 1";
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
  if (f.sweep_id > 0) st.bind(i++, f.sweep_id);
  if (f.owner_id) st.bind(i++, *f.owner_id);
  if (f.status) st.bind(i++, job_state_name(*f.status));
  if (f.changed_after > 0) st.bind(i++, f.changed_after);
  std::vector<JobRow> out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    out.push_back(read_job(st));
    if (f.sweep_id > 0) out.back().sweep_id = f.sweep_id;
  }
  for (JobRow& r : out) GL_TRY(refine_eta(rd.db(), r));
  return out;
}

Result<std::vector<std::pair<std::int64_t, std::int64_t>>> Store::job_sweeps(std::int64_t job_id) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  GL_ASSIGN(Stmt st, rd.db().prepare(
                         "SELECT s.id, s.owner_id FROM sweep_jobs sj JOIN sweeps s ON s.id = sj.sweep_id "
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

Result<int> Store::cancel_sweep(std::int64_t sweep_id, const std::string& by, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  GL_ASSIGN(Stmt st, writer_->prepare(
                         "UPDATE jobs SET status = 'cancelled', error = ?, finished_at = ?, lease_expires = NULL, "
                         "changed_seq = ? WHERE status IN ('queued', 'running') AND "
                         "id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?)"));
  GL_TRY(st.bind(1, "cancelled by " + by).bind(2, now).bind(3, next_seq()).bind(4, sweep_id).run());
  return writer_->changes();
}

Result<int> Store::cancel_job(std::int64_t job_id, const std::string& by, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  GL_ASSIGN(Stmt st, writer_->prepare(
                         "UPDATE jobs SET status = 'cancelled', error = ?, finished_at = ?, lease_expires = NULL, "
                         "changed_seq = ? WHERE status IN ('queued', 'running') AND id = ?"));
  GL_TRY(st.bind(1, "cancelled by " + by).bind(2, now).bind(3, next_seq()).bind(4, job_id).run());
  return writer_->changes();
}

// ------------------------------------------------------------------- queue

Result<LeaseGrant> Store::lease(const std::string& worker_host, const std::string& worker_id,
                                const std::string& leased_by, std::int64_t lease_id, int lease_seconds, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  LeaseGrant g;
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "SELECT id, scene_json, attempts FROM jobs WHERE status = 'queued' ORDER BY id LIMIT 1"));
    GL_ASSIGN(bool row, st.step());
    if (!row) return g;  // nothing queued; the transaction rolls back (it changed nothing)
    g.job_id = st.i64(0);
    g.scene_json = st.text(1);
    g.attempts = static_cast<int>(st.i64(2));
  }
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "UPDATE jobs SET status = 'running', lease_id = ?, lease_expires = ?, worker_host = ?, "
                           "worker_id = ?, leased_by = ?, started_at = COALESCE(started_at, ?), changed_seq = ? "
                           "WHERE id = ?"));
    GL_TRY(st.bind(1, lease_id)
               .bind(2, now + lease_seconds)
               .bind(3, worker_host)
               .bind(4, worker_id)
               .bind(5, leased_by)
               .bind(6, now)
               .bind(7, next_seq())
               .bind(8, g.job_id)
               .run());
  }
  {
    GL_ASSIGN(Stmt st, db.prepare("SELECT next_index, data FROM checkpoints WHERE job_id = ?"));
    GL_ASSIGN(bool row, st.bind(1, g.job_id).step());
    if (row) {
      g.next_index = st.i64(0);
      g.checkpoint = st.blob(1);
    }
  }
  GL_TRY(txn->commit());
  g.has_job = true;
  g.lease_id = lease_id;
  return g;
}

Status Store::check_lease(std::int64_t job_id, std::int64_t lease_id, JobState& status) {
  GL_ASSIGN(Stmt st, writer_->prepare("SELECT status, lease_id FROM jobs WHERE id = ?"));
  GL_ASSIGN(bool row, st.bind(1, job_id).step());
  if (!row) return Status::FailedPrecondition("job " + std::to_string(job_id) + " does not exist");
  const std::string s = st.text(0);
  status = parse_job_state(s).value_or(JobState::kQueued);
  if (st.is_null(1) || st.i64(1) != lease_id) return lease_error(job_id, lease_id, s);
  return Status::Ok();
}

Result<bool> Store::heartbeat(std::int64_t job_id, std::int64_t lease_id, int lease_seconds, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  JobState status{};
  GL_TRY(check_lease(job_id, lease_id, status));
  if (status == JobState::kCancelled) return true;
  if (status != JobState::kRunning)
    return Status::FailedPrecondition("job " + std::to_string(job_id) + " is " + job_state_name(status) +
                                      "; there is nothing to heartbeat");
  GL_ASSIGN(Stmt st, writer_->prepare("UPDATE jobs SET lease_expires = ? WHERE id = ?"));
  GL_TRY(st.bind(1, now + lease_seconds).bind(2, job_id).run());
  return false;
}

Result<bool> Store::already_reported(std::int64_t job_id, std::int64_t lease_id, const char* stored_sql,
                                     std::int64_t key) {
  JobState status{};
  GL_TRY(check_lease(job_id, lease_id, status));
  GL_ASSIGN(Stmt st, writer_->prepare(stored_sql));
  GL_ASSIGN(bool dup, st.bind(1, job_id).bind(2, key).step());
  if (dup) return true;
  if (status != JobState::kRunning) return no_more_reports(job_id, status);
  return false;
}

Status Store::report_state(std::int64_t job_id, std::int64_t lease_id, const StateColumns& c,
                           const std::string& json) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  GL_ASSIGN(bool dup,
            already_reported(job_id, lease_id, "SELECT 1 FROM states WHERE job_id = ? AND idx = ?", c.idx));
  if (dup) return Status::Ok();  // a retry of a stored row: acknowledge, change nothing
  const std::int64_t seq = next_seq();
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "INSERT INTO states(job_id, idx, cycle, phase, eps_yy, sigma_yy_mpa, sigma_xx_mpa, "
                           "sigma_xx_lw_mpa, coordination, coordination_no_rattlers, porosity, entropy, "
                           "mean_overlap, max_overlap, steps, converged, wall_s, json, seq) "
                           "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
    GL_TRY(st.bind(1, job_id)
               .bind(2, c.idx)
               .bind(3, c.cycle)
               .bind(4, c.phase)
               .bind(5, c.eps_yy)
               .bind(6, c.sigma_yy_mpa)
               .bind(7, c.sigma_xx_mpa)
               .bind(8, c.sigma_xx_lw_mpa)
               .bind(9, c.coordination)
               .bind(10, c.coordination_no_rattlers)
               .bind(11, c.porosity)
               .bind(12, c.entropy)
               .bind(13, c.mean_overlap)
               .bind(14, c.max_overlap)
               .bind(15, c.steps)
               .bind(16, c.converged)
               .bind(17, c.wall_s)
               .bind(18, json)
               .bind(19, seq)
               .run());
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
                           " last_idx = MAX(last_idx, ?3), changed_seq = ?7 WHERE id = ?1"));
    GL_TRY(st.bind(1, job_id)
               .bind(2, c.wall_s)
               .bind(3, c.idx)
               .bind(4, c.cycle)
               .bind(5, c.eps_yy)
               .bind(6, c.sigma_yy_mpa)
               .bind(7, seq)
               .run());
  }
  return txn->commit();
}

Status Store::report_cycle(std::int64_t job_id, std::int64_t lease_id, const CycleColumns& c,
                           const std::string& json) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  GL_ASSIGN(bool dup,
            already_reported(job_id, lease_id, "SELECT 1 FROM cycles WHERE job_id = ? AND cycle = ?", c.cycle));
  if (dup) return Status::Ok();  // a retry of a stored row: acknowledge, change nothing
  const std::int64_t seq = next_seq();
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "INSERT INTO cycles(job_id, cycle, mu_m, cohesion_mpa, mu_m_c0, k_final_mpa, k0_mpa, "
                           "a_mpa, alpha, coordination, porosity, entropy, complete, stationary, json, seq) "
                           "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
    GL_TRY(st.bind(1, job_id)
               .bind(2, c.cycle)
               .bind(3, c.mu_m)
               .bind(4, c.cohesion_mpa)
               .bind(5, c.mu_m_c0)
               .bind(6, c.k_final_mpa)
               .bind(7, c.k0_mpa)
               .bind(8, c.a_mpa)
               .bind(9, c.alpha)
               .bind(10, c.coordination)
               .bind(11, c.porosity)
               .bind(12, c.entropy)
               .bind(13, c.complete)
               .bind(14, c.stationary)
               .bind(15, json)
               .bind(16, seq)
               .run());
  }
  {
    GL_ASSIGN(Stmt st, db.prepare("UPDATE jobs SET changed_seq = ? WHERE id = ?"));
    GL_TRY(st.bind(1, seq).bind(2, job_id).run());
  }
  return txn->commit();
}

Status Store::report_snapshot(std::int64_t job_id, std::int64_t lease_id, const SnapshotColumns& c,
                              const std::string& json) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  GL_ASSIGN(bool dup,
            already_reported(job_id, lease_id, "SELECT 1 FROM snapshots WHERE job_id = ? AND idx = ?", c.idx));
  if (dup) return Status::Ok();  // a retry of a stored row: acknowledge, change nothing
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
    GL_ASSIGN(Stmt st, db.prepare("INSERT INTO snapshots(job_id, idx, cycle, label, json, seq) VALUES (?, ?, ?, ?, ?, ?)"));
    GL_TRY(st.bind(1, job_id).bind(2, c.idx).bind(3, c.cycle).bind(4, c.label).bind(5, json).bind(6, next_seq()).run());
  }
  return txn->commit();
}

Status Store::store_checkpoint(std::int64_t job_id, std::int64_t lease_id, std::int64_t next_index,
                               const std::string& data, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  JobState status{};
  GL_TRY(check_lease(job_id, lease_id, status));
  if (status != JobState::kRunning)
    return Status::FailedPrecondition("job " + std::to_string(job_id) + " is " + job_state_name(status) +
                                      "; it takes no checkpoint");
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
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  JobState status{};
  GL_TRY(check_lease(job_id, lease_id, status));
  if (status == JobState::kDone) return Status::Ok();  // a retried Complete
  if (status != JobState::kRunning)
    return Status::FailedPrecondition("job " + std::to_string(job_id) + " is " + job_state_name(status) +
                                      "; it cannot complete");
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
    GL_TRY(st.bind(4, now).bind(5, next_seq()).bind(6, job_id).run());
  }
  {
    // A finished job is never resumed; its checkpoint would only take space.
    GL_ASSIGN(Stmt st, db.prepare("DELETE FROM checkpoints WHERE job_id = ?"));
    GL_TRY(st.bind(1, job_id).run());
  }
  return txn->commit();
}

Status Store::fail(std::int64_t job_id, std::int64_t lease_id, const std::string& error, double now) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  JobState status{};
  GL_TRY(check_lease(job_id, lease_id, status));
  if (status == JobState::kFailed) return Status::Ok();  // a retried Fail
  if (status != JobState::kRunning)
    return Status::FailedPrecondition("job " + std::to_string(job_id) + " is " + job_state_name(status) +
                                      "; it cannot fail");
  GL_ASSIGN(Stmt st, db.prepare(
                         "UPDATE jobs SET status = 'failed', error = ?, finished_at = ?, lease_expires = NULL, "
                         "changed_seq = ? WHERE id = ?"));
  GL_TRY(st.bind(1, error).bind(2, now).bind(3, next_seq()).bind(4, job_id).run());
  return txn->commit();
}

Result<ExpiryResult> Store::expire_leases(double now, int max_attempts) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  struct Expired {
    std::int64_t id;
    int attempts;
    std::string host;
  };
  std::vector<Expired> expired;
  {
    GL_ASSIGN(Stmt st, db.prepare(
                           "SELECT id, attempts, worker_host FROM jobs WHERE status = 'running' AND "
                           "lease_expires IS NOT NULL AND lease_expires < ? ORDER BY id"));
    st.bind(1, now);
    for (;;) {
      GL_ASSIGN(bool row, st.step());
      if (!row) break;
      expired.push_back({st.i64(0), static_cast<int>(st.i64(1)), st.text(2)});
    }
  }
  ExpiryResult res;
  for (const Expired& e : expired) {
    const int attempts = e.attempts + 1;
    const std::string why = "lease expired: worker '" + e.host + "' stopped heartbeating (attempt " +
                            std::to_string(attempts) + " of " + std::to_string(max_attempts) + ")";
    if (attempts >= max_attempts) {
      GL_ASSIGN(Stmt st, db.prepare(
                             "UPDATE jobs SET status = 'failed', attempts = ?, error = ?, lease_id = NULL, "
                             "lease_expires = NULL, finished_at = ?, changed_seq = ? WHERE id = ?"));
      GL_TRY(st.bind(1, attempts).bind(2, why).bind(3, now).bind(4, next_seq()).bind(5, e.id).run());
      ++res.failed;
    } else {
      GL_TRY(rewind_to_checkpoint(e.id));
      GL_ASSIGN(Stmt st, db.prepare(
                             "UPDATE jobs SET status = 'queued', attempts = ?, error = ?, lease_id = NULL, "
                             "lease_expires = NULL, changed_seq = ? WHERE id = ?"));
      GL_TRY(st.bind(1, attempts).bind(2, why).bind(3, next_seq()).bind(4, e.id).run());
      ++res.requeued;
    }
  }
  if (expired.empty()) return res;
  GL_TRY(txn->commit());
  return res;
}

Result<int> Store::release_leases(const std::string& leased_by) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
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
  for (std::int64_t id : ids) GL_TRY(requeue_clean(id));
  GL_TRY(txn->commit());
  return static_cast<int>(ids.size());
}

Status Store::requeue_clean(std::int64_t job_id) {
  GL_TRY(rewind_to_checkpoint(job_id));
  GL_ASSIGN(Stmt st, writer_->prepare(
                         "UPDATE jobs SET status = 'queued', lease_id = NULL, lease_expires = NULL, "
                         "changed_seq = ? WHERE id = ?"));
  return st.bind(1, next_seq()).bind(2, job_id).run();
}

Status Store::release(std::int64_t job_id, std::int64_t lease_id) {
  std::lock_guard<std::mutex> lk(write_mu_);
  Db& db = *writer_;
  GL_ASSIGN(auto txn, Txn::begin(db));
  JobState status{};
  GL_TRY(check_lease(job_id, lease_id, status));
  if (status != JobState::kRunning)
    return Status::FailedPrecondition("job " + std::to_string(job_id) + " is " + job_state_name(status) +
                                      "; there is nothing to release");
  GL_TRY(requeue_clean(job_id));
  return txn->commit();
}

Result<int> Store::extend_running_leases(double until) {
  std::lock_guard<std::mutex> lk(write_mu_);
  GL_ASSIGN(Stmt st, writer_->prepare(
                         "UPDATE jobs SET lease_expires = MAX(COALESCE(lease_expires, 0), ?) WHERE status = 'running'"));
  GL_TRY(st.bind(1, until).run());
  return writer_->changes();
}

// ------------------------------------------------------------------ tables

Result<std::vector<JobSummary>> Store::job_summaries(std::int64_t sweep_id, std::int64_t job_id) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  std::string sql =
      "SELECT job_id, status, mu, polydispersity, angularity, rotation, seed, mu_m, cohesion_mpa, k_final_mpa, "
      "alpha, coordination, porosity, entropy, limit_cycle FROM v_job_summary WHERE ";
  sql += sweep_id > 0 ? "job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?)" : "job_id = ?";
  sql += " ORDER BY job_id";
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  st.bind(1, sweep_id > 0 ? sweep_id : job_id);
  std::vector<JobSummary> out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    JobSummary s;
    s.job_id = st.i64(0);
    s.status = parse_job_state(st.text(1)).value_or(JobState::kQueued);
    s.mu = st.f64(2);
    s.polydispersity = st.f64(3);
    s.angularity = st.f64(4);
    s.rotation = st.i64(5) != 0;
    s.seed = st.i64(6);
    s.mu_m = st.opt_f64(7);
    s.cohesion_mpa = st.opt_f64(8);
    s.k_final_mpa = st.opt_f64(9);
    s.alpha = st.opt_f64(10);
    s.coordination = st.opt_f64(11);
    s.porosity = st.opt_f64(12);
    s.entropy = st.opt_f64(13);
    s.limit_cycle = st.opt_f64(14);
    out.push_back(s);
  }
  return out;
}

Result<TableData> Store::raw_rows(const std::string& kind, std::int64_t sweep_id, std::int64_t job_id) {
  std::string sql;
  if (kind == "states") {
    sql =
        "SELECT job_id, idx, cycle, phase, mu, polydispersity, angularity, "
        "CASE WHEN rotation THEN 'true' ELSE 'false' END AS rotation, seed, eps_yy, sigma_yy_mpa, "
        "sigma_xx_mpa, sigma_xx_lw_mpa, coordination, coordination_no_rattlers, porosity, entropy, mean_overlap, "
        "max_overlap, steps, CASE WHEN converged THEN 'true' ELSE 'false' END AS converged, wall_s "
        "FROM v_states WHERE ";
    sql += sweep_id > 0 ? "job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?)" : "job_id = ?";
    sql += " ORDER BY job_id, idx";
  } else if (kind == "cycles") {
    sql =
        "SELECT c.job_id AS job_id, c.cycle AS cycle, j.mu AS mu, j.polydispersity AS polydispersity, "
        "j.angularity AS angularity, CASE WHEN j.rotation THEN 'true' ELSE 'false' END AS rotation, "
        "j.seed AS seed, c.mu_m AS mu_m, "
        "c.cohesion_mpa AS cohesion_mpa, c.mu_m_c0 AS mu_m_c0, c.k_final_mpa AS k_final_mpa, c.k0_mpa AS k0_mpa, "
        "c.a_mpa AS a_mpa, c.alpha AS alpha, c.coordination AS coordination, c.porosity AS porosity, "
        "c.entropy AS entropy, CASE WHEN c.complete THEN 'true' ELSE 'false' END AS complete, "
        "CASE WHEN c.stationary THEN 'true' ELSE 'false' END AS stationary "
        "FROM cycles c JOIN jobs j ON j.id = c.job_id WHERE ";
    sql += sweep_id > 0 ? "c.job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?)" : "c.job_id = ?";
    sql += " ORDER BY c.job_id, c.cycle";
  } else {
    return Status::InvalidArgument("raw table '" + kind + "': must be states or cycles");
  }
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  st.bind(1, sweep_id > 0 ? sweep_id : job_id);
  TableData t;
  for (int c = 0; c < st.columns(); ++c) t.columns.push_back(st.column_name(c));
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    std::vector<std::string> cells;
    cells.reserve(t.columns.size());
    for (int c = 0; c < st.columns(); ++c) cells.push_back(cell(st, c));
    t.rows.push_back(std::move(cells));
  }
  return t;
}

Result<std::vector<Store::JsonRow>> Store::json_rows(std::int64_t job_id, const std::string& kind,
                                                     std::int64_t index) {
  std::string sql;
  const bool all = index < 0;
  if (kind == "state") {
    sql = "SELECT idx, cycle, '', json FROM states WHERE job_id = ?1";
    if (!all) sql += " AND idx = ?2";
    sql += " ORDER BY idx";
  } else if (kind == "cycle") {
    sql = "SELECT cycle, cycle, '', json FROM cycles WHERE job_id = ?1";
    if (!all) sql += " AND cycle = ?2";
    sql += " ORDER BY cycle";
  } else if (kind == "snapshot") {
    // The list leaves the (large) rows out; one row at a time comes whole.
    sql = std::string("SELECT idx, cycle, label, ") + (all ? "''" : "json") + " FROM snapshots WHERE job_id = ?1";
    if (!all) sql += " AND idx = ?2";
    sql += " ORDER BY idx";
  } else if (kind == "job") {
    sql = "SELECT 0, 0, '', job_json FROM jobs WHERE id = ?1 AND job_json IS NOT NULL";
  } else {
    return Status::InvalidArgument("kind = '" + kind.substr(0, 32) + "': must be state, cycle, snapshot or job");
  }
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  st.bind(1, job_id);
  if (!all && kind != "job") st.bind(2, index);
  std::vector<JsonRow> out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    out.push_back({st.i64(0), static_cast<int>(st.i64(1)), cell(st, 2), cell(st, 3)});
  }
  return out;
}

Result<TableData> Store::query(const std::string& sql) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  // Not cached: ad-hoc statements would fill the cache.
  sqlite3_stmt* raw = nullptr;
  if (sqlite3_prepare_v2(rd.db().raw(), sql.c_str(), -1, &raw, nullptr) != SQLITE_OK)
    return rd.db().error("prepare '" + sql + "'");
  TableData t;
  Status failed;
  {
    Stmt st(raw, rd.db().raw());
    for (int c = 0; c < st.columns(); ++c) t.columns.push_back(st.column_name(c));
    for (;;) {
      auto row = st.step();
      if (!row.ok()) {
        failed = row.status();
        break;
      }
      if (!*row) break;
      std::vector<std::string> cells;
      for (int c = 0; c < st.columns(); ++c) cells.push_back(cell(st, c));
      t.rows.push_back(std::move(cells));
    }
  }  // the Stmt resets the statement here; only then may it be finalized
  sqlite3_finalize(raw);
  if (!failed.ok()) return failed;
  return t;
}

Result<std::optional<std::pair<std::int64_t, std::string>>> Store::checkpoint_of(std::int64_t job_id) {
  ReaderLease rd(*this);
  if (!rd.ok()) return rd.status();
  GL_ASSIGN(Stmt st, rd.db().prepare("SELECT next_index, data FROM checkpoints WHERE job_id = ?"));
  GL_ASSIGN(bool row, st.bind(1, job_id).step());
  using R = std::optional<std::pair<std::int64_t, std::string>>;
  if (!row) return R();
  return R(std::make_pair(st.i64(0), st.blob(1)));
}

}  // namespace granlab::server
