// The SQLite store and the queue on top of it, without gRPC: schema and
// migrations, views, row round trips, idempotence, sharing, cancel, tokens
// (leases and their expiry: test_store_leases.cc).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "dem/scene.h"
#include "server/queue.h"
#include "server/records.h"
#include "server/sqlite.h"
#include "server/store.h"
#include "server_test_util.h"
#include "store_fixture.h"

namespace granlab::server {
namespace {

using testing::Fixture;
using testing::make_jobs;
using testing::TempDir;
using nlohmann::json;

TEST(Store, MigratesAnEmptyFileToTheLatestSchemaInWalMode) {
  TempDir dir;
  const std::string path = dir.file("new.db");
  {
    auto s = testing::open_store(path);
    ASSERT_TRUE(s);
    auto v = s->schema_version();
    ASSERT_TRUE(v.ok());
    EXPECT_EQ(*v, Store::latest_schema_version());
    auto mode = s->tables().query("PRAGMA journal_mode");
    ASSERT_TRUE(mode.ok());
    EXPECT_EQ(mode->rows.at(0).at(0), "wal");
    auto tables = s->tables().query("SELECT name FROM sqlite_master WHERE type IN ('table', 'view') ORDER BY name");
    ASSERT_TRUE(tables.ok());
    std::set<std::string> names;
    for (auto& r : tables->rows) names.insert(r[0]);
    for (const char* t : {"schema_version", "users", "tokens", "sweeps", "jobs", "sweep_jobs", "states", "cycles",
                          "histograms", "checkpoints", "snapshots", "v_job_summary", "v_states", "v_state_table",
                          "v_cycle_table"})
      EXPECT_TRUE(names.count(t)) << "missing " << t;
  }
  // Reopening applies nothing twice.
  auto again = testing::open_store(path);
  ASSERT_TRUE(again);
  auto rows = again->tables().query("SELECT COUNT(*) FROM schema_version");
  ASSERT_TRUE(rows.ok());
  EXPECT_EQ(rows->rows[0][0], std::to_string(Store::latest_schema_version()));
  auto local = again->tables().query("SELECT COUNT(*) FROM users WHERE name = 'local'");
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
    auto t = f.store->tables().query(std::string("SELECT * FROM ") + view + " LIMIT 0");
    EXPECT_TRUE(t.ok()) << t.status().ToString();
    return t.ok() ? t->columns : std::vector<std::string>{};
  };
  const std::vector<std::string> summary = {"job_id", "status", "mu", "polydispersity", "angularity", "rotation",
                                            "seed", "scene_hash", "code_version", "summary_cycle", "mu_m",
                                            "cohesion_mpa", "k_final_mpa", "alpha", "coordination", "porosity",
                                            "entropy", "limit_cycle", "physics_version", "worker_build",
                                            "a_c", "a_n", "a_t"};
  EXPECT_EQ(cols("v_job_summary"), summary);
  const std::vector<std::string> states = {
      "job_id", "idx", "cycle", "phase", "mu", "polydispersity", "angularity", "rotation", "seed", "eps_yy",
      "sigma_yy_mpa", "sigma_xx_mpa", "sigma_xx_lw_mpa", "coordination", "coordination_no_rattlers", "porosity",
      "entropy", "mean_overlap", "max_overlap", "steps", "converged", "wall_s", "sigma_xy_lw_mpa", "k0",
      "mechanical_coordination", "rattler_fraction", "a_c", "theta_c_deg", "a_n", "theta_n_deg", "a_t", "theta_t_deg",
      "a_l", "theta_l_deg", "q_over_p_sff", "q_over_p_lw", "sliding_fraction", "strong_share", "json"};
  EXPECT_EQ(cols("v_states"), states);
  const std::vector<std::string> cycles = {
      "job_id", "cycle", "mu", "polydispersity", "angularity", "rotation", "seed", "mu_m", "cohesion_mpa", "mu_m_c0",
      "k_final_mpa", "k0_mpa", "a_mpa", "alpha", "coordination", "porosity", "entropy", "complete", "stationary",
      "a_c", "a_n", "a_t", "q_over_p_sff", "loop_work_mj_m3", "strain_ratchet"};
  EXPECT_EQ(cols("v_cycle_table"), cycles);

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
  auto t = f.store->tables().query(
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
  auto job = f.store->sweeps().get_job(g.job_id);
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
  auto sa = f.store->sweeps().get_sweep(a.sweep_id);
  auto sb = f.store->sweeps().get_sweep(b.sweep_id);
  EXPECT_EQ((*sa)->jobs, 3);
  EXPECT_EQ((*sb)->jobs, 4);
  // Another code version is another computation.
  auto c = f.store->sweeps().submit_sweep(f.owner, "t", "{}", "other-version", make_jobs(3));
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->known, 0);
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
  auto job = f.store->sweeps().get_job(g.job_id);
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

TEST(Store, RunningJobEtaFollowsThePreviousCyclesWallTimes) {
  Fixture f;
  auto jobs = make_jobs(1);
  jobs[0].cycles_planned = 3;
  jobs[0].states_per_cycle = 4;
  ASSERT_TRUE(f.store->sweeps().submit_sweep(f.owner, "eta", "{}", "test-version", jobs).ok());
  auto g = f.lease();
  auto report = [&](std::int64_t idx, int cycle, double wall) {
    auto j = json::parse(testing::state_json(idx, cycle));
    j["wall_s"] = wall;
    ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, idx, j.dump()).ok());
  };
  auto eta = [&] {
    auto r = f.store->sweeps().get_job(g.job_id);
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
  auto listed = f.store->sweeps().list_jobs(JobFilter{});
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 1u);
  EXPECT_DOUBLE_EQ((*listed)[0].eta_s, 12);
}

