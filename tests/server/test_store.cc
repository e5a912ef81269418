// The SQLite store and the queue on top of it, without gRPC: schema and
// migrations, views, row round trips, idempotence, leases and their expiry.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "core/scene.h"
#include "server/queue.h"
#include "server/records.h"
#include "server/sqlite.h"
#include "server/store.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

using testing::TempDir;
using nlohmann::json;

// Jobs for the store tests: distinct seeds of the tiny scene.
std::vector<NewJob> make_jobs(int n, int first_seed = 1) {
  std::vector<NewJob> out;
  for (int k = 0; k < n; ++k) {
    auto j = json::parse(testing::tiny_scene());
    j["seed"] = first_seed + k;
    auto sc = Scene::from_json(j);
    EXPECT_TRUE(sc.ok()) << sc.status().ToString();
    NewJob nj;
    nj.scene_json = sc->canonical();
    nj.scene_hash = sc->hash();
    nj.seed = sc->seed;
    nj.mu = sc->mu;
    nj.polydispersity = sc->polydispersity;
    nj.angularity = sc->angularity;
    nj.rotation = sc->rotation;
    nj.cycles_planned = 1;
    nj.states_per_cycle = 10;
    out.push_back(nj);
  }
  return out;
}

// A store, a queue with a hand-moved clock, and one submitted sweep.
struct Fixture {
  TempDir dir;
  std::unique_ptr<Store> store = testing::open_store(dir.file("s.db"));
  double now = 1.0e9;
  QueueOptions qopt = [] {
    QueueOptions o;
    o.lease_seconds = 30;
    o.max_attempts = 3;
    return o;
  }();
  Queue queue{*store, qopt, [this] { return now; }};
  std::int64_t owner = store->local_admin()->user_id;
  int workers = 0;

  SubmitResult submit(int n, int first_seed = 1) {
    auto r = store->submit_sweep(owner, "t", "{}", "test-version", make_jobs(n, first_seed), now);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return r.ok() ? *r : SubmitResult{};
  }
  // Each call as another worker (one worker asking again gets its grant back).
  LeaseGrant lease() {
    auto g = queue.lease("host-a", "w" + std::to_string(++workers), "local", "test-version");
    EXPECT_TRUE(g.ok()) << g.status().ToString();
    return g.ok() ? *g : LeaseGrant{};
  }
  // A user with a fresh token; its id.
  std::int64_t user(const std::string& name) {
    return (*store->identify(*store->create_token(name, Role::kUser)))->user_id;
  }
  // A leased job with state 0 stored, a checkpoint at 1 ("ck") and state 1 past it.
  LeaseGrant lease_past_a_checkpoint() {
    LeaseGrant g = lease();
    EXPECT_TRUE(queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
    EXPECT_TRUE(queue.checkpoint(g.job_id, g.lease_id, 1, "ck").ok());
    EXPECT_TRUE(queue.report(g.job_id, g.lease_id, ReportKind::kState, 1, testing::state_json(1)).ok());
    return g;
  }
  std::string one(const std::string& sql) {
    auto t = store->query(sql);
    EXPECT_TRUE(t.ok()) << t.status().ToString();
    if (!t.ok() || t->rows.empty()) return "<none>";
    return t->rows[0][0];
  }
};

TEST(Store, MigratesAnEmptyFileToTheLatestSchemaInWalMode) {
  TempDir dir;
  const std::string path = dir.file("new.db");
  {
    auto s = testing::open_store(path);
    ASSERT_TRUE(s);
    auto v = s->schema_version();
    ASSERT_TRUE(v.ok());
    EXPECT_EQ(*v, Store::latest_schema_version());
    auto mode = s->query("PRAGMA journal_mode");
    ASSERT_TRUE(mode.ok());
    EXPECT_EQ(mode->rows.at(0).at(0), "wal");
    auto tables = s->query("SELECT name FROM sqlite_master WHERE type IN ('table', 'view') ORDER BY name");
    ASSERT_TRUE(tables.ok());
    std::set<std::string> names;
    for (auto& r : tables->rows) names.insert(r[0]);
    for (const char* t : {"schema_version", "users", "tokens", "sweeps", "jobs", "sweep_jobs", "states", "cycles",
                          "histograms", "checkpoints", "snapshots", "v_job_summary", "v_states"})
      EXPECT_TRUE(names.count(t)) << "missing " << t;
  }
  // Reopening applies nothing twice.
  auto again = testing::open_store(path);
  ASSERT_TRUE(again);
  auto rows = again->query("SELECT COUNT(*) FROM schema_version");
  ASSERT_TRUE(rows.ok());
  EXPECT_EQ(rows->rows[0][0], std::to_string(Store::latest_schema_version()));
  auto local = again->query("SELECT COUNT(*) FROM users WHERE name = 'local'");
  EXPECT_EQ(local->rows[0][0], "1");
}

TEST(Store, RefusesADatabaseFromANewerServer) {
  TempDir dir;
  const std::string path = dir.file("future.db");
  {
    auto s = testing::open_store(path);
    ASSERT_TRUE(s);
  }
  {
    auto db = Db::open(path, false, 1000);
    ASSERT_TRUE(db.ok());
    ASSERT_TRUE((*db)->exec("INSERT INTO schema_version(version, description) VALUES (999, 'future')").ok());
  }
  auto s = Store::open(path);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("newer"), std::string::npos) << s.status().message();
}

