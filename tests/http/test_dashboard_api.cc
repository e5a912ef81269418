// The dashboard's JSON API against a real granlab-server process over a
// store with real rows (dashboard_fixture.h).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <nlohmann/json.hpp>

#include <set>

#include "dashboard_fixture.h"
#include "server/schema.h"

namespace granlab::server::testing {
namespace {

using nlohmann::json;

class DashboardApi : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    db_ = dir_->file("dash.db");
    store_ = new DashboardStore(fill_store(db_));
    server_ = new DashboardProcess(*dir_, db_, "127.0.0.1:0");
    ASSERT_GT(server_->port(), 0) << server_->log();
  }
  static void TearDownTestSuite() {
    delete server_;
    delete store_;
    delete dir_;
  }

  static httplib::Result get(const std::string& path, const std::string& token = "") {
    httplib::Client c("127.0.0.1", server_->port());
    c.set_read_timeout(10, 0);
    httplib::Headers h;
    if (!token.empty()) h.emplace("Authorization", "Bearer " + token);
    return c.Get(path.c_str(), h);
  }
  static json get_json(const std::string& path, int want_status = 200, const std::string& token = "") {
    auto r = get(path, token);
    EXPECT_TRUE(r) << path;
    if (!r) return json();
    EXPECT_EQ(r->status, want_status) << path << ": " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/json") << path;
    return json::parse(r->body, nullptr, false);
  }
  // Every page of `path` (which has no query yet) with `limit`, concatenated.
  static json all_pages(const std::string& path, int limit, int* pages = nullptr) {
    json items = json::array();
    std::string token;
    int n = 0;
    do {
      std::string url = path + (path.find('?') == std::string::npos ? "?" : "&") + "limit=" + std::to_string(limit);
      if (!token.empty()) url += "&page_token=" + token;
      json p = get_json(url);
      for (auto& it : p["items"]) items.push_back(it);
      EXPECT_LE(p["items"].size(), static_cast<size_t>(limit));
      token = p["next_page_token"].is_null() ? "" : p["next_page_token"].get<std::string>();
      ++n;
    } while (!token.empty() && n < 1000);
    if (pages) *pages = n;
    return items;
  }

  static TempDir* dir_;
  static std::string db_;
  static DashboardStore* store_;
  static DashboardProcess* server_;
};
TempDir* DashboardApi::dir_ = nullptr;
std::string DashboardApi::db_;
DashboardStore* DashboardApi::store_ = nullptr;
DashboardProcess* DashboardApi::server_ = nullptr;

TEST_F(DashboardApi, SweepsCarryTheCliFieldsAndCounts) {
  json p = get_json("/api/v1/sweeps");  // loopback, no token: the admin "local" sees all
  ASSERT_EQ(p["items"].size(), 2u);
  const json& s = p["items"][0];
  for (const char* k : {"id", "name", "owner", "jobs", "queued", "running", "done", "failed", "cancelled", "created_at", "spec"})
    EXPECT_TRUE(s.contains(k)) << k;
  EXPECT_EQ(s["name"], "friction");
  EXPECT_EQ(s["owner"], "alice");
  EXPECT_EQ(s["jobs"], 4);
  EXPECT_EQ(s["done"], 4);
  EXPECT_EQ(s["spec"]["mu"], json({0.1, 0.3}));
  EXPECT_EQ(s["spec"]["seeds"], 2);
  EXPECT_EQ(p["items"][1]["queued"], 1);
  EXPECT_TRUE(p["next_page_token"].is_null());
}

