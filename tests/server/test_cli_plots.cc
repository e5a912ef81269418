// `granlab plot` end to end: a real server with a local pool runs a
// tiny sweep; the CLI draws a job's packing (from its stored snapshot) and
// loops, and the sweep's pictures, over gRPC; a standalone run's --json file
// is drawn without a server. Each is checked as an image.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include <nlohmann/json.hpp>

#include "server_process.h"
#include "server_test_util.h"
#include "tests/client/image_check.h"

namespace granlab::server {
namespace {

using testing::CliResult;
using testing::run_cli;
using testing::ServerProcess;

void expect_image(const std::string& base, int w, int h, int series_at_least, int series_at_most) {
  const auto size = plot::png_size(base + ".png");
  ASSERT_TRUE(size.has_value()) << base << ".png";
  EXPECT_EQ(size->first, w);
  EXPECT_EQ(size->second, h);
  const int n = plot::svg_series_count(base + ".svg");
  EXPECT_GE(n, series_at_least) << base;
  EXPECT_LE(n, series_at_most) << base;
}

TEST(CliPlots, JobAndSweepPicturesFromTheServer) {
  testing::TempDir dir;
  ServerProcess server(dir, 2, "", "plots.db");
  ASSERT_GT(server.port(), 0) << "server did not start:\n" << server.log();
  const int port = server.port();
  const CliResult sub = run_cli(dir, port,
                                "submit -q --mu 0.2,0.5 --delta 0.5 --rotation off --seeds 2 --cycles 1 "
                                "--set width_rmax=8 --set height_rmax=28 --set piston_rmax=4 "
                                "--set strain_step=0.01 --set eps_max=0.05");
  ASSERT_EQ(sub.code, 0) << sub.out << sub.err;
  const std::string sweep = std::to_string(std::atoll(sub.out.c_str()));
  const CliResult watch = run_cli(dir, port, "watch " + sweep);
  ASSERT_EQ(watch.code, 0) << watch.out << watch.err << "\n" << server.log();

  // Job 1's packing at its final loading state (the default), with force chains.
  const std::string p = dir.file("packing");
  CliResult r = run_cli(dir, port, "plot packing --job 1 --forces --colour coordination --size 300x500 --out " + p);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find(p + ".png"), std::string::npos) << r.out;
  expect_image(p, 300, 500, 3, 7);  // grains, pistons, 1..5 force classes
  // The deposit's snapshot by state index; a state without one names those that have one.
  r = run_cli(dir, port, "plot packing --job 1 --state 0 --format png --out " + dir.file("deposit"));
  ASSERT_EQ(r.code, 0) << r.err;
  r = run_cli(dir, port, "plot packing --job 1 --state 3 --out " + dir.file("none"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("snapshots exist at 0 (start)"), std::string::npos) << r.err;

  const std::string loops = dir.file("loops");
  r = run_cli(dir, port, "plot loops --job 2 --size 400x300 --out " + loops);
  ASSERT_EQ(r.code, 0) << r.err;
  expect_image(loops, 400, 300, 1, 1);

  const std::string mu = dir.file("mu");
  r = run_cli(dir, port, "plot sweep-mu-m --sweep " + sweep + " --size 400x300 --out " + mu);
  ASSERT_EQ(r.code, 0) << r.err;
  expect_image(mu, 400, 300, 2, 2);  // simulation with error bars, theory
  const std::string z = dir.file("z");
  r = run_cli(dir, port, "plot sweep-coordination --sweep " + sweep + " --size 400x300 --out " + z);
  ASSERT_EQ(r.code, 0) << r.err;
  expect_image(z, 400, 300, 1, 1);

  // Usage errors exit 2 and send nothing.
  r = run_cli(dir, port, "plot packing --sweep " + sweep);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--job ID or --run FILE"), std::string::npos) << r.err;
  r = run_cli(dir, port, "plot pie --job 1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("'pie'"), std::string::npos) << r.err;
  r = run_cli(dir, port, "plot loops --job 1 --size 10x10");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--size"), std::string::npos) << r.err;
}

TEST(CliPlots, AStandaloneRunsRowsNeedNoServer) {
  testing::TempDir dir;
  const std::string scene = dir.file("scene.json"), rows = dir.file("rows.jsonl");
  {
    std::ofstream f(scene);
    f << testing::tiny_scene();
  }
  const std::string cmd = std::string(GRANLAB_WORKER_BIN) + " run " + scene + " --json > " + rows + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  // Port 1: nothing listens there, and nothing must be asked.
  const std::string mohr = dir.file("mohr");
  CliResult r = run_cli(dir, 1, "plot mohr --run " + rows + " --size 500x300 --out " + mohr);
  ASSERT_EQ(r.code, 0) << r.err;
  expect_image(mohr, 500, 300, 2, 2);  // one cycle: its circles and envelope
  const std::string pk = dir.file("pk");
  r = run_cli(dir, 1, "plot packing --run " + rows + " --size 300x600 --out " + pk);
  ASSERT_EQ(r.code, 0) << r.err;
  expect_image(pk, 300, 600, 2, 2);
  r = run_cli(dir, 1, "plot loops --run " + dir.file("missing.jsonl"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("missing.jsonl"), std::string::npos) << r.err;
}

// Standalone runs of two frictions, each file led by its scene row, make one
// sweep picture; a file without that row is refused naming the file.
TEST(CliPlots, StandaloneRunsMakeASweepPicture) {
  testing::TempDir dir;
  std::vector<std::string> rows;
  for (const char* mu : {"0.1", "0.5"}) {
    auto sc = nlohmann::json::parse(testing::tiny_scene());
    sc["mu"] = std::stod(mu);
    const std::string scene = dir.file(std::string("scene-") + mu + ".json");
    rows.push_back(dir.file(std::string("rows-") + mu + ".jsonl"));
    std::ofstream(scene) << sc.dump();
    const std::string cmd = std::string(GRANLAB_WORKER_BIN) + " run " + scene + " --json --no-snapshots > " +
                            rows.back() + " 2>/dev/null";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream in(rows.back());
    std::string first;
    std::getline(in, first);
    const auto row = nlohmann::json::parse(first);
    EXPECT_EQ(row.value("type", ""), "scene");
    EXPECT_EQ(row["scene"]["mu"].get<double>(), std::stod(mu));
    EXPECT_EQ(row.value("scene_hash", "").size(), 64u);
  }
  const std::string out = dir.file("mu-m");
  CliResult r = run_cli(dir, 1, "plot sweep-mu-m --run " + rows[0] + " --run " + rows[1] + " --size 500x300 --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  expect_image(out, 500, 300, 2, 2);

  const std::string bare = dir.file("bare.jsonl");
  {
    std::ifstream in(rows[0]);
    std::ofstream o(bare);
    std::string line;
    std::getline(in, line);  // drop the scene row
    while (std::getline(in, line)) o << line << "\n";
  }
  r = run_cli(dir, 1, "plot sweep-mu-m --run " + rows[0] + " --run " + bare);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("bare.jsonl: no scene row"), std::string::npos) << r.err;
  r = run_cli(dir, 1, "plot loops --run " + rows[0] + " --run " + rows[1]);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("one --run FILE"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace granlab::server
