// `granlab plot` pictures, each drawn at small size from the rows
// of real runs of the DEM core (a tiny scene, in process) and checked as an
// image: a PNG of the asked size and an SVG with the expected series.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "client/plot_job.h"
#include "client/plot_kinds.h"
#include "client/plot_sweep.h"
#include "dem/math_constants.h"
#include "dem/protocol.h"
#include "dem/records_json.h"
#include "dem/sliding_theory.h"
#include "dem/snapshot_json.h"
#include "tests/client/image_check.h"

namespace granlab::plot {
namespace {

using nlohmann::json;

std::string tiny_scene(double mu, int seed, int cycles) {
  json j = json::parse(R"({"width_rmax": 10, "height_rmax": 30, "polydispersity": 0.5, "rotation": false,
                          "strain_step": 0.01, "eps_max": 0.05, "relax_max_steps": 40000})");
  j["mu"] = mu;
  j["seed"] = seed;
  j["cycles"] = cycles;
  return j.dump();
}

// Files every record as the JSON row the worker would print or stream.
struct ToRows : ProtocolObserver {
  JobRows rows;
  void add(const json& j) { EXPECT_TRUE(add_row(rows, json::parse(j.dump()), "test").ok()); }
  void on_state(const StateRecord& r) override { add(to_json(r)); }
  void on_cycle(const CycleRecord& c) override { add(to_json(c)); }
  void on_job(const JobRecord& j) override { add(to_json(j)); }
  void on_snapshot(const SnapshotRecord& s) override { add(to_json(s)); }
};

JobRows run(const std::string& scene_json) {
  auto sc = Scene::from_json(json::parse(scene_json));
  EXPECT_TRUE(sc.ok()) << sc.status().ToString();
  auto p = Protocol::create(*sc);
  EXPECT_TRUE(p.ok()) << p.status().ToString();
  ToRows obs;
  EXPECT_TRUE(p->run(obs).ok());
  sort_rows(obs.rows);
  return obs.rows;
}

const JobRows& three_cycles() {
  static const JobRows rows = run(tiny_scene(0.3, 2, 3));
  return rows;
}

struct Out {
  std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("granlab-plots-" + std::to_string(getpid()));
  ~Out() { std::filesystem::remove_all(dir); }
  std::string base(const std::string& name) const { return (dir / name).string(); }
};

void expect_image(const std::string& base, int w, int h, int series) {
  const auto size = png_size(base + ".png");
  ASSERT_TRUE(size.has_value()) << base << ".png is not a PNG";
  EXPECT_EQ(size->first, w) << base;
  EXPECT_EQ(size->second, h) << base;
  EXPECT_EQ(svg_series_count(base + ".svg"), series) << base;
}

PlotRequest small(const std::string& kind) {
  PlotRequest r;
  r.kind = kind;
  r.size = std::make_pair(400, 300);
  return r;
}

TEST(Plots, EveryJobPictureIsAnImageWithItsSeries) {
  const JobRows& rows = three_cycles();
  ASSERT_EQ(rows.cycles.size(), 3u);
  const json* lc = summary_cycle(rows);
  ASSERT_NE(lc, nullptr);
  ASSERT_TRUE(std::isfinite(num(*lc, "alpha"))) << "the tiny run's K fit failed: no fit curve to draw";
  Out out;
  // kind, series expected: loops and entropy one per cycle; bulk one per
  // cycle plus the fit; Mohr circles and envelopes of cycles 1, 2 and 3;
  // angles and rose one per default state (deposit, final loading of 1, 3);
  // anisotropy a_c, a_n, a_t, a_l and the two q/p.
  const std::vector<std::pair<std::string, int>> kinds = {
      {"loops", 3}, {"bulk", 4}, {"mohr", 6}, {"angles", 3}, {"rose", 3}, {"entropy", 3}, {"anisotropy", 6}};
  for (const auto& [kind, n] : kinds) {
    auto files = render_job_plot(small(kind), rows, out.base(kind));
    ASSERT_TRUE(files.ok()) << kind << ": " << files.status().ToString();
    EXPECT_EQ(files->size(), 3u);  // .gp, .png, .svg
    expect_image(out.base(kind), 400, 300, n);
  }
}

// The anisotropy picture draws the rows' own numbers, and says why it
// cannot when the rows predate the measures.
TEST(Plots, TheAnisotropyPictureDrawsTheRowsNumbersOrSaysWhyNot) {
  const JobRows& rows = three_cycles();
  auto f = anisotropy_figure(rows);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->series.size(), 6u);
  ASSERT_EQ(f->series[1].rows.size(), rows.states.size());
  for (std::size_t i = 0; i < rows.states.size(); ++i) {
    EXPECT_EQ(f->series[1].rows[i][0], num(rows.states[i], "index"));
    EXPECT_TRUE(f->series[1].rows[i][1] == num(rows.states[i], "a_n") ||
                (std::isnan(f->series[1].rows[i][1]) && std::isnan(num(rows.states[i], "a_n"))));
  }
  JobRows old = rows;
  for (json& st : old.states) st.erase("a_n");
  auto refused = anisotropy_figure(old);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("older than them"), std::string::npos) << refused.status().message();
}