TEST_F(DashboardApi, JobCarriesTheFieldsOfGranlabShowJob) {
  const std::int64_t id = store_->alice_jobs[0];
  json j = get_json("/api/v1/jobs/" + std::to_string(id));
  // The keys of `granlab show job ID --format json` (the Job message).
  for (const char* k : {"id", "sweep_id", "scene_json", "scene_hash", "seed", "status", "attempts", "worker_host",
                        "states_done", "cycle", "cycles_planned", "error", "eps_yy", "sigma_yy_mpa", "eta_s",
                        "code_version", "wall_s", "physics_version", "worker_build"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["status"], "DONE");
  EXPECT_EQ(j["states_done"], kStatesPerJob);
  EXPECT_EQ(j["sweep_id"], 1);
  EXPECT_EQ(j["worker_host"], "test-host");
  EXPECT_TRUE(j["scene_json"].is_object());
  EXPECT_DOUBLE_EQ(j["wall_s"].get<double>(), 2.5);  // the job row's own wall time
  EXPECT_EQ(j["eta_s"], 0.0);
}

// The operator's view: admins only; its queue depth is the store's (the
// fixture: bob's job queued, alice's four done).
TEST_F(DashboardApi, ServerLoadIsForAdminsAndCountsTheQueue) {
  get_json("/api/v1/server", 403, store_->tokens["alice"]);
  json v = get_json("/api/v1/server", 200, store_->tokens["root"]);
  for (const char* k : {"window_s", "workers", "queued", "running", "rows_per_s", "batches_per_s", "commits_per_s",
                        "rows_per_commit", "commit_mean_ms", "commit_max_ms", "writer_busy", "rows_total"})
    EXPECT_TRUE(v.contains(k)) << k;
  EXPECT_EQ(v["queued"], 1);
  EXPECT_EQ(v["running"], 0);
  EXPECT_EQ(v["workers"], 0);  // this server has no worker and none called
}

TEST_F(DashboardApi, PagesConcatenatedAreTheWholeTable) {
  const std::string job = "/api/v1/jobs/" + std::to_string(store_->alice_jobs[1]);
  int pages = 0;
  json paged = all_pages(job + "/states", 5, &pages);
  EXPECT_EQ(pages, 3);  // 12 states: 5 + 5 + 2
  json whole = get_json(job + "/states?limit=5000")["items"];
  ASSERT_EQ(whole.size(), static_cast<size_t>(kStatesPerJob));
  EXPECT_EQ(paged, whole);
  for (int i = 0; i < kStatesPerJob; ++i) EXPECT_EQ(whole[i]["idx"], i);
  // A sweep's states: two-part tokens across job boundaries.
  json sweep_paged = all_pages("/api/v1/sweeps/1/states", 7);
  json sweep_whole = get_json("/api/v1/sweeps/1/states?limit=5000")["items"];
  EXPECT_EQ(sweep_whole.size(), 4u * kStatesPerJob);
  EXPECT_EQ(sweep_paged, sweep_whole);
  EXPECT_EQ(all_pages("/api/v1/jobs", 1, &pages).size(), 5u);
  EXPECT_EQ(pages, 5);
  EXPECT_EQ(all_pages("/api/v1/sweeps/1/cycles", 3).size(), 8u);
  EXPECT_EQ(all_pages("/api/v1/sweeps", 1).size(), 2u);
}

// The rows carry the measures the store's tables read from each row's JSON
// (the anisotropies, loop work, ...), with the row's own numbers.
TEST_F(DashboardApi, RowsCarryTheMeasuresOfTheStoresTables) {
  const std::string job = "/api/v1/jobs/" + std::to_string(store_->alice_jobs[1]);
  const json states = get_json(job + "/states?limit=5000")["items"];
  ASSERT_FALSE(states.empty());
  const json whole = get_json(job + "/states/" + std::to_string(states[3]["idx"].get<int>()));
  for (const char* k : state_json_columns()) {
    ASSERT_TRUE(states[3].contains(k)) << k;
    EXPECT_EQ(states[3][k], whole[k]) << k;
  }
  const json cycles = get_json(job + "/cycles")["items"];
  ASSERT_FALSE(cycles.empty());
  for (const char* k : cycle_json_columns()) EXPECT_TRUE(cycles[0].contains(k)) << k;
}

TEST_F(DashboardApi, FiltersSelectJobsAndRows) {
  json p = get_json("/api/v1/sweeps/1/jobs?mu=0.3");
  ASSERT_EQ(p["items"].size(), 2u);
  for (const auto& j : p["items"]) EXPECT_DOUBLE_EQ(j["mu"].get<double>(), 0.3);
  EXPECT_EQ(get_json("/api/v1/jobs?status=queued")["items"].size(), 1u);
  EXPECT_EQ(get_json("/api/v1/jobs?status=DONE&rotation=on")["items"].size(), 4u);
  EXPECT_EQ(get_json("/api/v1/jobs?rotation=false")["items"][0]["mu"], 0.5);
  EXPECT_EQ(get_json("/api/v1/jobs?delta=0.5&beta=0&mu=0.1")["items"].size(), 2u);
  EXPECT_EQ(get_json("/api/v1/sweeps/1/jobs?mu=0.2")["items"].size(), 0u);
  json mohr = get_json("/api/v1/sweeps/1/mohr");
  ASSERT_EQ(mohr["items"].size(), 2u);  // two parameter points, two seeds each
  EXPECT_EQ(mohr["items"][0]["jobs_done"], 2);
  // Seeds k = 0, 1 at mu 0.1: limit cycle unknown, so each job's last cycle (2): 0.2 + 0.01 k + 0.002.
  EXPECT_NEAR(mohr["items"][0]["mu_m_mean"].get<double>(), 0.207, 1e-12);
  EXPECT_EQ(get_json("/api/v1/sweeps/1/mohr?mu=0.3")["items"].size(), 1u);
  EXPECT_EQ(get_json("/api/v1/jobs/" + std::to_string(store_->alice_jobs[0]) + "/states?cycle=2")["items"].size(),
            static_cast<size_t>(kStatesPerJob / 2));
}

TEST_F(DashboardApi, CsvHasTheColumnsAsHeaderAndEveryRow) {
  auto r = get("/api/v1/sweeps/1/states?format=csv");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/csv");
  const std::string header = r->body.substr(0, r->body.find('\n'));
  EXPECT_EQ(header.rfind("job_id,idx,cycle,phase,mu,polydispersity,angularity,rotation,seed,eps_yy,sigma_yy_mpa", 0), 0u)
      << header;
  EXPECT_EQ(std::count(r->body.begin(), r->body.end(), '\n'), 1 + 4 * kStatesPerJob);
  auto m = get("/api/v1/sweeps/1/bulk?format=csv");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->body.rfind("mu,polydispersity,angularity,rotation,jobs_done,jobs_total,k_final_mpa_mean", 0), 0u);
  EXPECT_NE(m->body.find("\n0.1,0.5,0,true,2,2,"), std::string::npos) << m->body;
  // Numbers as the CLI's CSV writes them: 0, not 0.0 (angularity).
  EXPECT_NE(r->body.find(",0.5,0,true,"), std::string::npos);
  auto j = get("/api/v1/jobs?format=csv");
  ASSERT_TRUE(j);
  EXPECT_EQ(std::count(j->body.begin(), j->body.end(), '\n') - 1, 5);  // scene JSON is quoted, one line per job
}

