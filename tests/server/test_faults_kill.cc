// Processes killed for real (docs/architecture.md, "Nothing is lost").
//
// Workers: granlab-worker processes serve a server with a 1 s lease and
// checkpoint every 0.2 s; the test SIGKILLs a random worker at random
// moments, counting the kills that hit a worker holding a running job, and
// starts a replacement each time (each kill picks a worker holding a job,
// every third one a job with a stored checkpoint). The server requeues each killed job when
// its lease expires, another worker resumes it from the last checkpoint, and
// every job's stored rows must equal, row by row, an uninterrupted
// standalone run of the same scene (every field except wall_s, compared as
// the shortest round-trip text of each number, so bitwise), with state
// indices 0..n-1 and no duplicate.
//
// Server: SIGKILLed at random moments of a sweep and restarted on the same
// database and port; the workers and a `granlab watch` reconnect by
// themselves. No job or row may be lost or duplicated.
//
// GRANLAB_LONG=1 runs the FaultsLong.* variants (more trials; label `long`).
#include <gtest/gtest.h>

#include <functional>
#include <optional>

#include "fault_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;

std::string hostname() {
  char b[256] = {};
  ::gethostname(b, sizeof b - 1);
  return b;
}

struct KillCounts {
  int kills = 0, mid_job = 0, jobs = 0;
  std::int64_t rows = 0;
  std::vector<std::pair<std::string, std::string>> held;  // (worker id, job id) of each mid-job kill
};

