// A thin RAII layer over the SQLite C API: a connection with a cache of
// prepared statements, a statement handle that resets itself, and a
// transaction guard that rolls back unless committed. Errors are
// granlab::Status values classified by store_fault.h and carrying SQLite's
// own message (for the log); nothing throws.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "common/status.h"
#include "server/store_fault.h"  // sqlite_error, is_store_busy, is_store_full

namespace granlab::server {

class Db;

// A prepared statement borrowed from a Db's cache. Binding indices are
// 1-based (as in SQLite), column indices 0-based. The destructor resets the
// statement and clears its bindings so the cached copy is ready for reuse.
class Stmt {
 public:
  Stmt(sqlite3_stmt* s, sqlite3* db) : s_(s), db_(db) {}
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt(Stmt&& o) noexcept : s_(o.s_), db_(o.db_) { o.s_ = nullptr; }
  ~Stmt();

  Stmt& bind(int i, std::int64_t v);
  Stmt& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Stmt& bind(int i, bool v) { return bind(i, static_cast<std::int64_t>(v ? 1 : 0)); }
  Stmt& bind(int i, double v);
  Stmt& bind(int i, std::optional<double> v);
  Stmt& bind(int i, std::string_view text);
  Stmt& bind(int i, const char* text) { return bind(i, std::string_view(text)); }
  Stmt& bind(int i, const std::string& text) { return bind(i, std::string_view(text)); }
  Stmt& bind_blob(int i, std::string_view bytes);
  Stmt& bind_null(int i);
  // Binds the values to parameters 1, 2, ... in order.
  template <class... V>
  Stmt& bind_all(const V&... v) {
    int i = 0;
    (bind(++i, v), ...);
    return *this;
  }

  // One step: true when a row is available, false when done.
  Result<bool> step();
  // Runs a statement that returns no rows (or ignores them).
  Status run();

  bool is_null(int c) const;
  int type(int c) const;  // SQLITE_INTEGER, SQLITE_FLOAT, SQLITE_TEXT, SQLITE_BLOB or SQLITE_NULL
  std::int64_t i64(int c) const;
  double f64(int c) const;
  std::optional<double> opt_f64(int c) const;
  std::optional<std::int64_t> opt_i64(int c) const;
  std::string text(int c) const;
  std::string blob(int c) const;
  int columns() const;
  std::string column_name(int c) const;

 private:
  sqlite3_stmt* s_;
  sqlite3* db_;
  Status bind_error_;  // the first failed bind, reported by step()
  void note(int rc, int i);
};

class Db {
 public:
  // Opens (creating if needed) a database file. Sets busy_timeout so a
  // concurrent writer (another process, e.g. `granlab-server token add`)
  // makes us wait instead of failing with SQLITE_BUSY.
  static Result<std::unique_ptr<Db>> open(const std::string& path, bool read_only, int busy_timeout_ms);
  ~Db();
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;

  // Runs one or more statements with no parameters.
  Status exec(std::string_view sql);
  // A single-row, single-column text result (for pragmas).
  Result<std::string> query_text(const std::string& sql);
  // A single-row, single-column integer result (0 when there is no row).
  // Stored text that is not an integer is the store damaged, not a crash.
  Result<std::int64_t> query_int(const std::string& sql);
  // Prepares (once per connection) and returns a statement ready to bind.
  Result<Stmt> prepare(const std::string& sql);

  std::int64_t last_insert_rowid() const { return sqlite3_last_insert_rowid(db_); }
  int changes() const { return sqlite3_changes(db_); }
  sqlite3* raw() { return db_; }
  Status error(const std::string& what) const;

 private:
  explicit Db(sqlite3* db) : db_(db) {}
  sqlite3* db_;
  std::unordered_map<std::string, sqlite3_stmt*> cache_;
};

// BEGIN IMMEDIATE ... COMMIT; rolls back in the destructor unless committed.
// IMMEDIATE takes the write lock up front, so a read-then-write transaction
// (such as a lease) cannot be overtaken by another writer in between.
class Txn {
 public:
  static Result<std::unique_ptr<Txn>> begin(Db& db);
  ~Txn();
  Status commit();

 private:
  explicit Txn(Db& db) : db_(db) {}
  Db& db_;
  bool open_ = true;
};

// Reader connections to one file, opened on demand with `query_only` (SQLite
// refuses writes through them) and kept for reuse: in WAL mode a reader sees
// the last committed snapshot and never waits for the writer. The store has
// one (through its Database), the dashboard its own of SQLITE_OPEN_READONLY
// connections, so that nothing served over HTTP can write.
class ReaderPool {
 public:
  ReaderPool(std::string path, bool read_only, int busy_timeout_ms, std::size_t max_idle)
      : path_(std::move(path)), read_only_(read_only), busy_ms_(busy_timeout_ms), max_idle_(max_idle) {}
  ReaderPool(const ReaderPool&) = delete;
  ReaderPool& operator=(const ReaderPool&) = delete;

  // A connection borrowed from the pool, given back when it goes out of scope.
  class Borrowed {
   public:
    Borrowed(ReaderPool& p, std::unique_ptr<Db> db) : p_(p), db_(std::move(db)) {}
    Borrowed(Borrowed&& o) noexcept : p_(o.p_), db_(std::move(o.db_)) {}
    ~Borrowed() {
      if (db_) p_.give_back(std::move(db_));
    }
    Db& db() { return *db_; }

   private:
    ReaderPool& p_;
    std::unique_ptr<Db> db_;
  };

  Result<Borrowed> borrow();

 private:
  void give_back(std::unique_ptr<Db> db);
  std::string path_;
  bool read_only_;
  int busy_ms_;
  std::size_t max_idle_;  // connections beyond what the callers' threads use would never be reused
  std::mutex mu_;
  std::vector<std::unique_ptr<Db>> idle_;
};

}  // namespace granlab::server
