// Store faults inflicted on a running granlab-server (real processes):
//
//  * another process (this test) holds the database in a long write
//    transaction, longer than the server's 5 s busy timeout;
//  * the disk is full: the database lives on a size-limited tmpfs that the
//    test fills up (needs root for mount; skipped otherwise).
//
// Requests that need the store answer with a clear error (UNAVAILABLE
// "store busy", RESOURCE_EXHAUSTED "store full") and store nothing; the
// worker keeps its rows and retries with backoff until they are stored; once
// the fault is gone the job finishes with exactly the rows of an
// uninterrupted run, and PRAGMA integrity_check is ok.
#include <gtest/gtest.h>

#include <sys/mount.h>

#include "fault_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;

// Waits until the job has stored at least `n` states.
bool wait_states(const std::string& db, int n, double s) {
  const auto end = Clock::now() + std::chrono::duration<double>(s);
  while (Clock::now() < end) {
    if (std::atoi(sql_one(db, "SELECT IFNULL(MAX(states_done), 0) FROM jobs").c_str()) >= n) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

bool wait_done(const std::string& db, double s) {
  const auto end = Clock::now() + std::chrono::duration<double>(s);
  while (Clock::now() < end) {
    if (unfinished_jobs(db) == 0) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

// A server on `db` with a sweep of one seed and a worker of our own on it.
// The lease (120 s) outlasts every fault below: a heartbeat cannot renew it
// while the store refuses writes, and no job may change hands meanwhile.
struct SweepUnderFault {
  SweepUnderFault(const TempDir& dir, const std::string& db)
      : server(dir, db, 0, {"--lease-seconds", "120"}, "a"), user(user_stub(server.address())) {}
  ServerProc server;
  std::unique_ptr<v1::Granlab::Stub> user;
  v1::SubmitSweepResponse sweep;
  Proc worker;

  // Submits the sweep and waits for three stored states. Six cycles (about
  // 60 states) leave the job running well past the fault, however the test
  // thread is scheduled.
  void start(const TempDir& dir, const std::string& db, const char* name) {
    ASSERT_GT(server.port(), 0) << server.log();
    ASSERT_TRUE(user->SubmitSweep(LiveServer::ctx().get(), tiny_sweep(name, 1, 6), &sweep).ok());
    worker = start_worker(dir, server.address(), "w", 0.2);
    ASSERT_TRUE(wait_states(db, 3, 60)) << worker.log();
  }
};

TEST(FaultsStore, ADatabaseLockedByAnotherProcessDelaysButLosesNothing) {
  TempDir dir;
  const std::string db = dir.file("locked.db");
  SweepUnderFault run(dir, db);
  ASSERT_NO_FATAL_FAILURE(run.start(dir, db, "locked"));
  auto& [server, user, sweep, worker] = run;

  // The long write transaction, from this process (not the server's).
  sqlite3* h = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
  // The worker reports every few ms: wait for the server's write in flight
  // to finish rather than failing to take the lock (CI saw SQLITE_BUSY here).
  sqlite3_busy_timeout(h, 10000);
  // Pause the worker while taking the lock so its stream of commits cannot
  // starve the busy handler on a slow disk; it resumes against the lock.
  ::kill(worker.pid(), SIGSTOP);
  const int begin_rc = sqlite3_exec(h, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr);
  ::kill(worker.pid(), SIGCONT);
  ASSERT_EQ(begin_rc, SQLITE_OK) << sqlite3_errmsg(h);
  const auto locked_at = Clock::now();
  ASSERT_EQ(unfinished_jobs(db), 1) << "the job ended before the lock was taken";
  const std::string states_locked = sql_one(db, "SELECT COUNT(*) FROM states");

  // A user request that must write: refused clearly after the busy timeout, nothing stored.
  v1::SubmitSweepResponse resp;
  grpc::Status s = user->SubmitSweep(LiveServer::ctx("", 30).get(), tiny_sweep("during", 1, 2, 50), &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
  EXPECT_NE(s.error_message().find("store busy"), std::string::npos) << s.error_message();
  EXPECT_NE(s.error_message().find("nothing was stored"), std::string::npos) << s.error_message();
  // Reads still work (WAL readers do not wait for the writer).
  v1::GetSweepRequest gs;
  gs.set_sweep_id(sweep.sweep_id());
  v1::Sweep sw;
  EXPECT_TRUE(user->GetSweep(LiveServer::ctx().get(), gs, &sw).ok());
  // Hold the lock until the worker has been refused too (its report queues
  // behind the submit and any heartbeat on the one writer connection, and
  // waits its own 5 s), for two busy timeouts and a bit at least, at most 40 s.
  const auto floor = locked_at + std::chrono::seconds(11), cap = locked_at + std::chrono::seconds(40);
  while (Clock::now() < cap && (Clock::now() < floor || worker.log().find("store busy") == std::string::npos))
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const double held_s = std::chrono::duration<double>(Clock::now() - locked_at).count();
  EXPECT_EQ(sql_one(db, "SELECT COUNT(*) FROM states"), states_locked) << "a write got past the lock";
  ASSERT_EQ(sqlite3_exec(h, "COMMIT", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(h);

  ASSERT_TRUE(wait_done(db, 90)) << worker.log();
  const std::string wlog = worker.log();
  EXPECT_NE(wlog.find("store busy"), std::string::npos) << wlog;
  EXPECT_NE(wlog.find("delivered after"), std::string::npos) << wlog;
  EXPECT_EQ(sql_one(db, "SELECT COUNT(*) FROM sweeps"), "1") << "the refused sweep was stored";
  const auto rows = expect_job_matches_reference(dir, db, 1);
  EXPECT_EQ(sql_one(db, "PRAGMA integrity_check"), "ok");
  EXPECT_NE(server.log().find("store busy"), std::string::npos);
  std::printf("[faults] store locked %.1f s: %lld rows compared, 0 lost\n", held_s, static_cast<long long>(rows));
}

// A tmpfs of `mb` MiB mounted on `dir` for the test's lifetime.
class Tmpfs {
 public:
  Tmpfs(const std::string& dir, int mb) : dir_(dir) {
    std::filesystem::create_directories(dir);
    const std::string opts = "size=" + std::to_string(mb) + "m";
    ok_ = ::mount("tmpfs", dir.c_str(), "tmpfs", 0, opts.c_str()) == 0;
    if (!ok_) error_ = std::strerror(errno);
  }
  ~Tmpfs() {
    if (ok_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }

 private:
  std::string dir_, error_;
  bool ok_ = false;
};

// Fills the file system of `path` with a file of zeros until ENOSPC.
std::int64_t fill(const std::string& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<char> buf(64 << 10, 0);
  std::int64_t n = 0;
  for (;;) {
    const ssize_t w = ::write(fd, buf.data(), buf.size());
    if (w <= 0) break;
    n += w;
  }
  for (;;) {  // the last few bytes
    const ssize_t w = ::write(fd, buf.data(), 512);
    if (w <= 0) break;
    n += w;
  }
  ::close(fd);
  return n;
}

TEST(FaultsStore, AFullDiskIsRefusedCleanlyAndTheWorkerWaitsWithItsRows) {
  TempDir dir;
  Tmpfs fs(dir.file("small"), 16);
  if (!fs.ok()) GTEST_SKIP() << "cannot mount a small tmpfs here (" << fs.error() << "; needs root)";
  const std::string db = dir.file("small") + "/full.db";
  SweepUnderFault run(dir, db);
  ASSERT_NO_FATAL_FAILURE(run.start(dir, db, "full"));
  auto& [server, user, sweep, worker] = run;

  const std::string filler = dir.file("small") + "/filler";
  const std::int64_t filled = fill(filler);
  ASSERT_GT(filled, 0);
  ASSERT_EQ(unfinished_jobs(db), 1) << "the job ended before the disk was full";
  // A large sweep needs many new pages: refused, nothing stored.
  v1::SubmitSweepResponse resp;
  auto big = tiny_sweep("too big for the disk", 1000, 2, 1);
  big.mutable_spec()->add_mu(0.1);
  big.mutable_spec()->add_mu(0.2);
  grpc::Status s = user->SubmitSweep(LiveServer::ctx("", 60).get(), big, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("store full"), std::string::npos) << s.error_message();
  EXPECT_EQ(sql_one(db, "SELECT COUNT(*) FROM sweeps"), "1");
  // The worker meets the full disk too (its rows and checkpoints need pages)
  // and keeps retrying; give it a few seconds of it.
  const auto end = Clock::now() + std::chrono::seconds(20);
  while (Clock::now() < end && worker.log().find("store full") == std::string::npos)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const bool worker_hit = worker.log().find("store full") != std::string::npos;
  std::this_thread::sleep_for(std::chrono::seconds(2));
  std::filesystem::remove(filler);

  ASSERT_TRUE(wait_done(db, 90)) << worker.log();
  EXPECT_TRUE(worker_hit) << "the worker never met the full disk:\n" << worker.log();
  if (worker_hit) {
    EXPECT_NE(worker.log().find("delivered after"), std::string::npos) << worker.log();
  }
  const auto rows = expect_job_matches_reference(dir, db, 1);
  EXPECT_EQ(sql_one(db, "PRAGMA integrity_check"), "ok");
  EXPECT_EQ(sql_one(db, "SELECT COUNT(*) FROM sweeps"), "1");
  std::printf("[faults] disk full (%lld bytes of filler): %lld rows compared, 0 lost\n",
              static_cast<long long>(filled), static_cast<long long>(rows));
}

}  // namespace
}  // namespace granlab::server