TEST(Store, ViewsHaveTheDocumentedColumns) {
  Fixture f;
  auto cols = [&](const char* view) {
    auto t = f.store->query(std::string("SELECT * FROM ") + view + " LIMIT 0");
    EXPECT_TRUE(t.ok()) << t.status().ToString();
    return t.ok() ? t->columns : std::vector<std::string>{};
  };
  const std::vector<std::string> summary = {"job_id", "status", "mu", "polydispersity", "angularity", "rotation",
                                            "seed", "scene_hash", "code_version", "summary_cycle", "mu_m",
                                            "cohesion_mpa", "k_final_mpa", "alpha", "coordination", "porosity",
                                            "entropy", "limit_cycle"};
  EXPECT_EQ(cols("v_job_summary"), summary);
  const std::vector<std::string> states = {
      "job_id", "idx", "cycle", "phase", "mu", "polydispersity", "angularity", "rotation", "seed", "eps_yy",
      "sigma_yy_mpa", "sigma_xx_mpa", "sigma_xx_lw_mpa", "coordination", "coordination_no_rattlers", "porosity",
      "entropy", "mean_overlap", "max_overlap", "steps", "converged", "wall_s", "json"};
  EXPECT_EQ(cols("v_states"), states);

  // And they have content once a job reports: one summary row per job.
  f.submit(2);
  auto g = f.lease();
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kCycle, 1, testing::cycle_json(1, 0.31)).ok());
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM v_job_summary"), "2");
  EXPECT_EQ(f.one("SELECT mu_m FROM v_job_summary WHERE job_id = " + std::to_string(g.job_id)), "0.31");
  EXPECT_EQ(f.one("SELECT seed FROM v_states"), "1");
}

TEST(Store, StateRowRoundTripsThroughColumns) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  const std::string text = testing::state_json(7, 2);
  auto cols = parse_state_row(text, 7);
  ASSERT_TRUE(cols.ok()) << cols.status().ToString();
  // Reports are stored in order; give the job states 0..6 first.
  for (int i = 0; i < 7; ++i)
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, i, testing::state_json(i)).ok());
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 7, text).ok());

  // The stored JSON is the row as sent, byte for byte.
  EXPECT_EQ(f.one("SELECT json FROM states WHERE idx = 7"), text);
  // The columns hold the row's values: render them back as JSON and compare
  // key by key with the original.
  auto t = f.store->query(
      "SELECT idx, cycle, phase, eps_yy, sigma_yy_mpa, sigma_xx_mpa, sigma_xx_lw_mpa, coordination, "
      "coordination_no_rattlers, porosity, entropy, mean_overlap, max_overlap, steps, converged, wall_s "
      "FROM states WHERE idx = 7");
  ASSERT_TRUE(t.ok());
  ASSERT_EQ(t->rows.size(), 1u);
  const auto& r = t->rows[0];
  auto num = [](const std::string& s) { return s.empty() ? std::optional<double>() : std::stod(s); };
  StateColumns back;
  back.idx = std::stoll(r[0]);
  back.cycle = std::stoi(r[1]);
  back.phase = r[2];
  back.eps_yy = num(r[3]);
  back.sigma_yy_mpa = num(r[4]);
  back.sigma_xx_mpa = num(r[5]);
  back.sigma_xx_lw_mpa = num(r[6]);
  back.coordination = num(r[7]);
  back.coordination_no_rattlers = num(r[8]);
  back.porosity = num(r[9]);
  back.entropy = num(r[10]);
  back.mean_overlap = num(r[11]);
  back.max_overlap = num(r[12]);
  back.steps = std::stoll(r[13]);
  back.converged = r[14] == "1";
  back.wall_s = std::stod(r[15]);
  back.angle_counts_json = f.one("SELECT counts FROM histograms WHERE idx = 7 AND kind = 'angle'");
  back.overlap_counts_json = f.one("SELECT counts FROM histograms WHERE idx = 7 AND kind = 'overlap'");
  const json orig = json::parse(text), round = json::parse(state_columns_json(back));
  for (auto it = round.begin(); it != round.end(); ++it)
    EXPECT_EQ(orig.at(it.key()), it.value()) << "column " << it.key();
  EXPECT_TRUE(round.at("max_overlap").is_null());  // NaN went out as null and came back as NULL
  // The job's progress columns followed.
  auto job = f.store->get_job(g.job_id);
  ASSERT_TRUE(job.ok() && *job);
  EXPECT_EQ((*job)->states_done, 8);
  EXPECT_EQ((*job)->cycle, 2);
  EXPECT_DOUBLE_EQ(*(*job)->eps_yy, orig["eps_yy"].get<double>());
  EXPECT_DOUBLE_EQ((*job)->wall_s, 8 * 0.25);
}