TEST_F(DashboardApi, BadParametersAre400NamingTheParameter) {
  struct Case {
    const char* path;
    const char* param;
  } cases[] = {
      {"/api/v1/jobs?mu=abc", "mu"},          {"/api/v1/jobs?limit=0", "limit"},
      {"/api/v1/jobs?limit=100000", "limit"}, {"/api/v1/jobs?muu=0.3", "muu"},
      {"/api/v1/jobs?status=finished", "status"}, {"/api/v1/jobs?rotation=maybe", "rotation"},
      {"/api/v1/sweeps?page_token=xyz", "page_token"}, {"/api/v1/sweeps/1/states?page_token=3", "page_token"},
      {"/api/v1/sweeps/1/mohr?format=xml", "format"}, {"/api/v1/jobs?format=csv&limit=5", "limit"},
      {"/api/v1/jobs?mu=1&mu=2", "mu"},
  };
  for (const Case& c : cases) {
    json e = get_json(c.path, 400);
    EXPECT_EQ(e["error"]["parameter"], c.param) << c.path << ": " << e.dump();
    EXPECT_NE(e["error"]["message"].get<std::string>().find(c.param), std::string::npos) << e.dump();
  }
}

TEST_F(DashboardApi, MissingThingsAre404) {
  EXPECT_EQ(get_json("/api/v1/jobs/999", 404)["error"]["status"], 404);
  get_json("/api/v1/sweeps/77/jobs", 404);
  get_json("/api/v1/nothing", 404);
  get_json("/api/v1/jobs/1/snapshots/5", 404);
  auto page = get("/jobs/999");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 404);
  EXPECT_NE(page->body.find("job 999 does not exist"), std::string::npos);
}

