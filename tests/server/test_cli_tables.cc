// The `granlab` CLI against a real granlab-server with a local pool of two
// workers on a temporary database: submit a tiny sweep, watch it to the end,
// print the mohr and bulk tables as JSON, and check every row against the
// mean and sample std over seeds computed here straight from v_job_summary.
// Also: a table for an unknown sweep exits 1 with a message on stderr.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <thread>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "server_process.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

using nlohmann::json;
using testing::CliResult;
using testing::run_cli;
using testing::ServerProcess;
using testing::slurp;

using Key = std::tuple<double, double, double, bool>;  // mu, polydispersity, angularity, rotation
const char* const kQuantities[] = {"mu_m", "k_final_mpa", "alpha", "coordination", "porosity", "entropy"};
constexpr int kNq = 6;

struct Expected {
  int done = 0, total = 0;
  std::vector<double> values[kNq];  // per quantity, over the done jobs with a value
};

// Per parameter point, from v_job_summary joined with sweep_jobs (read-only).
std::map<Key, Expected> expected_from_db(const std::string& db_path, std::int64_t sweep_id) {
  std::map<Key, Expected> out;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "open " << db_path << ": " << (db ? sqlite3_errmsg(db) : "?");
    sqlite3_close(db);
    return out;
  }
  const char* sql =
      "SELECT v.mu, v.polydispersity, v.angularity, v.rotation, v.status, "
      "v.mu_m, v.k_final_mpa, v.alpha, v.coordination, v.porosity, v.entropy "
      "FROM v_job_summary v JOIN sweep_jobs sj ON sj.job_id = v.job_id WHERE sj.sweep_id = ? ORDER BY v.job_id";
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(db, sql, -1, &st, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "prepare: " << sqlite3_errmsg(db);
    sqlite3_close(db);
    return out;
  }
  sqlite3_bind_int64(st, 1, sweep_id);
  while (sqlite3_step(st) == SQLITE_ROW) {
    const Key k{sqlite3_column_double(st, 0), sqlite3_column_double(st, 1), sqlite3_column_double(st, 2),
                sqlite3_column_int64(st, 3) != 0};
    Expected& e = out[k];
    ++e.total;
    const std::string status = reinterpret_cast<const char*>(sqlite3_column_text(st, 4));
    if (status != "done") continue;
    ++e.done;
    for (int q = 0; q < kNq; ++q)
      if (sqlite3_column_type(st, 5 + q) != SQLITE_NULL) e.values[q].push_back(sqlite3_column_double(st, 5 + q));
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
  return out;
}