TEST(Store, ReportsAreIdempotentAndCheckedAgainstTheLease) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  ASSERT_TRUE(g.has_job);
  const std::string row = testing::state_json(0);
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, row).ok());
  // The same row again (a retry after a lost ack), even with other content: acknowledged, unchanged.
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, row).ok());
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0, 1, 0.5)).ok());
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "1");
  EXPECT_EQ(f.one("SELECT states_done FROM jobs"), "1");
  EXPECT_EQ(f.one("SELECT json FROM states"), row);
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kCycle, 1, testing::cycle_json(1)).ok());
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kCycle, 1, testing::cycle_json(1)).ok());
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM cycles"), "1");

  // A wrong lease: FAILED_PRECONDITION, nothing stored.
  Status s = f.queue.report(g.job_id, g.lease_id + 1, ReportKind::kState, 1, testing::state_json(1));
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "1");
  // Malformed and truncated rows: INVALID_ARGUMENT naming the problem, nothing stored.
  const std::string full = testing::state_json(1);
  s = f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 1, full.substr(0, full.size() / 2));
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("not valid JSON"), std::string::npos) << s.message();
  auto j = json::parse(full);
  j.erase("porosity");
  s = f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 1, j.dump());
  EXPECT_NE(s.message().find("'porosity'"), std::string::npos) << s.message();
  j = json::parse(full);
  j["steps"] = "many";
  s = f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 1, j.dump());
  EXPECT_NE(s.message().find("'steps'"), std::string::npos) << s.message();
  s = f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 2, full);  // index mismatch
  EXPECT_NE(s.message().find("'index'"), std::string::npos) << s.message();
  s = f.queue.report(g.job_id, g.lease_id, ReportKind::kCycle, 1, full);  // a state sent as a cycle
  EXPECT_NE(s.message().find("'type'"), std::string::npos) << s.message();
  s = f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 1, std::string(2 << 20, ' '));
  EXPECT_NE(s.message().find("json: 2097152 bytes"), std::string::npos) << s.message();
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "1");
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM histograms"), "2");
}

