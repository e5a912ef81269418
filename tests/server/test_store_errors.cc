// Store errors, classified (server/store_fault.h): SQLite's codes become
// classes that say whether retrying can help; clients get the class in user
// terms and an error id, the server log the SQL, SQLite's message and the
// path under the same id.
#include <gtest/gtest.h>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <sstream>

#include "fault_util.h"
#include "server/store_fault.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;

TEST(StoreErrors, SqliteCodesFallInClassesThatSayWhetherRetryingHelps) {
  struct Case {
    int rc;
    StatusCode code;
    const char* tag;
  };
  const Case cases[] = {
      {SQLITE_BUSY, StatusCode::kUnavailable, "store busy"},
      {SQLITE_LOCKED, StatusCode::kUnavailable, "store busy"},
      {SQLITE_FULL, StatusCode::kResourceExhausted, "store full"},
      {SQLITE_READONLY, StatusCode::kIoError, "store read-only"},
      {SQLITE_READONLY_DBMOVED, StatusCode::kIoError, "store read-only"},
      {SQLITE_IOERR_WRITE, StatusCode::kIoError, "store I/O error"},
      {SQLITE_IOERR_FSYNC, StatusCode::kIoError, "store I/O error"},
      {SQLITE_CANTOPEN, StatusCode::kIoError, "store cannot be opened"},
      {SQLITE_CORRUPT, StatusCode::kDataLoss, "store damaged"},
      {SQLITE_CORRUPT_INDEX, StatusCode::kDataLoss, "store damaged"},
      {SQLITE_NOTADB, StatusCode::kDataLoss, "store damaged"},
      {SQLITE_ERROR, StatusCode::kInternal, "store error"},
      {SQLITE_CONSTRAINT_UNIQUE, StatusCode::kInternal, "store error"},
  };
  for (const Case& c : cases) {
    const Status s = sqlite_error(c.rc, "INSERT INTO states ... in /srv/granlab.db");
    EXPECT_EQ(s.code(), c.code) << "rc " << c.rc << ": " << s.ToString();
    EXPECT_EQ(s.message().rfind(c.tag, 0), 0u) << "rc " << c.rc << ": " << s.message();
  }
}

// Captures the default logger's lines for the test's lifetime.
class LogCapture {
 public:
  LogCapture() : old_(spdlog::default_logger()) {
    auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out_);
    spdlog::set_default_logger(std::make_shared<spdlog::logger>("capture", sink));
  }
  ~LogCapture() { spdlog::set_default_logger(old_); }
  std::string text() const { return out_.str(); }

 private:
  std::ostringstream out_;
  std::shared_ptr<spdlog::logger> old_;
};

std::string error_id(const std::string& message) {
  const auto at = message.find("error id ");
  return at == std::string::npos ? "" : message.substr(at + 9, 8);
}

TEST(StoreErrors, ClientsGetTheClassAndAnIdWhileTheLogKeepsTheSqlAndPath) {
  const std::string detail = "disk I/O error (in: INSERT INTO states(job_id, idx) VALUES (?, ?)) on /srv/x/granlab.db";
  for (int rc : {SQLITE_IOERR_WRITE, SQLITE_READONLY, SQLITE_CORRUPT, SQLITE_BUSY, SQLITE_ERROR}) {
    LogCapture log;
    const ClientError e = client_error(sqlite_error(rc, detail));
    for (const char* secret : {"INSERT", "/srv/x", "granlab.db", "disk I/O error", "code "})
      EXPECT_EQ(e.message.find(secret), std::string::npos) << rc << ": '" << secret << "' in " << e.message;
    const std::string id = error_id(e.message);
    ASSERT_EQ(id.size(), 8u) << e.message;
    EXPECT_NE(log.text().find("error id " + id + ": "), std::string::npos) << log.text();
    EXPECT_NE(log.text().find(detail), std::string::npos) << log.text();
  }
  const ClientError ro = client_error(sqlite_error(SQLITE_READONLY, detail));
  EXPECT_EQ(ro.message.rfind("store read-only: the server's store cannot be written; nothing was stored; an "
                             "administrator must fix it", 0), 0u) << ro.message;
  // The request's own faults keep their message: it names the field.
  const ClientError bad = client_error(Status::InvalidArgument("index = -1: must be >= 0"));
  EXPECT_EQ(bad.message, "index = -1: must be >= 0");
  EXPECT_EQ(bad.code, StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace granlab::server