TEST_F(DashboardApi, UsersSeeTheirOwnSweepsAdminsAll) {
  const auto& t = store_->tokens;
  json bob = get_json("/api/v1/sweeps", 200, t.at("bob"));
  ASSERT_EQ(bob["items"].size(), 1u);
  EXPECT_EQ(bob["items"][0]["owner"], "bob");
  EXPECT_EQ(get_json("/api/v1/jobs", 200, t.at("bob"))["items"].size(), 1u);
  EXPECT_EQ(get_json("/api/v1/sweeps/1", 403, t.at("bob"))["error"]["status"], 403);
  get_json("/api/v1/jobs/" + std::to_string(store_->alice_jobs[0]) + "/states", 403, t.at("bob"));
  EXPECT_EQ(get_json("/api/v1/sweeps", 200, t.at("alice"))["items"].size(), 1u);
  EXPECT_EQ(get_json("/api/v1/sweeps", 200, t.at("root"))["items"].size(), 2u);
  get_json("/api/v1/sweeps", 401, "glt_not-a-token");
  get_json("/api/v1/sweeps", 403, t.at("w"));
  EXPECT_EQ(get_json("/api/v1/whoami", 200, t.at("alice"))["user"], "alice");
}

TEST_F(DashboardApi, PagesAreServedWithTheirScripts) {
  auto r = get("/sweeps/1");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_NE(r->body.find("data-id=\"1\""), std::string::npos);
  auto chart = get("/static/chart.min.js");
  ASSERT_TRUE(chart);
  EXPECT_EQ(chart->status, 200);
  EXPECT_NE(chart->body.find("Chart.js v3"), std::string::npos);  // Debian's file, embedded
  EXPECT_EQ(get("/compare?jobs=1")->status, 400);
  EXPECT_EQ(get("/compare?jobs=1,2")->status, 200);
}

TEST(DashboardLive, RowsStoredWhileServingAreSeenAtOnce) {
  // The dashboard's pooled read connections must not keep an old snapshot:
  // a worker's commit (here from another process's Store) shows up in the
  // next request.
  TempDir dir;
  const std::string db = dir.file("live.db");
  fill_store(db);
  DashboardProcess p(dir, db, "127.0.0.1:0");
  ASSERT_GT(p.port(), 0) << p.log();
  httplib::Client c("127.0.0.1", p.port());
  auto sweep = [&] { return json::parse(c.Get("/api/v1/sweeps/2")->body); };
  EXPECT_EQ(sweep()["queued"], 1);
  const std::int64_t id = run_bobs_job(db, 3, false);
  json s = sweep();
  EXPECT_EQ(s["running"], 1);
  EXPECT_EQ(s["done"], 0);
  json j = json::parse(c.Get(("/api/v1/jobs/" + std::to_string(id)).c_str())->body);
  EXPECT_EQ(j["status"], "RUNNING");
  EXPECT_EQ(j["states_done"], 3);
  EXPECT_EQ(j["worker_host"], "live-host");
  json page = json::parse(c.Get(("/api/v1/jobs/" + std::to_string(id) + "/states?page_token=1").c_str())->body);
  ASSERT_EQ(page["items"].size(), 1u);  // a live page's "rows since index 1"
  EXPECT_EQ(page["items"][0]["idx"], 2);
}

// A client that opens a connection, sends half its headers and stops.
int stalled_connection(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return -1;
  const char half[] = "GET /api/v1/sweeps HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  (void)!send(fd, half, sizeof half - 1, 0);
  return fd;
}