TEST(Store, ExpiredLeaseRequeuesAndDeletesRowsPastTheCheckpoint) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  for (int i = 0; i < 3; ++i)
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, i, testing::state_json(i)).ok());
  // A checkpoint must cover stored states only.
  EXPECT_EQ(f.queue.checkpoint(g.job_id, g.lease_id, 5, "x").code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(f.queue.checkpoint(g.job_id, g.lease_id, 3, "CKPT-AT-3").ok());
  for (int i = 3; i < 6; ++i)
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, i, testing::state_json(i)).ok());
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kCycle, 1, testing::cycle_json(1)).ok());

  // Heartbeats keep the lease alive past its original expiry.
  f.now += 25;
  ASSERT_TRUE(f.queue.heartbeat(g.job_id, g.lease_id).ok());
  f.now += 25;
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT status FROM jobs"), "running");

  // The worker goes silent.
  f.now += 31;
  auto r = f.queue.expire_now();
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->requeued, 1);
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts FROM jobs"), "queued 1");
  EXPECT_NE(f.one("SELECT error FROM jobs").find("lease expired"), std::string::npos);
  EXPECT_EQ(f.one("SELECT group_concat(idx) FROM (SELECT idx FROM states ORDER BY idx)"), "0,1,2");
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM cycles"), "0");  // stored after the checkpoint
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM histograms"), "6");
  EXPECT_EQ(f.one("SELECT states_done || ' ' || last_idx FROM jobs"), "3 2");

  // The old worker's lease is dead.
  EXPECT_EQ(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 3, testing::state_json(3)).code(),
            StatusCode::kFailedPrecondition);
  EXPECT_EQ(f.queue.heartbeat(g.job_id, g.lease_id).status().code(), StatusCode::kFailedPrecondition);

  // The next lease resumes from the checkpoint and reproduces the rows.
  auto g2 = f.lease();
  ASSERT_TRUE(g2.has_job);
  EXPECT_EQ(g2.job_id, g.job_id);
  EXPECT_NE(g2.lease_id, g.lease_id);
  EXPECT_EQ(g2.checkpoint, "CKPT-AT-3");
  EXPECT_EQ(g2.next_index, 3);
  for (int i = 3; i < 6; ++i)
    ASSERT_TRUE(f.queue.report(g2.job_id, g2.lease_id, ReportKind::kState, i, testing::state_json(i)).ok());
  ASSERT_TRUE(f.queue.report(g2.job_id, g2.lease_id, ReportKind::kCycle, 1, testing::cycle_json(1)).ok());
  ASSERT_TRUE(f.queue.complete(g2.job_id, g2.lease_id, testing::job_json(6), "{\"steps\":1}").ok());
  EXPECT_EQ(f.one("SELECT status || ' ' || states_done FROM jobs"), "done 6");
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM checkpoints"), "0");  // a finished job needs none
}

TEST(Store, NoCheckpointMeansStartOverAndMaxAttemptsFails) {
  Fixture f;
  f.submit(1);
  for (int attempt = 1; attempt <= 3; ++attempt) {
    auto g = f.lease();
    ASSERT_TRUE(g.has_job) << "attempt " << attempt;
    EXPECT_TRUE(g.checkpoint.empty());
    EXPECT_EQ(g.next_index, 0);
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
    f.now += 31;
    auto r = f.queue.expire_now();
    ASSERT_TRUE(r.ok());
    if (attempt < 3) {
      EXPECT_EQ(r->requeued, 1);
      EXPECT_EQ(f.one("SELECT COUNT(*) FROM states"), "0");
    } else {
      EXPECT_EQ(r->failed, 1);
    }
  }
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts FROM jobs"), "failed 3");
  EXPECT_NE(f.one("SELECT error FROM jobs").find("attempt 3 of 3"), std::string::npos);
  EXPECT_FALSE(f.lease().has_job);
  // Asking for the same job again requeues it with a fresh budget.
  auto again = f.submit(1);
  EXPECT_EQ(again.known, 0);
  EXPECT_EQ(again.revived, 1);
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts FROM jobs"), "queued 0");
}

// A worker whose Lease reply was lost asks again (same worker id) and gets
// the same grant back, with a fresh expiry; once it has confirmed the lease
// (a heartbeat or a row) asking again is asking for another job.
TEST(Store, AWorkerThatLostItsLeaseReplyGetsTheSameGrantAgain) {
  Fixture f;
  f.submit(3);
  auto first = f.queue.lease("host-a", "wA", "local", "test-version");
  ASSERT_TRUE(first.ok() && first->has_job);
  EXPECT_FALSE(first->again);
  f.now += 20;
  auto again = f.queue.lease("host-a", "wA", "local", "test-version");
  ASSERT_TRUE(again.ok() && again->has_job);
  EXPECT_TRUE(again->again);
  EXPECT_EQ(again->job_id, first->job_id);
  EXPECT_EQ(again->lease_id, first->lease_id);
  EXPECT_EQ(std::atof(f.one("SELECT lease_expires FROM jobs WHERE id = " + std::to_string(first->job_id)).c_str()),
            f.now + 30);
  // Another worker, or another credential with the same worker id, gets another job.
  auto other = f.queue.lease("host-b", "wB", "local", "test-version");
  auto cred = f.queue.lease("host-a", "wA", "someone-else", "test-version");
  ASSERT_TRUE(other.ok() && other->has_job && cred.ok() && cred->has_job);
  EXPECT_NE(other->job_id, first->job_id);
  EXPECT_NE(cred->job_id, first->job_id);
  EXPECT_NE(cred->job_id, other->job_id);
  ASSERT_TRUE(f.queue.heartbeat(first->job_id, first->lease_id).ok());
  auto next = f.queue.lease("host-a", "wA", "local", "test-version");
  ASSERT_TRUE(next.ok());
  EXPECT_FALSE(next->has_job);  // all three are leased; the confirmed one is not handed out again
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs WHERE status = 'running'"), "3");
}

