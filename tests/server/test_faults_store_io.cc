// A disk that fails under a running granlab-server (real processes, a real
// kernel I/O error): the store lives on an ext4 image on a loop device, which
// the test shuts down mid-run (EXT4_IOC_SHUTDOWN: from then on every read and
// write of it fails with EIO, as on a dying disk). Needs root; skipped
// otherwise.
//
// A client gets INTERNAL "store I/O error ..." or DATA_LOSS "store damaged
// ..." (SQLite reads EIO after a failed write as a malformed file) with an
// error id and no path or SQL; the server log has both under that id. The worker retries its call
// kServerFaultRetries (5) times with backoff, gives it up, leaves the job to
// its lease and backs off in its lease loop. Once the disk is mounted again,
// the acknowledged rows are all there and the job finishes with exactly the
// rows of an uninterrupted run.
#include <gtest/gtest.h>

#include <linux/types.h>
#include <sys/ioctl.h>
#include <sys/mount.h>

#include "fault_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;

// From linux/ext4.h (not a uapi header everywhere).
constexpr unsigned long kExt4IocShutdown = _IOR('X', 125, __u32);
constexpr __u32 kExt4GoingFlagsNoLogFlush = 0x2;

class Ext4Disk {
 public:
  Ext4Disk(std::string image, std::string dir) : image_(std::move(image)), dir_(std::move(dir)) {
    std::filesystem::create_directories(dir_);
    const std::string mk = "truncate -s 64M '" + image_ + "' && mkfs.ext4 -q -F '" + image_ + "' >/dev/null 2>&1";
    ok_ = ::geteuid() == 0 && std::system(mk.c_str()) == 0 && mount();
  }
  ~Ext4Disk() { umount(); }
  bool ok() const { return ok_; }
  bool mount() {
    const std::string cmd = "mount -o loop '" + image_ + "' '" + dir_ + "' 2>/dev/null";
    mounted_ = std::system(cmd.c_str()) == 0;
    return mounted_;
  }
  void umount() {
    if (mounted_ && ::umount2(dir_.c_str(), 0) != 0) ::umount2(dir_.c_str(), MNT_DETACH);
    mounted_ = false;
  }
  bool shutdown() const {
    const int fd = ::open(dir_.c_str(), O_RDONLY);
    __u32 flags = kExt4GoingFlagsNoLogFlush;
    const bool done = fd >= 0 && ::ioctl(fd, kExt4IocShutdown, &flags) == 0;
    if (fd >= 0) ::close(fd);
    return done;
  }

 private:
  std::string image_, dir_;
  bool ok_ = false, mounted_ = false;
};

