// The pages in a real browser: headless Chromium loads each page from a real
// granlab-server over a store with real rows, runs its scripts, and the DOM
// it dumps must hold the values the store holds (table cells, the number of
// plotted points, the job count). Skipped when chromium is not installed.
#include <cstdio>

#include "dashboard_fixture.h"

namespace granlab::server::testing {
namespace {

const char* chromium() {
  for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser"})
    if (access(p, X_OK) == 0) return p;
  return nullptr;
}

// The DOM after the page's scripts ran (virtual time lets the first fetches
// and draws finish without waiting in real time for the polling timers).
std::string dump_dom(const TempDir& dir, const std::string& url) {
  const std::string cmd = std::string(chromium()) +
                          " --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --no-first-run"
                          " --user-data-dir=" + dir.file("chromium-profile") +
                          " --virtual-time-budget=8000 --dump-dom '" + url + "' 2>/dev/null";
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[8192];
  for (size_t k; (k = fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, k);
  pclose(p);
  return out;
}

// The data-points attribute (common.js chart()) of the canvas whose
// aria-label is `label`; Chart.js puts its own attributes in between.
std::string points_of(const std::string& dom, const std::string& label) {
  const auto at = dom.find("aria-label=\"" + label + "\"");
  if (at == std::string::npos) return "no chart '" + label + "'";
  const std::string tag = dom.substr(at, dom.find('>', at) - at);
  const auto p = tag.find("data-points=\"");
  if (p == std::string::npos) return "not drawn";
  const auto from = p + 13;
  return tag.substr(from, tag.find('"', from) - from);
}

// The text right after the opening tag of the element with id `id`.
std::string text_of(const std::string& dom, const std::string& id) {
  const auto at = dom.find("id=\"" + id + "\"");
  if (at == std::string::npos) return "no element '" + id + "'";
  const auto from = dom.find('>', at) + 1;
  return dom.substr(from, dom.find('<', from) - from);
}

TEST(DashboardBrowser, PagesShowWhatTheStoreHolds) {
  if (!chromium()) GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
  TempDir dir;
  const std::string db = dir.file("dash.db");
  DashboardStore store = fill_store(db, /*big_snapshot=*/true);
  DashboardProcess server(dir, db, "127.0.0.1:0");
  ASSERT_GT(server.port(), 0) << server.log();
  const std::string base = "http://127.0.0.1:" + std::to_string(server.port());

  const std::string sweeps = dump_dom(dir, base + "/");
  EXPECT_NE(sweeps.find("id=\"sweeps-table\""), std::string::npos) << sweeps.substr(0, 2000);
  EXPECT_NE(sweeps.find(">friction</a>"), std::string::npos);
  EXPECT_NE(sweeps.find(">alice<"), std::string::npos);

  const std::string sweep = dump_dom(dir, base + "/sweeps/1");
  // mu 0.1: mean of 0.202 and 0.212, std 0.00707 (two seeds).
  EXPECT_NE(sweep.find("data-col=\"mu_m_mean\">0.207 ± 0.0071<"), std::string::npos) << sweep.substr(0, 4000);
  EXPECT_EQ(text_of(sweep, "job-count"), "(1–4 of 4)");
  EXPECT_NE(sweep.find("4 of 4 done"), std::string::npos);
  // The four plots over mu: two points each (one series: delta 0.5, beta 0, rotation on).
  EXPECT_EQ(points_of(sweep, "μ_M (Mohr–Coulomb friction)"), "2");
  EXPECT_EQ(points_of(sweep, "porosity"), "2");

  const std::string job = dump_dom(dir, base + "/jobs/" + std::to_string(store.alice_jobs[0]));
  EXPECT_EQ(points_of(job, "σ_yy – ε_yy loops"), std::to_string(kStatesPerJob));
  EXPECT_EQ(points_of(job, "μ_M per cycle"), "2");
  EXPECT_EQ(text_of(job, "job-status"), "done");

  // The job's 10^4-grain snapshot is drawn (its timing is not measurable
  // here: under virtual time the page's clock stands still while it draws).
  const std::string caption = text_of(job, "packing-caption");
  EXPECT_EQ(caption.rfind("10000 grains, fetched and drawn in ", 0), 0u) << caption;

  // Progress moves: bob's queued job runs and finishes while the server
  // serves (a worker's commits, written here from this process).
  EXPECT_NE(dump_dom(dir, base + "/sweeps/2").find("0 of 1 done, 0 running, 1 queued"), std::string::npos);
  run_bobs_job(db, 4, true);
  const std::string after = dump_dom(dir, base + "/sweeps/2");
  EXPECT_NE(after.find("1 of 1 done, 0 running, 0 queued"), std::string::npos) << after.substr(0, 3000);

  const std::string cmp = dump_dom(dir, base + "/compare?jobs=1,3");
  // Jobs 1 and 3 differ in mu only (same seed, rotation, delta).
  EXPECT_NE(cmp.find("class=\"diff\" data-key=\"mu\""), std::string::npos) << cmp.substr(0, 4000);
  EXPECT_EQ(cmp.find("class=\"diff\" data-key=\"seed\""), std::string::npos);
  EXPECT_EQ(points_of(cmp, "μ_M per cycle"), "4");
  EXPECT_EQ(points_of(cmp, "σ_yy – ε_yy (all cycles)"), std::to_string(2 * kStatesPerJob));
}

}  // namespace
}  // namespace granlab::server::testing