TEST(Store, TokensAreStoredAsHashesOnly) {
  Fixture f;
  auto tok = f.store->tokens().create_token("alice", Role::kUser);
  ASSERT_TRUE(tok.ok());
  EXPECT_EQ(tok->rfind("glt_", 0), 0u);
  auto id = f.store->tokens().identify(*tok);
  ASSERT_TRUE(id.ok() && *id);
  EXPECT_EQ((*id)->name, "alice");
  EXPECT_EQ((*id)->role, Role::kUser);
  auto none = f.store->tokens().identify(*tok + "x");
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(*none);
  EXPECT_EQ(f.one("SELECT sha256 FROM tokens"), token_sha256(*tok));
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM tokens WHERE sha256 LIKE '%" + tok->substr(4, 16) + "%'"), "0");
  auto bad = f.store->tokens().create_token("no spaces", Role::kUser);
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  auto list = f.store->tokens().list_tokens();
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 1u);
  EXPECT_EQ((*list)[0].sha256_prefix, token_sha256(*tok).substr(0, 12));
}

// Which addresses count as loopback: tests/dem/test_address.cc.
TEST(Auth, ListenPolicyAndBearerTokens) {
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
  auto sb = f.store->sweeps().submit_sweep(f.bob, "b", "{}", "test-version", make_jobs(1));
  auto sa = f.store->sweeps().submit_sweep(f.alice, "a", "{}", "test-version", make_jobs(1));
  ASSERT_TRUE(sa.ok() && sb.ok());
  ASSERT_EQ(sa->known, 1);  // the same job
  auto g = f.lease();
  ASSERT_TRUE(g.has_job);

  EXPECT_EQ(*f.store->sweeps().cancel_sweep(sa->sweep_id, "alice"), 1);     // alice's claim withdrawn
  EXPECT_EQ(*f.store->sweeps().cancel_job(g.job_id, f.alice, "alice"), 0);  // nothing of hers left to withdraw
  EXPECT_FALSE(*f.queue.heartbeat(g.job_id, g.lease_id));               // the worker keeps going for bob
  auto job = f.store->sweeps().get_job(g.job_id);
  EXPECT_EQ((*job)->status, JobState::kRunning);
  EXPECT_EQ((*job)->error.find("cancelled"), std::string::npos) << (*job)->error;

  ASSERT_TRUE(f.queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, testing::state_json(0)).ok());
  ASSERT_TRUE(f.queue.complete(g.job_id, g.lease_id, testing::job_json(1), "").ok());
  EXPECT_EQ((*f.store->sweeps().get_sweep(sb->sweep_id))->done, 1);
  EXPECT_EQ((*f.store->sweeps().get_sweep(sb->sweep_id))->cancelled, 0);
}

// The last claim withdrawn stops the job; an admin's cancel withdraws all.
TEST(Store, CancelStopsAJobOnceNoSweepClaimsIt) {
  TwoUsers f;
  auto sa = f.store->sweeps().submit_sweep(f.alice, "a", "{}", "test-version", make_jobs(2));
  auto sb = f.store->sweeps().submit_sweep(f.bob, "b", "{}", "test-version", make_jobs(2));
  ASSERT_TRUE(sa.ok() && sb.ok());
  EXPECT_EQ(*f.store->sweeps().cancel_sweep(sa->sweep_id, "alice"), 2);
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs WHERE status = 'cancelled'"), "0");
  EXPECT_EQ(*f.store->sweeps().cancel_sweep(sb->sweep_id, "bob"), 2);
  EXPECT_EQ(f.one("SELECT COUNT(*) FROM jobs WHERE status = 'cancelled' AND error = 'cancelled by bob'"), "2");
  // Resubmitted, the job runs again; an admin's cancel then stops it at once.
  auto sc = f.store->sweeps().submit_sweep(f.alice, "c", "{}", "test-version", make_jobs(1));
  ASSERT_TRUE(sc.ok());
  EXPECT_EQ(sc->revived, 1);
  const std::string id = f.one("SELECT job_id FROM sweep_jobs WHERE sweep_id = " + std::to_string(sc->sweep_id));
  EXPECT_EQ(*f.store->sweeps().cancel_job(std::stoll(id), std::nullopt, "root"), 1);
  EXPECT_EQ(f.one("SELECT status FROM jobs WHERE id = " + id), "cancelled");
}

}  // namespace
}  // namespace granlab::server
