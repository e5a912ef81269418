#include "server/sqlite.h"

namespace granlab::server {

Stmt::~Stmt() {
  if (s_) {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
}

void Stmt::note(int rc, int i) {
  if (rc != SQLITE_OK && bind_error_.ok())
    bind_error_ = Status::Internal("sqlite bind of parameter " + std::to_string(i) + ": " + sqlite3_errstr(rc));
}

Stmt& Stmt::bind(int i, std::int64_t v) {
  note(sqlite3_bind_int64(s_, i, v), i);
  return *this;
}
Stmt& Stmt::bind(int i, double v) {
  note(sqlite3_bind_double(s_, i, v), i);
  return *this;
}
Stmt& Stmt::bind(int i, std::optional<double> v) {
  return v ? bind(i, *v) : bind_null(i);
}
Stmt& Stmt::bind(int i, std::string_view text) {
  note(sqlite3_bind_text64(s_, i, text.data(), text.size(), SQLITE_TRANSIENT, SQLITE_UTF8), i);
  return *this;
}
Stmt& Stmt::bind_blob(int i, std::string_view bytes) {
  // A zero-length blob must still be a blob, not NULL: pass a non-null pointer.
  static const char kEmpty = 0;
  note(sqlite3_bind_blob64(s_, i, bytes.empty() ? &kEmpty : bytes.data(), bytes.size(), SQLITE_TRANSIENT), i);
  return *this;
}
Stmt& Stmt::bind_null(int i) {
  note(sqlite3_bind_null(s_, i), i);
  return *this;
}

Result<bool> Stmt::step() {
  if (!bind_error_.ok()) return bind_error_;
  const int rc = sqlite3_step(s_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  return sqlite_error(rc, std::string(sqlite3_errmsg(db_)) + " (in: " + sqlite3_sql(s_) + ")");
}

Status Stmt::run() {
  for (;;) {
    auto r = step();
    if (!r.ok()) return r.status();
    if (!*r) return Status::Ok();
  }
}

bool Stmt::is_null(int c) const { return sqlite3_column_type(s_, c) == SQLITE_NULL; }
int Stmt::type(int c) const { return sqlite3_column_type(s_, c); }
std::int64_t Stmt::i64(int c) const { return sqlite3_column_int64(s_, c); }
double Stmt::f64(int c) const { return sqlite3_column_double(s_, c); }
std::optional<double> Stmt::opt_f64(int c) const {
  if (is_null(c)) return std::nullopt;
  return f64(c);
}
std::optional<std::int64_t> Stmt::opt_i64(int c) const {
  if (is_null(c)) return std::nullopt;
  return i64(c);
}
std::string Stmt::text(int c) const {
  const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s_, c));
  const int n = sqlite3_column_bytes(s_, c);
  return p ? std::string(p, static_cast<size_t>(n)) : std::string();
}
std::string Stmt::blob(int c) const {
  const auto* p = static_cast<const char*>(sqlite3_column_blob(s_, c));
  const int n = sqlite3_column_bytes(s_, c);
  return p ? std::string(p, static_cast<size_t>(n)) : std::string();
}
int Stmt::columns() const { return sqlite3_column_count(s_); }
std::string Stmt::column_name(int c) const {
  const char* n = sqlite3_column_name(s_, c);
  return n ? n : "";
}

Result<std::unique_ptr<Db>> Db::open(const std::string& path, bool read_only, int busy_timeout_ms) {
  sqlite3* raw = nullptr;
  const int flags = (read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE) |
                    SQLITE_OPEN_NOMUTEX;  // each connection is used by one thread at a time (the store's locks)
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = raw ? sqlite3_errmsg(raw) : sqlite3_errstr(rc);
    if (raw) sqlite3_close(raw);
    return sqlite_error(rc, "cannot open database '" + path + "': " + msg);
  }
  std::unique_ptr<Db> db(new Db(raw));
  sqlite3_busy_timeout(raw, busy_timeout_ms);
  sqlite3_extended_result_codes(raw, 1);
  return db;
}

Db::~Db() {
  for (auto& [sql, st] : cache_) sqlite3_finalize(st);
  sqlite3_close(db_);
}

Status Db::error(const std::string& what) const {
  return sqlite_error(sqlite3_extended_errcode(db_), what + ": " + sqlite3_errmsg(db_));
}

Status Db::exec(std::string_view sql) {
  char* err = nullptr;
  const std::string s(sql);
  const int rc = sqlite3_exec(db_, s.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = err ? err : sqlite3_errstr(rc);
    sqlite3_free(err);
    return sqlite_error(rc, msg + " (in: " + s.substr(0, 200) + ")");
  }
  return Status::Ok();
}

Result<std::string> Db::query_text(const std::string& sql) {
  GL_ASSIGN(Stmt st, prepare(sql));
  GL_ASSIGN(bool row, st.step());
  if (!row) return std::string();
  return st.text(0);
}

Result<std::int64_t> Db::query_int(const std::string& sql) {
  GL_ASSIGN(Stmt st, prepare(sql));
  GL_ASSIGN(bool row, st.step());
  if (!row) return std::int64_t{0};
  if (st.type(0) != SQLITE_INTEGER)
    return Status::DataLoss("store damaged: '" + sql + "' gave '" + st.text(0).substr(0, 40) + "', not an integer");
  return st.i64(0);
}

Result<Stmt> Db::prepare(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it == cache_.end()) {
    sqlite3_stmt* st = nullptr;
    const int rc = sqlite3_prepare_v3(db_, sql.c_str(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT, &st,
                                      nullptr);
    if (rc != SQLITE_OK) return error("prepare '" + sql + "'");
    it = cache_.emplace(sql, st).first;
  }
  return Stmt(it->second, db_);
}

Result<std::unique_ptr<Txn>> Txn::begin(Db& db) {
  GL_TRY(db.exec("BEGIN IMMEDIATE"));
  return std::unique_ptr<Txn>(new Txn(db));
}

Txn::~Txn() {
  if (open_) (void)db_.exec("ROLLBACK");
}

Status Txn::commit() {
  GL_TRY(db_.exec("COMMIT"));
  open_ = false;
  return Status::Ok();
}

Result<ReaderPool::Borrowed> ReaderPool::borrow() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (!idle_.empty()) {
      auto db = std::move(idle_.back());
      idle_.pop_back();
      return Borrowed(*this, std::move(db));
    }
  }
  GL_ASSIGN(auto db, Db::open(path_, read_only_, busy_ms_));
  // Also for a SQLITE_OPEN_READONLY connection: query_only refuses writes
  // through an attached database or a pragma as well.
  GL_TRY(db->exec("PRAGMA query_only=1"));
  return Borrowed(*this, std::move(db));
}

void ReaderPool::give_back(std::unique_ptr<Db> db) {
  std::lock_guard<std::mutex> lk(mu_);
  if (idle_.size() < max_idle_) idle_.push_back(std::move(db));
}

}  // namespace granlab::server
