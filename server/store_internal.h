// Private to the store's translation units (store*.cc): the reader-pool
// borrow and the small helpers more than one of them uses.
#pragma once

#include <chrono>
#include <cstdint>
#include <ctime>
#include <memory>
#include <string>

#include "server/sqlite.h"
#include "server/store.h"

namespace granlab::server {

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

// FailedPrecondition "job N is STATE; WHY": the answer of a call that needs
// a running job (heartbeat, report, checkpoint, complete, fail, release).
inline Status job_not_running(std::int64_t job_id, JobState status, const std::string& why) {
  return Status::FailedPrecondition("job " + std::to_string(job_id) + " is " + job_state_name(status) + "; " + why);
}

// Steps `st` through one page of rows: add_row(st) takes a row and returns
// the bytes it holds, until max_rows rows or, once a row is in, max_bytes
// bytes. Returns whether rows are left after the page.
template <class AddRow>
Result<bool> read_page(Stmt& st, const PageRequest& page, AddRow&& add_row) {
  std::size_t rows = 0, bytes = 0;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) return false;
    if (rows >= page.max_rows || (rows > 0 && bytes >= page.max_bytes)) return true;
    bytes += add_row(st);
    ++rows;
  }
}

inline std::string iso_time(double unix_s) {
  const auto t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

inline std::string iso_now() {
  return iso_time(std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count());
}

}  // namespace granlab::server