bool wait_log(const Proc& p, const std::string& text, double s) {
  const auto end = Clock::now() + std::chrono::duration<double>(s);
  while (Clock::now() < end) {
    if (p.log().find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

bool wait_sql(const std::string& db, const std::string& sql, const std::string& want, double s) {
  const auto end = Clock::now() + std::chrono::duration<double>(s);
  while (Clock::now() < end) {
    if (sql_one(db, sql) == want) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

// Lines of `log` before the first that holds `stop`, that hold `what`.
int count_before(const std::string& log, const std::string& what, const std::string& stop) {
  std::istringstream in(log);
  int n = 0;
  for (std::string line; std::getline(in, line) && line.find(stop) == std::string::npos;)
    n += line.find(what) != std::string::npos;
  return n;
}

std::string line_with(const std::string& log, const std::string& what) {
  const auto at = log.find(what);
  if (at == std::string::npos) return "";
  const auto from = log.rfind('\n', at);
  const auto to = log.find('\n', at);
  return log.substr(from == std::string::npos ? 0 : from + 1, to == std::string::npos ? to : to - from - 1);
}

std::string error_id(const std::string& message) {
  const auto at = message.find("error id ");
  return at == std::string::npos ? "" : message.substr(at + 9, 8);
}

// `s` is INTERNAL "store I/O error: ..." or DATA_LOSS "store damaged: ...",
// or, for a call that needed a new reader connection after the disk failed
// (every pooled one busy), INTERNAL "store cannot be opened: ...", as the
// server's log line for its error id says, and names neither the store's
// directory nor the statement nor SQLite's message.
void expect_classified(const grpc::Status& s, const std::string& logged, const std::string& dir) {
  const bool io = logged.find("error: store I/O error: ") != std::string::npos;
  const bool damaged = logged.find("data loss: store damaged: ") != std::string::npos;
  const bool cant_open = logged.find("error: store cannot be opened: ") != std::string::npos;
  ASSERT_TRUE(io || damaged || cant_open) << "log line: '" << logged << "' for " << s.error_message();
  if (!cant_open) {
    EXPECT_NE(logged.find(" (in: "), std::string::npos) << "the statement is not logged: " << logged;
  }
  if (io) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
    EXPECT_EQ(s.error_message().rfind("store I/O error: the server's disk failed to read or write its store; "
                                      "nothing was stored; an administrator must fix it (error id ", 0), 0u)
        << s.error_message();
  } else if (cant_open) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
    EXPECT_EQ(s.error_message().rfind("store cannot be opened: the server cannot open its store file (moved, "
                                      "removed, not permitted, or its disk failed); nothing was stored; an "
                                      "administrator must fix it (error id ", 0), 0u)
        << s.error_message();
  } else {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::DATA_LOSS) << s.error_message();
    EXPECT_EQ(s.error_message().rfind("store damaged: the server's store reads as corrupt (a damaged file or a "
                                      "failing disk); nothing was stored; an administrator must fix it (error id ", 0),
              0u)
        << s.error_message();
  }
  for (const std::string& secret : {dir, std::string("(in: "), std::string("BEGIN"), std::string("INSERT"),
                                    std::string("disk I/O error"), std::string("malformed"), std::string("code ")})
    EXPECT_EQ(s.error_message().find(secret), std::string::npos) << secret << " in " << s.error_message();
}

TEST(FaultsStore, ADiskFailingMidRunIsClassifiedAndTheWorkerGivesUpAfterFiveRetries) {
  TempDir dir;
  Ext4Disk disk(dir.file("disk.img"), dir.file("disk"));
  if (!disk.ok()) GTEST_SKIP() << "cannot mount an ext4 image on a loop device here (needs root)";
  const std::string db = dir.file("disk") + "/io.db";
  const int port = free_port();
  auto server = std::make_unique<ServerProc>(dir, db, port, std::vector<std::string>{"--lease-seconds", "2"}, "a");
  ASSERT_GT(server->port(), 0) << server->log();
  auto user = user_stub(server->address());
  v1::SubmitSweepResponse sweep;
  // Six cycles: the job is still running when the disk fails, however the test thread is scheduled.
  ASSERT_TRUE(user->SubmitSweep(LiveServer::ctx().get(), tiny_sweep("io", 1, 6), &sweep).ok());
  Proc worker = start_worker(dir, server->address(), "w", 0.2);
  ASSERT_TRUE(wait_sql(db, "SELECT states_done >= 3 FROM jobs WHERE id = 1", "1", 60)) << worker.log();

  // Paused so that the user's call is the first write to meet the dead disk.
  ::kill(worker.pid(), SIGSTOP);
  ASSERT_EQ(sql_one(db, "SELECT status FROM jobs WHERE id = 1"), "running") << "the job ended before the disk failed";
  ASSERT_TRUE(disk.shutdown()) << std::strerror(errno);
  v1::SubmitSweepResponse resp;
  const grpc::Status s = user->SubmitSweep(LiveServer::ctx().get(), tiny_sweep("during", 1, 2, 50), &resp);
  ::kill(worker.pid(), SIGCONT);
  // Which class a call meets first depends on what reached the disk first:
  // SQLite reads an EIO after a failed write as a malformed file. Either way
  // the code is the one of the class the log names under the same id.
  const std::string id = error_id(s.error_message());
  ASSERT_EQ(id.size(), 8u) << s.error_message();
  const std::string logged = line_with(server->log(), "error id " + id + ": ");
  expect_classified(s, logged, dir.file("disk"));
  v1::GetSweepRequest gs;
  gs.set_sweep_id(sweep.sweep_id());
  v1::Sweep sw;
  const grpc::Status r = user->GetSweep(LiveServer::ctx().get(), gs, &sw);
  expect_classified(r, line_with(server->log(), "error id " + error_id(r.error_message()) + ": "), dir.file("disk"));

  // The worker's call meets the fault too: five retries, then it gives up
  // the call, abandons the job and backs off in its lease loop.
  ASSERT_TRUE(wait_log(worker, "giving up after 5 retries", 90)) << worker.log();
  const std::string wlog = worker.log();
  EXPECT_EQ(count_before(wlog, "server fault, retry ", "giving up after"), 5) << wlog;
  EXPECT_NE(wlog.find("server fault, retry 5 of 5"), std::string::npos) << wlog;
  EXPECT_NE(wlog.find("abandoned at state"), std::string::npos) << wlog;
  EXPECT_EQ(wlog.find("failed:"), std::string::npos) << "the worker failed the job:\n" << wlog;
  ASSERT_TRUE(wait_log(worker, "cannot lease jobs", 30)) << worker.log();
  EXPECT_FALSE(worker.wait_for(0.1).has_value()) << "the worker exited:\n" << worker.log();
  std::printf("[faults] disk failed mid-run: client got \"%s\"\n  server logged: %s\n  worker: %d retries, then gave "
              "up:\n",
              s.error_message().c_str(), logged.c_str(), count_before(wlog, "server fault, retry ", "giving up"));
  std::istringstream lines(wlog);
  for (std::string line; std::getline(lines, line);)
    for (const char* w : {"server fault", "giving up", "abandoned", "cannot lease"})
      if (line.find(w) != std::string::npos) {
        std::printf("    %s\n", line.c_str());
        break;
      }

  // The disk back (its journal replayed): nothing acknowledged is lost, and
  // the job, queued again, finishes with the rows of an uninterrupted run.
  worker.kill9();
  server.reset();
  disk.umount();
  ASSERT_TRUE(disk.mount());
  EXPECT_EQ(sql_one(db, "PRAGMA integrity_check"), "ok");
  EXPECT_EQ(sql_one(db, "SELECT status FROM jobs WHERE id = 1"), "running");
  EXPECT_EQ(sql_one(db, "SELECT COUNT(*) = MAX(idx) + 1 FROM states WHERE job_id = 1"), "1");
  server = std::make_unique<ServerProc>(dir, db, port, std::vector<std::string>{"--lease-seconds", "2"}, "b");
  ASSERT_GT(server->port(), 0) << server->log();
  worker = start_worker(dir, server->address(), "w2", 0.2);
  ASSERT_TRUE(wait_sql(db, "SELECT status FROM jobs WHERE id = 1", "done", 120)) << worker.log();
  const auto rows = expect_job_matches_reference(dir, db, 1);
  EXPECT_EQ(sql_one(db, "SELECT COUNT(*) FROM sweeps"), "1") << "the refused sweep was stored";
  std::printf("[faults] disk back: %lld rows compared, 0 lost\n", static_cast<long long>(rows));
}

}  // namespace
}  // namespace granlab::server
