// The dashboard's own read-only SQLite connections to the store file.
//
// Opened SQLITE_OPEN_READONLY plus `query_only`, so nothing served over HTTP
// can write, and kept apart from the Store's connections so a page load never
// waits on the Store's locks. In WAL mode a reader sees the last committed
// snapshot and never blocks the writer; every query here is one short
// statement (paginated or chunked), so no read transaction stays open while
// a slow client drains a response.
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "server/sqlite.h"

namespace granlab::server::http {

class ReadPool {
 public:
  ReadPool(std::string path, int busy_timeout_ms) : path_(std::move(path)), busy_ms_(busy_timeout_ms) {}

  // A borrowed connection; returned to the pool when it goes out of scope.
  class Lease {
   public:
    Lease(ReadPool& p, std::unique_ptr<Db> db) : p_(p), db_(std::move(db)) {}
    Lease(Lease&& o) noexcept : p_(o.p_), db_(std::move(o.db_)) {}
    ~Lease() {
      if (db_) p_.give_back(std::move(db_));
    }
    Db& db() { return *db_; }

   private:
    ReadPool& p_;
    std::unique_ptr<Db> db_;
  };

  Result<Lease> lease();

 private:
  void give_back(std::unique_ptr<Db> db);
  std::string path_;
  int busy_ms_;
  std::mutex mu_;
  std::vector<std::unique_ptr<Db>> idle_;
};

}  // namespace granlab::server::http