std::optional<double> mean_of(const std::vector<double>& v) {
  if (v.empty()) return std::nullopt;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

std::optional<double> sample_std_of(const std::vector<double>& v) {
  if (v.size() < 2) return std::nullopt;
  const double m = *mean_of(v);
  double s2 = 0;
  for (double x : v) s2 += (x - m) * (x - m);
  return std::sqrt(s2 / static_cast<double>(v.size() - 1));
}

// The JSON cell equals the expected value to a relative 1e-9 of `scale`.
void expect_cell(const json& row, const std::string& col, const std::optional<double>& want, double scale,
                 const std::string& where) {
  ASSERT_TRUE(row.contains(col)) << where << ": no column " << col << " in " << row.dump();
  if (!want) {
    EXPECT_TRUE(row[col].is_null()) << where << " " << col << " = " << row[col].dump();
    return;
  }
  ASSERT_TRUE(row[col].is_number()) << where << " " << col << " = " << row[col].dump();
  const double got = row[col].get<double>();
  EXPECT_NEAR(got, *want, 1e-9 * std::max({std::abs(*want), std::abs(scale), 1e-300}))
      << where << " " << col;
}

void expect_table_matches(const std::string& table, const json& rows, const std::map<Key, Expected>& want) {
  ASSERT_TRUE(rows.is_array()) << table << ": " << rows.dump();
  ASSERT_EQ(rows.size(), want.size()) << table << ": " << rows.dump(2);
  std::map<Key, bool> seen;
  for (const json& r : rows) {
    ASSERT_TRUE(r["mu"].is_number() && r["polydispersity"].is_number() && r["angularity"].is_number() &&
                r["rotation"].is_boolean())
        << table << ": " << r.dump();
    const Key k{r["mu"].get<double>(), r["polydispersity"].get<double>(), r["angularity"].get<double>(),
                r["rotation"].get<bool>()};
    const std::string where = table + " mu=" + r["mu"].dump() + " delta=" + r["polydispersity"].dump() +
                              " beta=" + r["angularity"].dump() + " rotation=" + r["rotation"].dump();
    auto it = want.find(k);
    ASSERT_NE(it, want.end()) << where << ": no such parameter point in the database";
    EXPECT_FALSE(seen[k]) << where << ": point listed twice";
    seen[k] = true;
    const Expected& e = it->second;
    EXPECT_EQ(r["jobs_done"], 2) << where;
    EXPECT_EQ(r["jobs_total"], 2) << where;
    EXPECT_EQ(e.done, 2) << where;
    EXPECT_EQ(e.total, 2) << where;
    for (int q = 0; q < kNq; ++q) {
      const std::string name = kQuantities[q];
      EXPECT_EQ(e.values[q].size(), 2u) << where << " " << name << ": a done job has no value";
      const auto m = mean_of(e.values[q]);
      expect_cell(r, name + "_mean", m, 0, where);
      expect_cell(r, name + "_std", sample_std_of(e.values[q]), m ? *m : 0, where);
    }
  }
}

TEST(CliTables, MohrAndBulkJsonMatchTheDatabase) {
  testing::TempDir dir;
  ServerProcess server(dir, 2, "", "cli.db");
  ASSERT_GT(server.port(), 0) << "server did not start:\n" << server.log();

  const CliResult sub = run_cli(dir, server.port(),
                                "submit -q --mu 0.2,0.4 --delta 0.5 --rotation off --seeds 2 --cycles 1 "
                                "--set width_rmax=8 --set height_rmax=28 --set piston_rmax=4 "
                                "--set strain_step=0.01 --set eps_max=0.05");
  ASSERT_EQ(sub.code, 0) << sub.out << sub.err;
  const std::int64_t sweep_id = std::atoll(sub.out.c_str());
  ASSERT_GT(sweep_id, 0) << "submit -q printed: " << sub.out;

  const CliResult watch = run_cli(dir, server.port(), "watch " + std::to_string(sweep_id));
  ASSERT_EQ(watch.code, 0) << watch.out << watch.err << "\n" << server.log();

  const CliResult mohr = run_cli(dir, server.port(), "table mohr --sweep " + std::to_string(sweep_id) + " --format json");
  ASSERT_EQ(mohr.code, 0) << mohr.err;
  const CliResult bulk = run_cli(dir, server.port(), "table bulk --sweep " + std::to_string(sweep_id) + " --format json");
  ASSERT_EQ(bulk.code, 0) << bulk.err;

  // An unknown sweep: the server says NOT_FOUND, the CLI exits 1 with a message.
  const CliResult missing = run_cli(dir, server.port(), "table mohr --sweep 999999");
  EXPECT_EQ(missing.code, 1) << missing.out << missing.err;
  EXPECT_FALSE(missing.err.empty());
  EXPECT_TRUE(missing.out.empty()) << missing.out;

  const int status = server.stop();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << server.log();

  const auto want = expected_from_db(server.db(), sweep_id);
  ASSERT_EQ(want.size(), 2u);
  std::vector<double> mus;
  for (const auto& [k, e] : want) {
    mus.push_back(std::get<0>(k));
    EXPECT_EQ(std::get<1>(k), 0.5);
    EXPECT_FALSE(std::get<3>(k));
  }
  EXPECT_EQ(mus, (std::vector<double>{0.2, 0.4}));

  const json mohr_rows = json::parse(mohr.out, nullptr, false);
  ASSERT_FALSE(mohr_rows.is_discarded()) << mohr.out;
  expect_table_matches("mohr", mohr_rows, want);
  const json bulk_rows = json::parse(bulk.out, nullptr, false);
  ASSERT_FALSE(bulk_rows.is_discarded()) << bulk.out;
  expect_table_matches("bulk", bulk_rows, want);
}

}  // namespace
}  // namespace granlab::server
