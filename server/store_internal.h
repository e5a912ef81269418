// Private to the store's translation units (store*.cc, queue.cc): the small
// helpers more than one of them uses.
#pragma once

#include <cstdint>
#include <ctime>
#include <string>

#include "server/sqlite.h"
#include "server/store_db.h"
#include "server/store_sweeps.h"

namespace granlab::server {

// The job's state if `lease_id` is its current lease and has not expired by
// the store's clock, else FailedPrecondition (store_lease.cc).
Result<JobState> check_lease(Database::Writer& w, std::int64_t job_id, std::int64_t lease_id);

// Deletes a job's rows that its next run will reproduce, inside the caller's
// write transaction: it is queued again (store_lease.cc).
Status rewind_to_checkpoint(Database::Writer& w, std::int64_t job_id);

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

}  // namespace granlab::server
