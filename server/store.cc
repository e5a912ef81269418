// The store's open, migrations and reader pool.
// The other parts of class Store: store_tokens.cc (users and tokens),
// store_sweeps.cc (sweeps and jobs), store_lease.cc (the queue's leases:
// lease, heartbeat, expire, release), store_reports.cc (reports,
// checkpoints, complete, fail), store_tables.cc (queries for tables).
#include "server/store.h"

#include <string>

#include "server/schema.h"
#include "server/sqlite.h"
#include "server/store_internal.h"

namespace granlab::server {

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
}  // namespace granlab::server
