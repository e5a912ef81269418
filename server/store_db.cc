// The store file's open, checks and migrations.
#include "server/store_db.h"

#include <algorithm>
#include <chrono>
#include <string>

#include "server/schema.h"
#include "server/sqlite.h"

namespace granlab::server {

double wall_clock() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

int Database::latest_schema_version() { return migrations().back().version; }

namespace {

// What to do about a store file that cannot be used; part of every refusal.
std::string recovery(const std::string& path) {
  return "To recover: stop every process using it, then restore '" + path + "' from a backup; or salvage what "
         "is readable with `sqlite3 '" + path + "' .recover | sqlite3 NEW.db` and start with --db NEW.db; or start "
         "on a new file with another --db (this one's sweeps are then not served)";
}

// A refusal to use the file: the problem, the file's name and how to recover.
Status refuse(const std::string& path, const std::string& problem, const std::string& remedy = "") {
  return Status::DataLoss("database '" + path + "' " + problem + "; refusing to start. " +
                          (remedy.empty() ? recovery(path) : remedy));
}

// "ok", or the first few problems quick_check found.
Result<std::string> quick_check(Db& db) {
  GL_ASSIGN(Stmt st, db.prepare("PRAGMA quick_check(4)"));
  std::string out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) return out;
    std::string line = st.text(0);
    std::replace(line.begin(), line.end(), '\n', ' ');  // one log line
    out += (out.empty() ? "" : "; ") + line;
  }
}

// Before anything is written: a file that is not SQLite, fails quick_check
// or holds another application's tables is refused unchanged, rather than
// migrated into (a foreign file) or served until a query meets the damage.
// quick_check reads every page (about a second per GB) but skips the
// index-to-table cross-check of integrity_check, which grows faster.
Status check_file(Db& db, const std::string& path) {
  auto qc = quick_check(db);
  if (!qc.ok() && qc.status().code() == StatusCode::kDataLoss)
    return refuse(path, "is not an SQLite database or is damaged (" + qc.status().message() + ")");
  if (!qc.ok()) return qc.status();  // busy, an I/O error: not the file's content
  if (*qc != "ok") return refuse(path, "is damaged (PRAGMA quick_check: " + *qc + ")");
  GL_ASSIGN(std::int64_t tables, db.query_int("SELECT COUNT(*) FROM sqlite_master WHERE type = 'table'"));
  GL_ASSIGN(std::int64_t ours, db.query_int("SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND "
                                            "name = 'schema_version'"));
  if (tables == 0 || ours == 1) return Status::Ok();
  GL_ASSIGN(std::string names, db.query_text("SELECT group_concat(name, ', ') FROM (SELECT name FROM sqlite_master "
                                             "WHERE type = 'table' ORDER BY name LIMIT 5)"));
  return refuse(path,
                "is not a granlab store: it has no schema_version table but " + std::to_string(tables) +
                    " table(s) of another application (" + names + "), which are left unchanged",
                "Start with another --db: a granlab store or a new file (if this file was a granlab store, restore "
                "it from a backup)");
}

Status migrate(Db& db, const std::string& path) {
  GL_TRY(db.exec(
      "CREATE TABLE IF NOT EXISTS schema_version ("
      " version INTEGER NOT NULL PRIMARY KEY,"
      " description TEXT NOT NULL,"
      " applied_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')))"));
  for (const Migration& m : migrations()) {
    // Read the version inside the write transaction: a second process
    // opening the same new file waits here and then sees the first's work.
    // Foreign keys can only be switched outside a transaction; a rebuild
    // needs them off (DROP TABLE would otherwise delete through them).
    if (m.rebuilds_tables) GL_TRY(db.exec("PRAGMA foreign_keys=OFF"));
    struct KeysBackOn {
      Db& db;
      bool on;
      ~KeysBackOn() {
        if (on) (void)db.exec("PRAGMA foreign_keys=ON");
      }
    } keys_back_on{db, m.rebuilds_tables};
    GL_ASSIGN(auto txn, Txn::begin(db));
    GL_ASSIGN(const std::int64_t have, db.query_int("SELECT COALESCE(MAX(version), 0) FROM schema_version"));
    if (have > Database::latest_schema_version())
      return Status::FailedPrecondition("database '" + path + "' has schema version " + std::to_string(have) +
                                        ", newer than this server's " +
                                        std::to_string(Database::latest_schema_version()) + "; upgrade granlab-server");
    if (have >= m.version) continue;
    if (Status st = db.exec(m.sql); !st.ok())
      return Status::WithCode(st.code(), "migration " + std::to_string(m.version) + " (" + m.description +
                                             "): " + st.message());
    if (m.rebuilds_tables) {
      GL_ASSIGN(Stmt fk, db.prepare("PRAGMA foreign_key_check"));
      GL_ASSIGN(bool broken, fk.step());
      if (broken)
        return Status::DataLoss("migration " + std::to_string(m.version) + " (" + m.description +
                                "): a row of table " + fk.text(0) + " refers to a missing " + fk.text(2) +
                                " row; the store was left unchanged");
    }
    GL_ASSIGN(Stmt ins, db.prepare("INSERT INTO schema_version(version, description) VALUES (?, ?)"));
    GL_TRY(ins.bind(1, m.version).bind(2, m.description).run());
    GL_TRY(txn->commit());
  }
  return Status::Ok();
}

}  // namespace

Database::Database(const std::string& path, Options opt)
    : readers_(path, /*read_only=*/false, opt.busy_timeout_ms, 8), clock_(std::move(opt.clock)) {}

Result<std::unique_ptr<Database>> Database::open(const std::string& path, Options opt) {
  GL_ASSIGN(auto writer, Db::open(path, false, opt.busy_timeout_ms));
  std::unique_ptr<Database> s(new Database(path, std::move(opt)));
  s->writer_ = std::move(writer);
  Db& db = *s->writer_;
  GL_TRY(check_file(db, path));
  // WAL lets readers run while a report commits. The pragma answers the mode
  // actually in effect: anything but "wal" (e.g. "memory" for :memory:, or a
  // filesystem without shared memory) would silently lose that property.
  GL_ASSIGN(std::string mode, db.query_text("PRAGMA journal_mode=WAL"));
  if (mode != "wal")
    return Status::FailedPrecondition("database '" + path + "': could not switch to WAL journal mode (got '" + mode +
                                      "'); use a file on a local filesystem");
  GL_TRY(db.exec("PRAGMA synchronous=FULL; PRAGMA foreign_keys=ON;"));
  Status migrated = migrate(db, path);
  if (migrated.code() == StatusCode::kDataLoss) return refuse(path, "is damaged (" + migrated.message() + ")");
  GL_TRY(migrated);
  auto seq = db.query_int(
      "SELECT COALESCE(MAX(m), 0) FROM ("
      " SELECT MAX(seq) AS m FROM states UNION ALL SELECT MAX(seq) FROM cycles"
      " UNION ALL SELECT MAX(seq) FROM checkpoints UNION ALL SELECT MAX(seq) FROM snapshots"
      " UNION ALL SELECT MAX(changed_seq) FROM jobs)");
  if (!seq.ok() && seq.status().code() == StatusCode::kDataLoss)
    return refuse(path, "is damaged (" + seq.status().message() + ")");
  if (!seq.ok()) return seq.status();
  s->seq_ = *seq;
  return s;
}

Result<int> Database::schema_version() {
  Writer w = write();
  GL_ASSIGN(const std::int64_t v, w.db().query_int("SELECT COALESCE(MAX(version), 0) FROM schema_version"));
  return static_cast<int>(v);
}

}  // namespace granlab::server