// A lease that expires unconfirmed (no heartbeat, no row: the reply was
// lost) is not counted as an attempt; a confirmed one is. A job whose leases
// keep expiring unconfirmed fails after 3 per allowed attempt.
TEST(Store, ALeaseThatExpiresUnconfirmedIsNotCountedAsAnAttempt) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  f.now += 31;
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || unheard_leases FROM jobs"), "queued 0 1");
  EXPECT_NE(f.one("SELECT error FROM jobs").find("lease expired before its first heartbeat"), std::string::npos)
      << f.one("SELECT error FROM jobs");
  g = f.lease();
  ASSERT_TRUE(f.queue.heartbeat(g.job_id, g.lease_id).ok());
  f.now += 31;
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || unheard_leases FROM jobs"), "queued 1 1");
  for (int i = 2; i <= kUnheardLeasesPerAttempt * f.qopt.max_attempts; ++i) {
    ASSERT_TRUE(f.lease().has_job) << i;
    f.now += 31;
    ASSERT_TRUE(f.queue.expire_now().ok());
  }
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || unheard_leases FROM jobs"), "failed 1 9");
  EXPECT_NE(f.one("SELECT error FROM jobs").find("(9 of 9 such leases)"), std::string::npos)
      << f.one("SELECT error FROM jobs");
}

// Past its expiry a lease is over even before the reaper has looked: a late
// heartbeat does not bring it back, and no row is taken under it.
TEST(Store, AnExpiredLeaseIsRefusedBeforeTheReaperRuns) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
  f.now += 31;
  const auto hb = f.queue.heartbeat(g.job_id, g.lease_id);
  EXPECT_EQ(hb.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(hb.status().message().find("expired 1 s ago"), std::string::npos) << hb.status().message();
  EXPECT_EQ(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 1, testing::state_json(1)).code(),
            StatusCode::kFailedPrecondition);
  EXPECT_EQ(f.queue.complete(g.job_id, g.lease_id, testing::job_json(1), "{}").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(f.one("SELECT status || ' ' || states_done FROM jobs"), "running 1");  // the reaper's to requeue
}

// A checkpoint above the queue's inline limit is not in the lease reply, only
// its size; the leaseholder downloads it whole, nobody else can.
TEST(Store, ALargeCheckpointIsDownloadedByTheLeaseholderOnly) {
  Fixture f;
  f.qopt.inline_checkpoint_bytes = 8;
  Queue q{*f.store, f.qopt, [&f] { return f.now; }};
  f.submit(1);
  auto g = q.lease("h", "w1", "local", "test-version");
  ASSERT_TRUE(g.ok() && g->has_job);
  ASSERT_TRUE(q.report(g->job_id, g->lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
  ASSERT_TRUE(q.checkpoint(g->job_id, g->lease_id, 1, "A-CHECKPOINT-20-BYTE").ok());
  ASSERT_TRUE(q.release(g->job_id, g->lease_id).ok());
  auto r = q.lease("h", "w2", "local", "test-version");
  ASSERT_TRUE(r.ok() && r->has_job);
  EXPECT_EQ(r->checkpoint, "");
  EXPECT_EQ(r->checkpoint_bytes, 20);
  EXPECT_EQ(r->next_index, 1);
  auto data = q.leased_checkpoint(r->job_id, r->lease_id);
  ASSERT_TRUE(data.ok());
  EXPECT_EQ(*data, "A-CHECKPOINT-20-BYTE");
  EXPECT_EQ(q.leased_checkpoint(r->job_id, g->lease_id).status().code(), StatusCode::kFailedPrecondition);
}

TEST(Store, IdenticalJobsAreSharedAcrossSweeps) {
  Fixture f;
  auto a = f.submit(3);
  EXPECT_EQ(a.jobs, 3);
  EXPECT_EQ(a.known, 0);
  auto b = f.submit(4);  // seeds 1..4: three known, one new
  EXPECT_EQ(b.jobs, 4);
  EXPECT_EQ(b.known, 3);
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs"), "4");
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM sweep_jobs"), "7");
  auto sa = f.store->get_sweep(a.sweep_id);
  auto sb = f.store->get_sweep(b.sweep_id);
  EXPECT_EQ((*sa)->jobs, 3);
  EXPECT_EQ((*sb)->jobs, 4);
  // Another code version is another computation.
  auto c = f.store->submit_sweep(f.owner, "t", "{}", "other-version", make_jobs(3), f.now);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->known, 0);
}

TEST(Store, CancelReachesTheRunningWorkerThroughItsHeartbeat) {
  Fixture f;
  auto sw = f.submit(3);
  auto g = f.lease();
  auto n = f.store->cancel_sweep(sw.sweep_id, "tester", f.now);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 3);
  auto hb = f.queue.heartbeat(g.job_id, g.lease_id);
  ASSERT_TRUE(hb.ok());
  EXPECT_TRUE(*hb);
  EXPECT_EQ(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).code(),
            StatusCode::kFailedPrecondition);
  EXPECT_FALSE(f.lease().has_job);
  // Cancelled jobs are not requeued by expiry either.
  f.now += 100;
  ASSERT_TRUE(f.queue.expire_now().ok());
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs WHERE status = 'cancelled'"), "3");
}

