// The one handle on the store file that every part of the store works
// through (store.h): the writer connection behind its mutex, the change
// counter, the reader pool and the clock.
//
// One file in WAL mode (readers never block the writer), synchronous=FULL (an
// acknowledged report survives a power cut: docs/architecture.md, Nothing is
// lost), busy_timeout for other processes (`granlab-server token add` while
// the server runs). The schema is versioned (table schema_version) and migrated
// forward at open; see schema.cc for the tables and views.
//
// Concurrency: one writer connection behind a mutex (SQLite has one writer
// anyway) and a small pool of reader connections for queries, so a big
// GetTable or a Watch poll never delays a worker's Report.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <string>

#include "common/status.h"
#include "server/sqlite.h"

namespace granlab::server {

// Unix seconds now.
double wall_clock();

// One page of a listing, by key (keyset paging: stable while rows are
// added): rows whose key (k1, k2) comes after `after`, at most max_rows of
// them and, past the first, no more than about max_bytes. The default is
// everything (internal callers); the RPCs pass the server's page limits.
struct PageRequest {
  static constexpr std::int64_t kStart = std::numeric_limits<std::int64_t>::min();
  std::int64_t after1 = kStart, after2 = kStart;
  std::size_t max_rows = std::numeric_limits<std::size_t>::max();
  std::size_t max_bytes = std::numeric_limits<std::size_t>::max();
};
// Where a page ended: `more` when rows are left, from after (last1, last2).
struct PageEnd {
  bool more = false;
  std::int64_t last1 = 0, last2 = 0;
};

class Database {
 public:
  // Unix seconds. One clock stamps sweeps, jobs and tokens and decides when
  // a lease has expired, so that a test moves it instead of sleeping.
  using Clock = std::function<double()>;
  struct Options {
    int busy_timeout_ms = 5000;
    Clock clock = wall_clock;
  };
  // Refuses a file that is not SQLite, is damaged or holds another
  // application's tables, before anything is written; migrates the rest.
  static Result<std::unique_ptr<Database>> open(const std::string& path, Options opt);

  static int latest_schema_version();
  Result<int> schema_version();

  // The writer connection, held under the write mutex while this lives: a
  // helper that takes a Writer& is known to run inside the caller's lock.
  class Writer {
   public:
    Db& db() { return *d_.writer_; }
    std::int64_t next_seq() { return ++d_.seq_; }
    double now() const { return d_.now(); }

   private:
    friend class Database;
    explicit Writer(Database& d) : lk_(d.write_mu_), d_(d) {}
    std::unique_lock<std::mutex> lk_;
    Database& d_;
  };
  Writer write() { return Writer(*this); }
  Result<ReaderPool::Borrowed> read() { return readers_.borrow(); }
  double now() const { return clock_(); }

 private:
  Database(const std::string& path, Options opt);

  std::mutex write_mu_;
  std::unique_ptr<Db> writer_;
  // A store-wide change counter (held under write_mu_): stamped on every row
  // and checkpoint so "stored after the checkpoint" is exact, and on jobs so
  // Watch can ask "what changed since I last looked".
  std::int64_t seq_ = 0;
  ReaderPool readers_;
  Clock clock_;
};

}  // namespace granlab::server