// A live worker holding a running job (one that already has a stored
// checkpoint if `checkpointed`), once there is one, waiting at most 5 s.
// Tiny jobs take a fraction of a second, so a kill at a random moment mostly
// finds its worker idle; and on a slow build (sanitizers) it mostly lands
// before a job's first checkpoint. So each kill picks a worker that holds a
// job, and every third one a job with a checkpoint: the resume path is
// exercised whatever the machine's speed.
std::optional<size_t> live_holder(const std::string& db, bool checkpointed, const std::vector<std::string>& live) {
  const std::string sql = std::string("SELECT j.worker_id FROM jobs j ") +
                          (checkpointed ? "JOIN checkpoints c ON c.job_id = j.id " : "") +
                          "WHERE j.status = 'running'";
  const auto until = Clock::now() + std::chrono::seconds(5);
  while (Clock::now() < until) {
    // A killed worker's job stays running until its lease expires: only live holders count.
    for (const auto& r : sql_rows(db, sql))
      for (size_t i = 0; i < live.size(); ++i)
        if (live[i] == r[0]) return i;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return std::nullopt;
}

// After the kills, once every job is done: each job's rows are the
// reference run's, every kill of a running job cost its lease (or landed
// after its Complete was sent), and some lease resumed from a checkpoint.
void check_after_kills(const TempDir& dir, const std::string& db, const std::string& slog, KillCounts& k) {
  const auto ids = sql_rows(db, "SELECT id FROM jobs ORDER BY id");
  k.jobs = static_cast<int>(ids.size());
  for (const auto& r : ids) k.rows += expect_job_matches_reference(dir, db, std::atoll(r[0].c_str()));
  EXPECT_EQ(sql_one(db, "SELECT COUNT(*) FROM jobs WHERE status <> 'done'"), "0");
  // A kill that lands between the lease reply and the worker's first
  // heartbeat expires as an unheard lease, which is not an attempt.
  const int expired =
      std::atoi(sql_one(db, "SELECT IFNULL(SUM(attempts + unheard_leases), 0) FROM jobs").c_str());
  // A kill that lands while the worker's Complete is already on the wire
  // still finishes the job (the server reads the request the dead process
  // sent): that job is done under the killed worker's id and no lease
  // expires. Every other mid-job kill must cost its lease.
  int completed_in_flight = 0;
  for (const auto& [wid, job] : k.held)
    completed_in_flight += sql_one(db, "SELECT COUNT(*) FROM jobs WHERE id = " + job + " AND status = 'done' AND "
                                       "worker_id = '" + wid + "'") == "1";
  EXPECT_GE(expired, k.mid_job - completed_in_flight) << "every kill of a running job costs its lease";
  // Resumed leases, from the server's log ("job N leased ... resuming at state K").
  int resumed = 0;
  for (size_t p = slog.find("resuming at state"); p != std::string::npos; p = slog.find("resuming at state", p + 1))
    ++resumed;
  EXPECT_GE(resumed, 1) << "no lease resumed from a checkpoint";
  std::printf("[faults] worker SIGKILL: %d kills, %d mid-job (%d of them after the job's Complete was sent), "
              "%d expired leases, %d resumed from a checkpoint, %d jobs, %lld rows compared, 0 differing\n",
              k.kills, k.mid_job, completed_in_flight, expired, resumed, k.jobs, static_cast<long long>(k.rows));
}

// SIGKILLs random workers until `want` kills hit a running job.
KillCounts worker_kill_trials(int want, std::uint64_t seed) {
  KillCounts k;
  TempDir dir;
  const std::string db = dir.file("kill.db");
  ServerProc server(dir, db, 0, {"--lease-seconds", "1", "--max-attempts", "1000"}, "a");
  EXPECT_GT(server.port(), 0) << server.log();
  if (server.port() <= 0) return k;
  auto user = user_stub(server.address());

  std::mt19937_64 rng(seed);
  int next_seed = 1;
  auto submit = [&](int seeds) {
    v1::SubmitSweepResponse resp;
    auto req = tiny_sweep("kill", seeds, 2, next_seed);
    next_seed += seeds;
    grpc::Status s = user->SubmitSweep(LiveServer::ctx().get(), req, &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
  };
  submit(3);

  constexpr int kWorkers = 2;
  std::vector<Proc> workers;
  int started = 0;
  for (int i = 0; i < kWorkers; ++i) workers.push_back(start_worker(dir, server.address(), std::to_string(started++)));
  const std::string host = hostname();
  // A bail-out only (the loop ends at `want` mid-job kills); a sanitizer build starts workers ~3x slower.
  const auto deadline = Clock::now() + std::chrono::seconds((60 + 6 * want) * (kUnderAsan ? 2 : 1));
  std::uniform_real_distribution<double> pause(0.15, 1.0);
  auto wid_of = [&](size_t i) { return host + ":" + std::to_string(workers[i].pid()); };
  while (k.mid_job < want && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::duration<double>(pause(rng)));
    size_t i = std::uniform_int_distribution<size_t>(0, workers.size() - 1)(rng);
    std::vector<std::string> live;
    for (size_t c = 0; c < workers.size(); ++c) live.push_back(wid_of(c));
    if (auto h = live_holder(db, k.kills % 3 == 2, live)) i = *h;
    const std::string wid = wid_of(i);
    // Kill first, then ask which job it held: after the kill only a request
    // already sent can change the answer (see completed_in_flight below).
    workers[i].kill9();
    ++k.kills;
    const auto held = sql_rows(db, "SELECT id FROM jobs WHERE status = 'running' AND worker_id = '" + wid + "'");
    if (held.size() == 1) {
      ++k.mid_job;
      k.held.emplace_back(wid, held[0][0]);
    }
    workers[i] = start_worker(dir, server.address(), std::to_string(started++));
    if (unfinished_jobs(db) == 0) submit(2);  // keep work in flight until enough kills landed
  }
  EXPECT_GE(k.mid_job, want) << "not enough kills hit a running job before the deadline";
  // Let the survivors finish everything.
  const auto end = Clock::now() + std::chrono::seconds(120);
  while (unfinished_jobs(db) > 0 && Clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(unfinished_jobs(db), 0) << server.log();
  for (auto& w : workers) w.kill9();

  check_after_kills(dir, db, server.log(), k);
  return k;
}

// Starts a worker on the server's one tiny job, SIGTERMs it once 5 states
// are stored and checks that it handed the job back (Release) rather than
// leaving it to expire (in the log of a server process). Returns the job's id.
std::string stop_a_worker_mid_job(const TempDir& dir, const std::string& address, const std::string& db,
                                  const ServerProc* server = nullptr) {
  Proc first = start_worker(dir, address, "first");
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  std::string id;
  while (Clock::now() < deadline) {
    const auto r = sql_rows(db, "SELECT id FROM jobs WHERE status = 'running' AND states_done >= 5");
    if (!r.empty()) {
      id = r[0][0];
      break;
    }
    EXPECT_EQ(unfinished_jobs(db), 1) << "the job ended before the test could stop its worker";
    if (unfinished_jobs(db) != 1) return "";
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_FALSE(id.empty()) << (server ? server->log() : "");
  if (id.empty()) return id;
  const int st = first.stop(SIGTERM);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << first.log();
  // The worker has exited: the release was acknowledged before, not expired after.
  EXPECT_EQ(sql_one(db, "SELECT status || ' ' || attempts || ' ' || IFNULL(lease_id, 'none') FROM jobs WHERE id = " +
                            id),
            "queued 0 none")
      << first.log();
  if (server) {
    EXPECT_NE(server->log().find("job " + id + " released by its worker"), std::string::npos) << server->log();
  }
  EXPECT_NE(first.log().find("released: the server queues it again"), std::string::npos) << first.log();
  return id;
}

// Runs a second worker until the server's jobs are finished; its log.
std::string finish_with_a_second_worker(const TempDir& dir, const std::string& address, const std::string& db) {
  Proc second = start_worker(dir, address, "second");
  const auto end = Clock::now() + std::chrono::seconds(120);
  while (unfinished_jobs(db) > 0 && Clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(unfinished_jobs(db), 0) << second.log();
  return second.log();
}

// A server process (600 s lease) whose one tiny job of 4 cycles a SIGTERMed
// worker handed back after 5 states; `id` is the job's, empty on failure.
struct HandedBackJob {
  TempDir dir;
  std::string db;
  ServerProc server;
  std::string id;
  explicit HandedBackJob(const std::string& name)
      : db(dir.file(name + ".db")), server(dir, db, 0, {"--lease-seconds", "600"}, "a") {
    EXPECT_GT(server.port(), 0) << server.log();
    if (server.port() <= 0) return;
    v1::SubmitSweepResponse resp;
    EXPECT_TRUE(user_stub(server.address())->SubmitSweep(LiveServer::ctx().get(), tiny_sweep(name, 1, 4), &resp).ok());
    id = stop_a_worker_mid_job(dir, server.address(), db, &server);
  }
};

// A worker asked to stop (SIGTERM: scancel, preemption, a node drain)
// finishes its state, uploads a checkpoint and hands the job back (Release):
// with a 600 s lease the job is queued again at once, no attempt counted, and
// the next worker resumes it to the uninterrupted run's rows.
TEST(FaultsStop, ASigtermedWorkerReleasesItsJobAtOnceAndTheNextResumesIt) {
  HandedBackJob j("stop");
  ASSERT_FALSE(j.id.empty());
  auto& [dir, db, server, id] = j;
  finish_with_a_second_worker(dir, server.address(), db);
  EXPECT_NE(server.log().find("resuming at state"), std::string::npos) << server.log();
  EXPECT_GT(expect_job_matches_reference(dir, db, std::atoll(id.c_str())), 0);
  EXPECT_EQ(sql_one(db, "SELECT attempts FROM jobs WHERE id = " + id), "0");
}

// A checkpoint damaged at rest (one byte flipped in the store, past the
// upload's checks) cannot be resumed: the next worker has the server drop it
// with the rows, runs the job from the first state under the same lease and
// ends with the uninterrupted run's rows; the job and its profile say why.
TEST(FaultsStop, AWorkerThatCannotResumeACheckpointRunsTheJobAgainFromTheStart) {
  HandedBackJob j("restart");
  ASSERT_FALSE(j.id.empty());
  auto& [dir, db, server, id] = j;
  const std::string at = sql_one(db, "SELECT next_index FROM checkpoints WHERE job_id = " + id);
  ASSERT_GT(std::atoi(at.c_str()), 0);
  damage_checkpoint(db, std::atoll(id.c_str()), 100);
  finish_with_a_second_worker(dir, server.address(), db);
  EXPECT_GT(expect_job_matches_reference(dir, db, std::atoll(id.c_str())), 0);
  EXPECT_NE(server.log().find("job " + id + ": its worker could not resume the checkpoint (the checkpoint at state " +
                              at + " could not be resumed (checkpoint: checksum mismatch"),
            std::string::npos)
      << server.log();
  const auto profile = nlohmann::json::parse(sql_one(db, "SELECT profile_json FROM jobs WHERE id = " + id));
  EXPECT_NE(profile.value("restarted_because", "").find("checksum mismatch"), std::string::npos) << profile.dump();
  EXPECT_EQ(profile.value("resumed", true), false);
  EXPECT_EQ(sql_one(db, "SELECT attempts FROM jobs WHERE id = " + id), "0");
}

// A checkpoint too large for the lease reply (the limit made small here) is
// downloaded by the worker that resumes it, which ends with the
// uninterrupted run's rows.
TEST(FaultsStop, AWorkerDownloadsACheckpointTooLargeForTheLeaseReply) {
  ServerOptions opt;
  opt.queue.lease_seconds = 600;
  opt.queue.inline_checkpoint_bytes = 1024;
  LiveServer srv(opt);
  TempDir dir;
  const std::string address = "127.0.0.1:" + std::to_string(srv.port());
  v1::SubmitSweepResponse resp;
  ASSERT_TRUE(user_stub(address)->SubmitSweep(LiveServer::ctx().get(), tiny_sweep("download", 1, 4), &resp).ok());
  const std::string id = stop_a_worker_mid_job(dir, address, srv.db_path());
  ASSERT_FALSE(id.empty());
  const std::string bytes = sql_one(srv.db_path(), "SELECT length(data) FROM checkpoints WHERE job_id = " + id);
  ASSERT_GT(std::atoi(bytes.c_str()), 1024);
  const std::string log = finish_with_a_second_worker(dir, address, srv.db_path());
  EXPECT_NE(log.find("job " + id + ": downloaded the checkpoint (" + bytes + " bytes"), std::string::npos) << log;
  EXPECT_GT(expect_job_matches_reference(dir, srv.db_path(), std::atoll(id.c_str())), 0);
}

// Runs run(seed) with a seed from the clock, named in every failure message.
void with_clock_seed(const std::function<void(std::uint64_t)>& run) {
  const auto seed = static_cast<std::uint64_t>(std::chrono::system_clock::now().time_since_epoch().count());
  SCOPED_TRACE("rng seed " + std::to_string(seed));
  run(seed);
}

TEST(FaultsKill, WorkersSigkilledMidJobResumeFromCheckpointsWithIdenticalRows) {
  with_clock_seed([](std::uint64_t seed) { worker_kill_trials(trials(20), seed); });
}

TEST(FaultsLong, DISABLED_WorkersSigkilledMidJob100Trials) {
  if (!std::getenv("GRANLAB_LONG")) GTEST_SKIP() << "set GRANLAB_LONG=1 (ctest -L long)";
  with_clock_seed([](std::uint64_t seed) { worker_kill_trials(trials(100), seed); });
}

// SIGKILLs the server `want` times during a sweep; restarts it on the same
// database and port each time.
void server_kill_trials(int want, std::uint64_t seed) {
  TempDir dir;
  const std::string db = dir.file("srv.db");
  const int port = free_port();
  const std::vector<std::string> flags = {"--lease-seconds", "2", "--max-attempts", "1000"};
  int restarts = 0;
  auto server = std::make_unique<ServerProc>(dir, db, port, flags, std::to_string(restarts));
  ASSERT_EQ(server->port(), port) << server->log();
  auto user = user_stub(server->address());
  v1::SubmitSweepResponse sweep;
  // The sweep must outlast 5 kills 0.5-1.5 s apart plus restarts (~10 s on
  // 2 loaded cores): damped dynamics at the pre-study numerics (dt safety
  // 0.05, KE/EE < 1e-6) keeps the tiny jobs running that long; under FIRE
  // they end in well under a second and most kills would miss them.
  nlohmann::json slow = nlohmann::json::parse(tiny_scene());
  slow["relaxation"] = "damped";
  slow["relax_check_every"] = 200;
  slow["dt_safety"] = 0.05;
  slow["relax_criterion"] = "kinetic_ratio";
  slow["relax_tol"] = 1e-6;
  auto req = tiny_sweep("restart", 4, 3, 1, slow.dump());
  ASSERT_TRUE(user->SubmitSweep(LiveServer::ctx().get(), req, &sweep).ok());
  const int jobs = sweep.jobs();

  std::vector<Proc> workers;
  for (int i = 0; i < 2; ++i) workers.push_back(start_worker(dir, server->address(), std::to_string(i)));
  Proc watch({GRANLAB_CLI_BIN, "watch", "--plain", "--server", server->address(), std::to_string(sweep.sweep_id())},
             dir.file("watch.log"));
  // The watch must have connected once before the first kill (a watch that
  // never reached the server gives up, by design); its first draw proves it.
  {
    const auto until = Clock::now() + std::chrono::seconds(30);
    while (watch.log().empty() && Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ASSERT_FALSE(watch.log().empty()) << "granlab watch printed nothing in 30 s";
  }

  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pause(0.5, 1.5);
  int mid_sweep = 0;
  std::int64_t rows_before = 0;
  while (restarts < want) {
    std::this_thread::sleep_for(std::chrono::duration<double>(pause(rng)));
    server->proc().kill9();
    ++restarts;
    // What the killed server had stored (and so acknowledged) must all stay.
    const std::int64_t rows = std::atoll(sql_one(db, "SELECT COUNT(*) FROM states").c_str());
    if (unfinished_jobs(db) > 0) ++mid_sweep;
    EXPECT_EQ(std::atoi(sql_one(db, "SELECT COUNT(*) FROM jobs").c_str()), jobs);
    rows_before = std::max(rows_before, rows);
    std::this_thread::sleep_for(std::chrono::duration<double>(pause(rng) / 2));  // workers see it down
    server = std::make_unique<ServerProc>(dir, db, port, flags, std::to_string(restarts));
    ASSERT_EQ(server->port(), port) << "restart " << restarts << ":\n" << server->log();
  }
  const auto end = Clock::now() + std::chrono::seconds(120);
  while (unfinished_jobs(db) > 0 && Clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(unfinished_jobs(db), 0) << server->log();
  // The watch followed the sweep across the restarts to its end.
  auto st = watch.wait_for(30);
  ASSERT_TRUE(st.has_value()) << "granlab watch did not end:\n" << watch.log();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << watch.log();
  EXPECT_NE(watch.log().find("reconnecting"), std::string::npos) << watch.log();
  // The workers rode out the restarts by retrying (mid-job calls retry with
  // backoff; an idle worker's lease loop logs the server unreachable).
  for (auto& w : workers) {
    const std::string log = w.log();
    EXPECT_TRUE(log.find("retrying") != std::string::npos || log.find("unreachable") != std::string::npos) << log;
  }

  EXPECT_EQ(std::atoi(sql_one(db, "SELECT COUNT(*) FROM jobs").c_str()), jobs);
  EXPECT_EQ(sql_one(db, "SELECT COUNT(*) FROM sweep_jobs"), std::to_string(jobs));
  std::int64_t compared = 0;
  for (const auto& r : sql_rows(db, "SELECT id FROM jobs ORDER BY id"))
    compared += expect_job_matches_reference(dir, db, std::atoll(r[0].c_str()));
  EXPECT_GE(std::atoll(sql_one(db, "SELECT COUNT(*) FROM states").c_str()), rows_before);
  EXPECT_EQ(sql_one(db, "PRAGMA integrity_check"), "ok");
  for (auto& w : workers) w.kill9();
  std::printf("[faults] server SIGKILL: %d kills (%d mid-sweep), %d jobs, %lld rows compared, 0 lost\n", restarts,
              mid_sweep, jobs, static_cast<long long>(compared));
  EXPECT_GE(mid_sweep, std::min(want, 3)) << "the sweep ended before the kills";
}

// The one moment a random server kill rarely hits: a batch committed, its
// acknowledgement not yet sent. The server kills itself there
// (GRANLAB_FAULT_KILL_AFTER_BATCH); the worker, which never heard the
// answer, resends the whole batch to the restarted server, which finds every
// row stored and acknowledges without storing any twice. The job's rows then
// equal an uninterrupted run's, indices 0..n-1, none duplicated.
TEST(FaultsKill, AKillBetweenABatchCommitAndItsAcknowledgementLosesAndDuplicatesNothing) {
  TempDir dir;
  const std::string db = dir.file("ack.db");
  const int port = free_port();
  auto server = std::make_unique<ServerProc>(dir, db, port, std::vector<std::string>{}, "a", 0,
                                             std::vector<std::string>{"GRANLAB_FAULT_KILL_AFTER_BATCH=3"});
  ASSERT_EQ(server->port(), port) << server->log();
  v1::SubmitSweepResponse sweep;
  ASSERT_TRUE(user_stub(server->address())->SubmitSweep(LiveServer::ctx().get(), tiny_sweep("ack", 1, 2), &sweep).ok());
  // Small batches, so the third one lands mid-job; no checkpoint in between
  // (the lease and the rows are those of one attempt).
  Proc worker = start_worker(dir, server->address(), "w", 3600, "", {"--batch-rows", "4", "--batch-s", "60"});
  auto died = server->proc().wait_for(60);
  ASSERT_TRUE(died.has_value()) << "the server did not kill itself:\n" << server->log();
  EXPECT_TRUE(WIFSIGNALED(*died) && WTERMSIG(*died) == SIGKILL) << server->log();
  EXPECT_NE(server->log().find("batch 3 committed; SIGKILL before its acknowledgement"), std::string::npos)
      << server->log();
  // The committed batches are stored: 3 batches of 4 rows (states and the
  // snapshots of some of them).
  std::int64_t stored = 0;
  for (const char* t : {"states", "cycles", "snapshots"})
    stored += std::atoll(sql_one(db, std::string("SELECT COUNT(*) FROM ") + t).c_str());
  EXPECT_EQ(stored, 12);
  server = std::make_unique<ServerProc>(dir, db, port, std::vector<std::string>{}, "b");
  ASSERT_EQ(server->port(), port) << server->log();
  const auto end = Clock::now() + std::chrono::seconds(120);
  while (unfinished_jobs(db) > 0 && Clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(unfinished_jobs(db), 0) << worker.log() << server->log();
  EXPECT_NE(worker.log().find("delivered after"), std::string::npos) << worker.log();
  const std::int64_t job = sweep.sweep_id() > 0 ? std::atoll(sql_one(db, "SELECT MIN(id) FROM jobs").c_str()) : 0;
  EXPECT_GT(expect_job_matches_reference(dir, db, job), 12);
  EXPECT_EQ(sql_one(db, "SELECT attempts FROM jobs WHERE id = " + std::to_string(job)), "0");
  worker.kill9();
}

TEST(FaultsKill, ServerSigkilledMidSweepRestartsWithNothingLost) {
  with_clock_seed([](std::uint64_t seed) { server_kill_trials(trials(5), seed); });
}

TEST(FaultsLong, DISABLED_ServerSigkilledMidSweep25Trials) {
  if (!std::getenv("GRANLAB_LONG")) GTEST_SKIP() << "set GRANLAB_LONG=1 (ctest -L long)";
  with_clock_seed([](std::uint64_t seed) { server_kill_trials(25, seed); });
}

}  // namespace
}  // namespace granlab::server