TEST(Store, CompleteChecksThatEveryStateIsStored) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
  Status s = f.queue.complete(g.job_id, g.lease_id, testing::job_json(2), "");
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("2 states but 1"), std::string::npos) << s.message();
  s = f.queue.complete(g.job_id, g.lease_id, "{\"type\":\"job\"}", "");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("job_json: key 'cycles'"), std::string::npos) << s.message();
  ASSERT_TRUE(f.queue.complete(g.job_id, g.lease_id, testing::job_json(1), "").ok());
  ASSERT_TRUE(f.queue.complete(g.job_id, g.lease_id, testing::job_json(1), "").ok());  // a retry
  EXPECT_EQ(f.queue.fail(g.job_id, g.lease_id, "late").code(), StatusCode::kFailedPrecondition);
  auto job = f.store->get_job(g.job_id);
  EXPECT_EQ((*job)->status, JobState::kDone);
  EXPECT_DOUBLE_EQ((*job)->wall_s, 2.5);  // the job row's wall time
}

TEST(Store, FailIsFinalAndRecordsTheError) {
  Fixture f;
  f.submit(1);
  auto g = f.lease();
  ASSERT_TRUE(f.queue.fail(g.job_id, g.lease_id, "numerical failure: energy grew").ok());
  EXPECT_EQ(f.one("SELECT status || ': ' || error FROM jobs"), "failed: numerical failure: energy grew");
  EXPECT_FALSE(f.lease().has_job);
}

TEST(Store, ReleaseRequeuesWithoutCountingAnAttempt) {
  Fixture f;
  f.submit(2);
  const LeaseGrant g = f.lease_past_a_checkpoint();
  auto n = f.store->release_leases("local");
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 1);
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || states_done FROM jobs WHERE id = " +
                  std::to_string(g.job_id)),
            "queued 0 1");
}