double seconds_for_a_request(int port) {
  const auto t0 = std::chrono::steady_clock::now();
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(30, 0);
  auto r = c.Get("/api/v1/whoami");
  EXPECT_TRUE(r && r->status == 200);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

TEST(DashboardLoad, StalledClientsHoldNoThread) {
  // Reads are asynchronous: a client that sent half its headers waits for
  // its deadline without a thread, so one thread serves everyone else.
  TempDir dir;
  DashboardProcess p(dir, dir.file("load.db"), "127.0.0.1:0", {"--http-threads", "1"});
  ASSERT_GT(p.port(), 0) << p.log();
  std::vector<int> fds;
  for (int i = 0; i < 8; ++i) fds.push_back(stalled_connection(p.port()));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // Answered at once, not after the 10 s request deadline (3 s leaves a
  // loaded sanitizer build room).
  EXPECT_LT(seconds_for_a_request(p.port()), 3.0);
  for (int fd : fds) close(fd);
}

// serve --reports DIR: each DIR/NAME/report.html, listed and served to
// admins under a sandboxing CSP; nothing outside DIR.
TEST(DashboardReports, AdminsSeeTheReportsFolderAndNothingOutsideIt) {
  TempDir dir;
  const std::string db = dir.file("r.db");
  DashboardStore store = fill_store(db);
  const std::string reports = dir.file("reports");
  std::filesystem::create_directories(reports + "/w50");
  std::filesystem::create_directories(reports + "/empty");
  std::ofstream(reports + "/w50/report.html") << "<!doctype html><h1>programme study W50</h1>";
  std::ofstream(dir.file("secret.html")) << "outside";
  std::filesystem::create_directories(reports + "/link");
  std::filesystem::create_symlink(dir.file("secret.html"), reports + "/link/report.html");
  DashboardProcess p(dir, db, "127.0.0.1:0", {"--reports", reports});
  ASSERT_GT(p.port(), 0) << p.log();
  httplib::Client c("127.0.0.1", p.port());
  auto list = c.Get("/reports");
  ASSERT_TRUE(list);
  EXPECT_EQ(list->status, 200);
  EXPECT_NE(list->body.find("href=\"/reports/w50/\""), std::string::npos) << list->body;
  EXPECT_EQ(list->body.find("empty"), std::string::npos);  // no report.html
  EXPECT_EQ(list->body.find("/reports/link/"), std::string::npos);  // leads outside the folder
  auto r = c.Get("/reports/w50/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_NE(r->body.find("programme study W50"), std::string::npos);
  const std::string csp = r->get_header_value("Content-Security-Policy");
  EXPECT_EQ(csp.rfind("sandbox;", 0), 0u) << csp;
  EXPECT_NE(csp.find("default-src 'none'"), std::string::npos);
  for (const char* bad : {"/reports/link/", "/reports/empty/", "/reports/..%2Fsecret.html", "/reports/.."})
    EXPECT_EQ(c.Get(bad)->status, 404) << bad;
  httplib::Headers alice = {{"Authorization", "Bearer " + store.tokens.at("alice")}};
  EXPECT_EQ(c.Get("/reports", alice)->status, 403);
  EXPECT_EQ(c.Get("/reports/w50/", alice)->status, 403);
  // Without --reports there is nothing to see.
  TempDir other;
  DashboardProcess q(other, other.file("q.db"), "127.0.0.1:0");
  httplib::Client cq("127.0.0.1", q.port());
  EXPECT_EQ(cq.Get("/reports")->status, 404);
}

TEST(DashboardPolicy, NonLoopbackWithoutTlsIsRefused) {
  TempDir dir;
  DashboardProcess p(dir, dir.file("x.db"), "0.0.0.0:0");
  EXPECT_EQ(p.exit_code(), 2) << p.log();
  EXPECT_NE(p.log().find("without TLS"), std::string::npos) << p.log();
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.db")));  // refused before touching the store
}

}  // namespace
}  // namespace granlab::server::testing
