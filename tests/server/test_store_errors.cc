// Store errors, classified (server/store_fault.h): SQLite's codes become
// classes that say whether retrying can help; clients get the class in user
// terms and an error id, the server log the SQL, SQLite's message and the
// path under the same id; and granlab-server refuses to start on a file that
// is damaged, not SQLite, another application's, or holds stored text where
// it reads a number, with exit code 4 and a message that says how to recover.
#include <gtest/gtest.h>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <sstream>
#include <vector>

#include "fault_util.h"
#include "server/store_fault.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;

TEST(StoreErrors, SqliteCodesFallInClassesThatSayWhetherRetryingHelps) {
  // Each class with result codes that fall in it, primary and extended.
  struct Case {
    StatusCode code;
    const char* tag;
    std::vector<int> rcs;
  };
  const Case cases[] = {
      {StatusCode::kUnavailable, "store busy", {SQLITE_BUSY, SQLITE_LOCKED}},
      {StatusCode::kResourceExhausted, "store full", {SQLITE_FULL}},
      {StatusCode::kIoError, "store read-only", {SQLITE_READONLY, SQLITE_READONLY_DBMOVED}},
      {StatusCode::kIoError, "store I/O error", {SQLITE_IOERR_WRITE, SQLITE_IOERR_FSYNC, SQLITE_NOLFS}},
      {StatusCode::kIoError, "store cannot be opened", {SQLITE_CANTOPEN, SQLITE_PERM, SQLITE_AUTH}},
      {StatusCode::kDataLoss, "store damaged", {SQLITE_CORRUPT, SQLITE_CORRUPT_INDEX, SQLITE_NOTADB}},
      {StatusCode::kInternal, "store error", {SQLITE_ERROR, SQLITE_CONSTRAINT_UNIQUE}},
  };
  for (const Case& c : cases)
    for (int rc : c.rcs) {
      const Status s = sqlite_error(rc, "INSERT INTO states ... in /srv/granlab.db");
      EXPECT_EQ(s.code(), c.code) << "rc " << rc << ": " << s.ToString();
      EXPECT_EQ(s.message().rfind(c.tag, 0), 0u) << "rc " << rc << ": " << s.message();
    }
}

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
  EXPECT_EQ(ro.message.rfind("store read-only: the server's store cannot be written (file permissions, a read-only "
                             "mount); nothing was stored; an administrator must fix it (error id ", 0), 0u)
      << ro.message;
  // The request's own faults keep their message: it names the field.
  const ClientError bad = client_error(Status::InvalidArgument("index = -1: must be >= 0"));
  EXPECT_EQ(bad.message, "index = -1: must be >= 0");
  EXPECT_EQ(bad.code, StatusCode::kInvalidArgument);
}

// `granlab-server serve --db db`: its wait status (it must exit by itself)
// and its output.
struct Ran {
  int status = -1;
  std::string out;
};
Ran serve_on(const TempDir& dir, const std::string& db, const std::string& tag) {
  const std::string log = dir.file("serve-" + tag + ".log");
  Proc p({GRANLAB_SERVER_BIN, "serve", "--listen", "127.0.0.1:0", "--db", db, "--workers", "0"}, log);
  auto st = p.wait_for(30);
  Ran r;
  r.out = p.log();
  if (st) r.status = *st;
  return r;
}

void expect_refused(const Ran& r, const std::string& db, const std::string& problem, bool salvage = true) {
  ASSERT_TRUE(WIFEXITED(r.status)) << "still serving, or killed by a signal (status " << r.status << "):\n" << r.out;
  EXPECT_EQ(WEXITSTATUS(r.status), 4) << r.out;
  std::vector<std::string> wants = {"database '" + db + "' " + problem, "refusing to start", "from a backup",
                                    "another --db"};
  if (salvage) wants.push_back("`sqlite3 '" + db + "' .recover | sqlite3 NEW.db` and start with --db NEW.db");
  for (const std::string& want : wants)
    EXPECT_NE(r.out.find(want), std::string::npos) << "'" << want << "' not in:\n" << r.out;
}