// The Release RPC's store side: one job handed back by the worker holding it.
TEST(Store, ReleaseOfOneJobRequeuesItFromItsCheckpointAtOnce) {
  Fixture f;
  f.submit(2);
  const LeaseGrant g = f.lease_past_a_checkpoint();
  // Someone else's lease id changes nothing.
  EXPECT_EQ(f.queue.release(g.job_id, g.lease_id + 1).code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(f.one("SELECT status FROM jobs WHERE id = " + std::to_string(g.job_id)), "running");
  ASSERT_TRUE(f.queue.release(g.job_id, g.lease_id).ok());
  // Queued with no attempt counted, the row past the checkpoint gone; the
  // clock has not moved, so this is not the reaper's doing.
  EXPECT_EQ(f.one("SELECT status || ' ' || attempts || ' ' || states_done || ' ' || COALESCE(lease_id, 'none') "
                  "FROM jobs WHERE id = " + std::to_string(g.job_id)),
            "queued 0 1 none");
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM states WHERE job_id = " + std::to_string(g.job_id)), "1");
  // A repeated release is stale; the next lease is the same job with its checkpoint.
  EXPECT_EQ(f.queue.release(g.job_id, g.lease_id).code(), StatusCode::kFailedPrecondition);
  auto again = f.lease();
  EXPECT_EQ(again.job_id, g.job_id);
  EXPECT_EQ(again.checkpoint, "ck");
  EXPECT_EQ(again.next_index, 1);
}

// A running job's ETA comes from its states' wall times (core/remaining_time.h): the
// previous cycle is the model of the rest once there is one.
TEST(Store, RunningJobEtaFollowsThePreviousCyclesWallTimes) {
  Fixture f;
  auto jobs = make_jobs(1);
  jobs[0].cycles_planned = 3;
  jobs[0].states_per_cycle = 4;
  ASSERT_TRUE(f.store->submit_sweep(f.owner, "eta", "{}", "test-version", jobs, f.now).ok());
  auto g = f.lease();
  auto report = [&](std::int64_t idx, int cycle, double wall) {
    auto j = json::parse(testing::state_json(idx, cycle));
    j["wall_s"] = wall;
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, idx, j.dump()).ok());
  };
  auto eta = [&] {
    auto r = f.store->get_job(g.job_id);
    EXPECT_TRUE(r.ok() && *r);
    return r.ok() && *r ? (**r).eta_s : -2.0;
  };
  const double cycle1[] = {0, 4, 1, 3};
  for (int i = 0; i < 3; ++i) report(i, 1, cycle1[i]);
  // Cycle 1: the recent mean (5/3 s) times 1 + 2 x 4 states left.
  EXPECT_DOUBLE_EQ(eta(), 9 * (5.0 / 3.0));
  report(3, 1, cycle1[3]);
  report(4, 2, 5);
  report(5, 2, 1);
  // Cycle 2, two states in: cycle 1 from its third state (1 + 3) plus one whole cycle 1 (8).
  EXPECT_DOUBLE_EQ(eta(), 4 + 8);
  auto listed = f.store->list_jobs(JobFilter{});
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 1u);
  EXPECT_DOUBLE_EQ((*listed)[0].eta_s, 12);
}

TEST(Store, TokensAreStoredAsHashesOnly) {
  Fixture f;
  auto tok = f.store->create_token("alice", Role::kUser);
  ASSERT_TRUE(tok.ok());
  EXPECT_EQ(tok->rfind("glt_", 0), 0u);
  auto id = f.store->identify(*tok);
  ASSERT_TRUE(id.ok() && *id);
  EXPECT_EQ((*id)->name, "alice");
  EXPECT_EQ((*id)->role, Role::kUser);
  auto none = f.store->identify(*tok + "x");
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(*none);
  EXPECT_EQ(f.one("SELECT sha256 FROM tokens"), token_sha256(*tok));
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM tokens WHERE sha256 LIKE '%" + tok->substr(4, 16) + "%'"), "0");
  auto bad = f.store->create_token("no spaces", Role::kUser);
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  auto list = f.store->list_tokens();
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 1u);
  EXPECT_EQ((*list)[0].sha256_prefix, token_sha256(*tok).substr(0, 12));
}

TEST(Auth, LoopbackAndListenPolicy) {
  EXPECT_TRUE(is_loopback_address("127.0.0.1:50551"));
  EXPECT_TRUE(is_loopback_address("127.1.2.3:0"));
  EXPECT_TRUE(is_loopback_address("localhost:1"));
  EXPECT_TRUE(is_loopback_address("[::1]:50551"));
  EXPECT_TRUE(is_loopback_address("unix:/tmp/x.sock"));
  EXPECT_FALSE(is_loopback_address("0.0.0.0:50551"));
  EXPECT_FALSE(is_loopback_address("[::]:50551"));
  EXPECT_FALSE(is_loopback_address("192.168.1.5:50551"));
  EXPECT_FALSE(is_loopback_address("127.example.org:50551"));
  EXPECT_FALSE(is_loopback_address("lab-server:50551"));
  auto r = check_listen_policy("0.0.0.0:50551", false, AuthMode::kAuto);
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("--tls-cert"), std::string::npos);
  EXPECT_TRUE(*check_listen_policy("0.0.0.0:50551", true, AuthMode::kAuto));  // TLS: tokens required
  EXPECT_FALSE(*check_listen_policy("127.0.0.1:1", false, AuthMode::kAuto));
  EXPECT_TRUE(*check_listen_policy("127.0.0.1:1", false, AuthMode::kRequired));
  EXPECT_EQ(check_listen_policy("unix-abstract:gl", false, AuthMode::kAuto).status().code(),
            StatusCode::kFailedPrecondition);  // any local user could connect
  EXPECT_TRUE(*check_listen_policy("unix-abstract:gl", false, AuthMode::kRequired));
  EXPECT_FALSE(*check_listen_policy("unix:/tmp/gl.sock", false, AuthMode::kAuto));  // peer uid checked
  EXPECT_TRUE(*check_listen_policy("unix:/tmp/gl.sock", true, AuthMode::kAuto));    // not under TLS
  EXPECT_EQ(*bearer_token("Bearer abc"), "abc");
  EXPECT_EQ(*bearer_token("bearer  abc "), "abc");
  EXPECT_FALSE(bearer_token("Basic abc").ok());
  EXPECT_FALSE(bearer_token("Bearer ").ok());
}

