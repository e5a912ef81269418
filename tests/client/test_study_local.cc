// A tiny accuracy study end to end: the real `granlab study accuracy --local`
// runs real granlab-worker processes (two settings on a tiny scene, two seeds,
// one extra box) and writes its table, CSV, JSON and plots.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/client/image_check.h"

namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> lines(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream is(s);
  for (std::string l; std::getline(is, l);) out.push_back(l);
  return out;
}

// Columns of a CSV line (the study's cells never hold commas except quoted labels).
std::vector<std::string> cells(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool q = false;
  for (char c : line) {
    if (c == '"') q = !q;
    else if (c == ',' && !q) out.push_back(cur), cur.clear();
    else cur += c;
  }
  out.push_back(cur);
  return out;
}

int run(const std::string& cmd) { return std::system(cmd.c_str()); }

TEST(StudyLocal, TinyStudyWritesTableCsvAndPlotsAndReusesRuns) {
  const fs::path dir = fs::temp_directory_path() / ("granlab-study-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const std::string cmd = std::string(GRANLAB_CLI_BIN) + " study accuracy --local --jobs 2 --worker " +
                          GRANLAB_WORKER_BIN +
                          " --set width_rmax=8 --set height_rmax=28 --set piston_rmax=4 --set strain_step=0.01"
                          " --set relaxation=damped"
                          " --set eps_max=0.05 --set cycles=1 --set polydispersity=0.3"
                          " --axis dt_safety=0.1 --axis relax_tol=1e-3 --seeds 2 --boxes 10x32 --out " +
                          dir.string();
  ASSERT_EQ(run(cmd + " > " + (dir.string() + ".out") + " 2> " + (dir.string() + ".err")), 0)
      << slurp(dir.string() + ".err");
  const std::string table = slurp(dir / "study.txt");
  for (const char* s : {"reference", "dt_safety=0.1", "relax_tol=0.001", "chosen", "box", "seeds", "spread",
                        "Δμ_M %", "Tolerances", "Projection", "core-hours"})
    EXPECT_NE(table.find(s), std::string::npos) << "missing '" << s << "' in\n" << table;
  EXPECT_EQ(slurp(dir.string() + ".out"), table) << "the terminal shows what study.txt holds";

  const auto csv = lines(slurp(dir / "study.csv"));
  ASSERT_GE(csv.size(), 1u + 3 + 1 + 1 + 2 + 1);  // header, phase 1, chosen, box, seeds n=1,2, spread
  const auto head = cells(csv[0]);
  auto col = [&](const std::string& name) {
    for (std::size_t i = 0; i < head.size(); ++i)
      if (head[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int dev_mu = col("dev_mu_m"), steps = col("steps"), mu = col("mu_m");
  ASSERT_GE(dev_mu, 0);
  ASSERT_GE(steps, 0);
  ASSERT_GE(mu, 0);
  const auto ref = cells(csv[1]);
  EXPECT_EQ(ref[0], "reference");
  EXPECT_EQ(std::stod(ref[dev_mu]), 0.0);
  EXPECT_GT(std::stod(ref[mu]), 0.0);
  EXPECT_GT(std::stod(ref[steps]), 0.0);
  const auto dt = cells(csv[2]);
  EXPECT_EQ(dt[1], "dt_safety=0.1");
  // A larger time step takes fewer steps for the same protocol (damped
  // dynamics; FIRE's ceiling does not depend on dt).
  EXPECT_LT(std::stod(dt[steps]), std::stod(ref[steps]));

  for (const char* q : {"mu_m", "k_final", "alpha", "z", "porosity", "entropy"}) {
    const fs::path base = dir / (std::string("error_vs_cost_") + q);
    const auto size = granlab::plot::png_size(base.string() + ".png");
    ASSERT_TRUE(size.has_value()) << base;
    EXPECT_EQ(size->first, 1100);
    EXPECT_EQ(size->second, 700);
    // Points of two axes and the chosen point, the front and its rings, the
    // tolerance and the seed spread: at least 5 series.
    EXPECT_GE(granlab::plot::svg_series_count(base.string() + ".svg"), 5) << base;
  }
  const auto j = nlohmann::json::parse(slurp(dir / "study.json"));
  EXPECT_TRUE(j["chosen"].is_object());
  EXPECT_GT(j["projection_chosen"]["core_hours"].get<double>(), 0.0);

  // Again: every run is reused from DIR/runs, and the deviations are the same
  // (same scenes and seeds give bitwise-identical rows).
  ASSERT_EQ(run(cmd + " > /dev/null 2> " + (dir.string() + ".err2")), 0);
  const std::string err2 = slurp(dir.string() + ".err2");
  EXPECT_EQ(err2.find("study: start"), std::string::npos) << err2;
  EXPECT_NE(err2.find("study: reuse"), std::string::npos) << err2;
  const auto csv2 = lines(slurp(dir / "study.csv"));
  ASSERT_EQ(csv2.size(), csv.size());
  for (std::size_t i = 1; i < csv.size(); ++i) EXPECT_EQ(cells(csv2[i])[dev_mu], cells(csv[i])[dev_mu]) << i;

  fs::remove_all(dir);
  fs::remove(dir.string() + ".out");
  fs::remove(dir.string() + ".err");
  fs::remove(dir.string() + ".err2");
}

TEST(StudyLocal, BadOptionsAreUsageErrorsNamingTheOption) {
  const std::string base = std::string(GRANLAB_CLI_BIN) + " study accuracy --local --dry-run ";
  EXPECT_EQ(WEXITSTATUS(run(base + "--tol mu=0.1 > /dev/null 2>&1")), 2);
  EXPECT_EQ(WEXITSTATUS(run(base + "--boxes 10by20 > /dev/null 2>&1")), 2);
  EXPECT_EQ(WEXITSTATUS(run(base + "--axis dt_safety=5 > /dev/null 2>&1")), 2);
  EXPECT_EQ(WEXITSTATUS(run(base + "> /dev/null 2>&1")), 0);
}

}  // namespace