// A granlab store with one sweep of 300 jobs (a few dozen pages), closed.
std::string real_store(const TempDir& dir, const std::string& tag) {
  const std::string db = dir.file(tag + ".db");
  ServerProc server(dir, db, 0, {}, tag);
  EXPECT_GT(server.port(), 0) << server.log();
  v1::SubmitSweepResponse resp;
  EXPECT_TRUE(user_stub(server.address())->SubmitSweep(LiveServer::ctx().get(), tiny_sweep(tag, 300, 2), &resp).ok());
  EXPECT_EQ(server.proc().stop(SIGTERM), 0) << server.log();
  return db;
}

void sql_write(const std::string& db, const std::string& sql) {
  sqlite3* h = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
  char* err = nullptr;
  EXPECT_EQ(sqlite3_exec(h, sql.c_str(), nullptr, nullptr, &err), SQLITE_OK) << (err ? err : "");
  sqlite3_free(err);
  sqlite3_close(h);
}

TEST(StoreErrors, ACorruptStoreIsRefusedAtStartWithHowToRecover) {
  TempDir dir;
  const std::string db = real_store(dir, "corrupt");
  // Overwrite eight pages in the middle of the file (not page 1, the header
  // and schema, which would make it "not a database" instead).
  const auto size = std::filesystem::file_size(db);
  ASSERT_GT(size, 40u * 4096) << "the store is too small to damage in the middle";
  {
    std::fstream f(db, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size / 2 / 4096 * 4096));
    const std::string junk(8 * 4096, '\xa5');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  const Ran r = serve_on(dir, db, "corrupt");
  expect_refused(r, db, "is damaged (PRAGMA quick_check: ");
  std::printf("[store errors] corrupt file: exit %d\n%s", WEXITSTATUS(r.status), r.out.c_str());
}

TEST(StoreErrors, AForeignSqliteFileIsRefusedAndLeftUnchanged) {
  TempDir dir;
  const std::string db = dir.file("notes.db");
  sql_write(db, "CREATE TABLE notes(id INTEGER PRIMARY KEY, body TEXT); INSERT INTO notes(body) VALUES ('mine');");
  const Ran r = serve_on(dir, db, "foreign");
  expect_refused(r, db, "is not a granlab store: it has no schema_version table but 1 table(s) of another "
                        "application (notes)", false);
  EXPECT_EQ(sql_one(db, "SELECT group_concat(name) FROM sqlite_master"), "notes") << "granlab tables were added";
  EXPECT_EQ(sql_one(db, "PRAGMA journal_mode"), "delete") << "the journal mode was changed";
  // The token commands open the store the same way.
  Proc tok({GRANLAB_SERVER_BIN, "token", "list", "--db", db}, dir.file("token.log"));
  auto st = tok.wait_for(30);
  ASSERT_TRUE(st && WIFEXITED(*st)) << tok.log();
  EXPECT_EQ(WEXITSTATUS(*st), 4) << tok.log();
  std::printf("[store errors] foreign file: exit %d\n%s", WEXITSTATUS(r.status), r.out.c_str());
}

TEST(StoreErrors, AFileThatIsNotSqliteIsRefused) {
  TempDir dir;
  const std::string db = dir.file("notes.txt");
  std::ofstream(db) << std::string(200, 'x') << "\nnot a database at all\n";
  const Ran r = serve_on(dir, db, "text");
  expect_refused(r, db, "is not an SQLite database or is damaged (");
  EXPECT_NE(r.out.find("file is not a database"), std::string::npos) << r.out;
  EXPECT_EQ(slurp(db).substr(0, 10), std::string(10, 'x'));
  std::printf("[store errors] not SQLite: exit %d\n%s", WEXITSTATUS(r.status), r.out.c_str());
}

// Text where the store reads an integer (a sequence number; SQLite keeps
// text in an INTEGER column) used to reach std::stoll and end the server
// with an uncaught exception: SIGABRT, exit status 134.
TEST(StoreErrors, StoredTextThatIsNotANumberIsDamageNotACrash) {
  TempDir dir;
  const std::string db = real_store(dir, "seq");
  sql_write(db, "UPDATE jobs SET changed_seq = 'x1' WHERE id = 1");
  const Ran r = serve_on(dir, db, "seq");
  expect_refused(r, db, "is damaged (");
  EXPECT_NE(r.out.find("gave 'x1', not an integer"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace granlab::server