// Alice and Bob, two users whose sweeps may share jobs.
struct TwoUsers : Fixture {
  std::int64_t alice = user("alice"), bob = user("bob");
};

// Issue 15, item 2: one user's cancel must not stop a job another user's
// sweep shares with it (de-duplication makes the two sweeps one job).
TEST(Store, CancelOfASharedJobLeavesTheOtherUsersSweepRunning) {
  TwoUsers f;
  auto sb = f.store->submit_sweep(f.bob, "b", "{}", "test-version", make_jobs(1), f.now);
  auto sa = f.store->submit_sweep(f.alice, "a", "{}", "test-version", make_jobs(1), f.now);
  ASSERT_TRUE(sa.ok() && sb.ok());
  ASSERT_EQ(sa->known, 1);  // the same job
  auto g = f.lease();
  ASSERT_TRUE(g.has_job);

  EXPECT_EQ(*f.store->cancel_sweep(sa->sweep_id, "alice", f.now), 1);    // alice's claim withdrawn
  EXPECT_EQ(*f.store->cancel_job(g.job_id, f.alice, "alice", f.now), 0);  // nothing of hers left to withdraw
  EXPECT_FALSE(*f.queue.heartbeat(g.job_id, g.lease_id));               // the worker keeps going for bob
  auto job = f.store->get_job(g.job_id);
  EXPECT_EQ((*job)->status, JobState::kRunning);
  EXPECT_EQ((*job)->error.find("cancelled"), std::string::npos) << (*job)->error;

  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
  ASSERT_TRUE(f.queue.complete(g.job_id, g.lease_id, testing::job_json(1), "").ok());
  EXPECT_EQ((*f.store->get_sweep(sb->sweep_id))->done, 1);
  EXPECT_EQ((*f.store->get_sweep(sb->sweep_id))->cancelled, 0);
}

// The last claim withdrawn stops the job; an admin's cancel withdraws all.
TEST(Store, CancelStopsAJobOnceNoSweepClaimsIt) {
  TwoUsers f;
  auto sa = f.store->submit_sweep(f.alice, "a", "{}", "test-version", make_jobs(2), f.now);
  auto sb = f.store->submit_sweep(f.bob, "b", "{}", "test-version", make_jobs(2), f.now);
  ASSERT_TRUE(sa.ok() && sb.ok());
  EXPECT_EQ(*f.store->cancel_sweep(sa->sweep_id, "alice", f.now), 2);
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs WHERE status = 'cancelled'"), "0");
  EXPECT_EQ(*f.store->cancel_sweep(sb->sweep_id, "bob", f.now), 2);
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs WHERE status = 'cancelled' AND error = 'cancelled by bob'"), "2");
  // Resubmitted, the job runs again; an admin's cancel then stops it at once.
  auto sc = f.store->submit_sweep(f.alice, "c", "{}", "test-version", make_jobs(1), f.now);
  ASSERT_TRUE(sc.ok());
  EXPECT_EQ(sc->revived, 1);
  const std::string id = f.one("SELECT job_id FROM sweep_jobs WHERE sweep_id = " + std::to_string(sc->sweep_id));
  EXPECT_EQ(*f.store->cancel_job(std::stoll(id), std::nullopt, "root", f.now), 1);
  EXPECT_EQ(f.one("SELECT status FROM jobs WHERE id = " + id), "cancelled");
}

}  // namespace
}  // namespace granlab::server