TEST(Plots, PackingShowsGrainsPistonsAndForceChains) {
  const JobRows& rows = three_cycles();
  ASSERT_EQ(rows.snapshots.size(), 7u);  // start, then final_load and end of each cycle
  Out out;
  PlotRequest r = small("packing");
  r.size.reset();  // the default size follows the box's aspect
  auto files = render_job_plot(r, rows, out.base("packing"));
  ASSERT_TRUE(files.ok()) << files.status().ToString();
  const auto size = png_size(out.base("packing") + ".png");
  ASSERT_TRUE(size.has_value());
  EXPECT_EQ(size->first, 560);
  EXPECT_GT(size->second, size->first) << "a box 30 Rmax high and 10 wide makes a tall picture";
  EXPECT_EQ(svg_series_count(out.base("packing") + ".svg"), 2);  // sample grains, pistons

  // The default is the last cycle's final loading state.
  auto pick = pick_snapshot(rows.snapshots, std::nullopt);
  ASSERT_TRUE(pick.ok());
  EXPECT_EQ((*pick)->label, "final_load");
  EXPECT_EQ((*pick)->cycle, 3);

  r = small("packing");
  r.packing.forces = true;
  r.packing.colour = PackingColour::kCoordination;
  auto fig = packing_figure(**pick, r.packing);
  ASSERT_TRUE(fig.ok());
  const int classes = static_cast<int>(fig->series.size()) - 2;
  EXPECT_GE(classes, 1);
  EXPECT_LE(classes, r.packing.force_classes);
  ASSERT_TRUE(render_job_plot(r, rows, out.base("forces")).ok());
  expect_image(out.base("forces"), 400, 300, 2 + classes);

  // Every contact carrying force (above 1 Pa R_max^2) is drawn once, or
  // twice near the periodic edges.
  std::size_t loaded = 0, drawn = 0;
  for (double f : (*pick)->fn) loaded += f >= (*pick)->r_max * (*pick)->r_max;
  EXPECT_GT(loaded, (*pick)->fn.size() / 2);
  for (std::size_t k = 2; k < fig->series.size(); ++k) drawn += fig->series[k].rows.size();
  EXPECT_GE(drawn, loaded);
  EXPECT_LE(drawn, 2 * loaded);

  // The deposit's contacts only touch: no chains, and the title says so.
  auto deposit = packing_figure(rows.snapshots.front(), r.packing);
  ASSERT_TRUE(deposit.ok());
  EXPECT_EQ(deposit->series.size(), 2u);
  EXPECT_NE(deposit->title.find("none carry force"), std::string::npos) << deposit->title;

  r.state = 12345;
  auto bad = render_job_plot(r, rows, out.base("bad"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("--state 12345"), std::string::npos) << bad.status().message();
}

TEST(Plots, ChosenStatesAndBadStatesForTheAngles) {
  const JobRows& rows = three_cycles();
  Out out;
  PlotRequest r = small("angles");
  r.states = {0, 4};
  ASSERT_TRUE(render_job_plot(r, rows, out.base("two")).ok());
  expect_image(out.base("two"), 400, 300, 2);
  r.states = {0, 9999};
  auto bad = render_job_plot(r, rows, out.base("bad"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("9999"), std::string::npos);
}

TEST(Plots, LoopsCloseOnThePreviousCyclesLastState) {
  auto fig = loops_figure(three_cycles());
  ASSERT_TRUE(fig.ok());
  ASSERT_EQ(fig->series.size(), 3u);
  for (std::size_t c = 1; c < 3; ++c) {
    EXPECT_EQ(fig->series[c].rows.front(), fig->series[c - 1].rows.back()) << "cycle " << c + 1;
  }
  EXPECT_NE(cycle_colour(1, 3), cycle_colour(3, 3));
}

// Sweep pictures from four real jobs: two mu, two seeds.
const std::vector<SweepJob>& sweep() {
  static const std::vector<SweepJob> jobs = [] {
    std::vector<SweepJob> out;
    for (double mu : {0.2, 0.6})
      for (int seed : {1, 2}) {
        const std::string sc = tiny_scene(mu, seed, 1);
        // The server hands out canonical scenes (every key).
        auto canonical = Scene::from_json(json::parse(sc));
        EXPECT_TRUE(canonical.ok());
        auto j = sweep_job(json::parse(canonical->canonical()), run(sc));
        EXPECT_TRUE(j.ok()) << j.status().ToString();
        if (j.ok()) out.push_back(*j);
      }
    return out;
  }();
  return jobs;
}

TEST(Plots, SweepPicturesHaveErrorBarsAndTheTheory) {
  const auto& jobs = sweep();
  ASSERT_EQ(jobs.size(), 4u);
  Out out;
  const std::vector<std::pair<std::string, int>> kinds = {{"sweep-mu-m", 2},        {"sweep-bulk", 1},
                                                          {"sweep-coordination", 1}, {"sweep-porosity", 1},
                                                          {"sweep-mu-m-delta", 2},   {"sweep-mu-m-angularity", 1}};
  for (const auto& [kind, n] : kinds) {
    auto files = render_sweep_plot(small(kind), jobs, out.base(kind));
    ASSERT_TRUE(files.ok()) << kind << ": " << files.status().ToString();
    expect_image(out.base(kind), 400, 300, n);
  }
  // Against delta, mu names the series: one per mu, one point each.
  auto fig = sweep_figure(jobs, SweepPlot{SweepQuantity::kMuM, SweepAxis::kDelta, false, false});
  ASSERT_TRUE(fig.ok());
  ASSERT_EQ(fig->series.size(), 2u);
  EXPECT_NE(fig->series[0].title.find("0.2"), std::string::npos) << fig->series[0].title;
  // Mean and standard deviation over the two seeds.
  fig = sweep_figure(jobs, SweepPlot{});
  ASSERT_TRUE(fig.ok());
  const auto& pts = fig->series[0].rows;
  ASSERT_EQ(pts.size(), 2u);
  const double m = 0.5 * (jobs[0].mu_m + jobs[1].mu_m);
  EXPECT_NEAR(pts[0][1], m, 1e-12);
  EXPECT_NEAR(pts[0][2], std::fabs(jobs[0].mu_m - jobs[1].mu_m) / std::sqrt(2.0), 1e-12);
  EXPECT_EQ(render_job_plot(small("sweep-mu-m"), three_cycles(), out.base("x")).status().code(),
            StatusCode::kInvalidArgument);
}

// a_c, a_n, a_t and the estimate of q/p from the jobs' summary cycle rows,
// mean and std over seeds; rows without them (older workers) are refused.
TEST(Plots, TheSweepAnisotropyPictureAveragesTheCycleRowsOverSeeds) {
  const auto& jobs = sweep();
  Out out;
  auto files = render_sweep_plot(small("sweep-anisotropy"), jobs, out.base("aniso"));
  ASSERT_TRUE(files.ok()) << files.status().ToString();
  expect_image(out.base("aniso"), 400, 300, 4);
  SweepPlot p;
  p.anisotropies = true;
  auto fig = sweep_figure(jobs, p);
  ASSERT_TRUE(fig.ok());
  ASSERT_EQ(fig->series.size(), 4u);
  EXPECT_EQ(fig->series[1].title.rfind("a_n", 0), 0u) << fig->series[1].title;
  ASSERT_TRUE(std::isfinite(jobs[0].a_n) && std::isfinite(jobs[1].a_n));
  ASSERT_EQ(fig->series[1].rows.size(), 2u);
  EXPECT_NEAR(fig->series[1].rows[0][1], 0.5 * (jobs[0].a_n + jobs[1].a_n), 1e-12);
  EXPECT_NEAR(fig->series[1].rows[0][2], std::fabs(jobs[0].a_n - jobs[1].a_n) / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(fig->series[3].rows[1][1], 0.5 * (jobs[2].q_over_p_sff + jobs[3].q_over_p_sff), 1e-12);
  std::vector<SweepJob> old = jobs;
  for (auto& j : old) j.a_c = j.a_n = j.a_t = j.q_over_p_sff = NAN;
  auto refused = sweep_figure(old, p);
  EXPECT_EQ(refused.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find("older workers"), std::string::npos);
}

TEST(Plots, FittedPhiMinOfOneJobIsItsOwnRoot) {
  const SweepJob& j = sweep().at(0);
  const double phi = fit_phi_min({j});
  ASSERT_TRUE(std::isfinite(phi));
  auto root = solve_phi_min(j.mu, j.angle_probs, j.mu_m);
  ASSERT_TRUE(root.ok());
  ASSERT_TRUE(root->found) << root->reason;
  auto at_fit = sliding_theory(j.mu, j.angle_probs, phi);
  ASSERT_TRUE(at_fit.ok());
  EXPECT_NEAR(*at_fit, j.mu_m, 1e-6);
}

TEST(Plots, RunFileErrorsNameTheLine) {
  Out out;
  std::filesystem::create_directories(out.dir);
  const auto path = out.dir / "rows.jsonl";
  {
    std::ofstream f(path);
    f << to_json(StateRecord{}).dump() << "\n{\"type\":\"picture\"}\n";
  }
  auto r = read_run_file(path.string());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("rows.jsonl:2"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("'picture'"), std::string::npos) << r.status().message();
}

}  // namespace
}  // namespace granlab::plot
