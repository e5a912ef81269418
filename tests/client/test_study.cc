// The accuracy study's logic on synthetic inputs: grid generation, parsing
// worker output, deviations and spreads, tolerances, the per-axis choice,
// the Pareto front and the cost projection.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "client/args.h"
#include "client/pareto.h"
#include "client/study.h"
#include "client/study_grid.h"
#include "client/study_metrics.h"
#include "client/study_projection.h"
#include "dem/scene.h"

namespace granlab::cli {
namespace {

using nlohmann::json;

StudyGrid small_grid() {
  StudyGrid g;
  g.reference = {{"width_rmax", 8.0}, {"height_rmax", 28.0}, {"piston_rmax", 4.0}, {"dt_safety", 0.05}, {"seed", 7}};
  g.axes = {{"dt_safety", {{{"dt_safety", 0.05}}, {{"dt_safety", 0.1}}}},
            {"relax", {{{"relax_criterion", "kinetic_ratio"}, {"relax_tol", 1e-6}}}}};
  g.seeds = 3;
  g.boxes = {{10.0, 32.0}};
  return g;
}

TEST(StudyGrid, OneAtATimeStartsWithTheReferenceAndSkipsItsOwnValue) {
  const auto s = one_at_a_time(small_grid());
  ASSERT_EQ(s.size(), 3u);  // dt_safety=0.05 is the reference again
  EXPECT_EQ(s[0].axis, "reference");
  EXPECT_EQ(s[1].label, "dt_safety=0.1");
  EXPECT_EQ(s[1].scene["dt_safety"], 0.1);
  EXPECT_EQ(s[1].scene["width_rmax"], 8.0);  // everything else is the reference's
  EXPECT_EQ(s[2].label, "relax_criterion=kinetic_ratio relax_tol=1e-06");
  EXPECT_EQ(s[2].scene["dt_safety"], 0.05);
}

TEST(StudyGrid, EveryDefaultSettingChangesOnlyItsOverridesAndIsAValidScene) {
  const StudyGrid g = default_grid();
  const auto s = one_at_a_time(g);
  EXPECT_GT(s.size(), 15u);
  for (const StudySetting& x : s) {
    ASSERT_TRUE(Scene::from_json(x.scene).ok()) << x.label;
    for (const auto& [k, v] : x.scene.items()) {
      if (!x.overrides.contains(k)) {
        EXPECT_EQ(v, g.reference[k]) << x.label << " changed " << k;
      }
    }
  }
}

TEST(StudyGrid, BadValueNamesTheAxisAndTheField) {
  StudyGrid g = small_grid();
  g.axes.push_back({"dt", {{{"dt_safety", 0.9}}}});
  try {
    one_at_a_time(g);
    FAIL() << "expected UsageError";
  } catch (const UsageError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("axis 'dt'"), std::string::npos) << m;
    EXPECT_NE(m.find("dt_safety"), std::string::npos) << m;
  }
}

TEST(StudyGrid, AxisOptionAndGridFileRoundTrip) {
  const StudyAxis a = parse_axis_option("damping=cundall,viscous");
  ASSERT_EQ(a.values.size(), 2u);
  EXPECT_EQ(a.values[1], (json{{"damping", "viscous"}}));
  EXPECT_THROW(parse_axis_option("dt_safety"), UsageError);
  EXPECT_THROW(parse_axis_option("dt_safety=0.1,,0.2"), UsageError);

  const StudyGrid g = small_grid();
  const StudyGrid back = grid_from_json(grid_to_json(g), "test");
  EXPECT_EQ(grid_to_json(back), grid_to_json(g));
  // A bare axis value means {axis name: value}.
  const StudyGrid bare = grid_from_json(json::parse(R"({"axes": {"strain_step": [0.005]}})"), "t");
  EXPECT_EQ(bare.axes[0].values[0], (json{{"strain_step", 0.005}}));
  EXPECT_THROW(grid_from_json(json::parse(R"({"axis": {}})"), "t"), UsageError);
  EXPECT_THROW(grid_from_json(json::parse(R"({"boxes": [[1]]})"), "t"), UsageError);
}

TEST(StudyGrid, PhaseTwoRunsTheSeedsAndBoxesOfTheChosenScene) {
  const StudyGrid g = small_grid();
  const json chosen = with_overrides(g.reference, {{"dt_safety", 0.1}});
  const auto p = phase_two(g, chosen);
  ASSERT_EQ(p.size(), 4u);  // chosen, seeds 8 and 9, one box
  EXPECT_EQ(p[0].axis, "chosen");
  EXPECT_EQ(p[0].overrides, (json{{"dt_safety", 0.1}}));
  EXPECT_EQ(p[1].scene["seed"], 8);
  EXPECT_EQ(p[2].scene["seed"], 9);
  EXPECT_EQ(p[3].axis, "box");
  EXPECT_EQ(p[3].scene["width_rmax"], 10.0);
  EXPECT_EQ(p[3].scene["dt_safety"], 0.1);
}

TEST(StudyMetrics, ParsesTheLastCycleAndCountsStates) {
  const std::string text =
      R"({"type":"state","grains":40,"converged":true,"steps":10,"sigma_yy_mpa":100,"sigma_yy_top_mpa":101,"sigma_yy_bottom_mpa":99}
{"type":"state","grains":40,"converged":true,"steps":0,"sigma_yy_mpa":5,"sigma_yy_top_mpa":6,"sigma_yy_bottom_mpa":4}
{"type":"state","grains":40,"converged":false,"steps":20}
{"type":"cycle","cycle":1,"mu_m":0.5,"k_final_mpa":100,"alpha":0.5,"coordination":4,"porosity":0.2,"entropy":3}
{"type":"state","grains":40,"converged":true,"steps":30}
{"type":"cycle","cycle":2,"mu_m":0.6,"k_final_mpa":200,"alpha":0.4,"coordination":4.2,"porosity":0.19,"entropy":3.1}
{"type":"job","cycles":2,"steps":60,"wall_s":1.5,"states":3}
)";
  const RunMetrics m = metrics_from_jsonl(text);
  ASSERT_TRUE(m.ok) << m.error;
  EXPECT_EQ(m.states, 4);
  EXPECT_NEAR(m.max_imbalance, 0.02, 1e-12);  // the 5 MPa state is below the 10 MPa threshold
  EXPECT_EQ(m.unconverged, 1);
  EXPECT_EQ(m.steps, 60);
  EXPECT_EQ(m.cycles, 2);
  EXPECT_EQ(m.sample_grains, 40);
  EXPECT_DOUBLE_EQ(m.q[kMuM], 0.6);
  EXPECT_DOUBLE_EQ(m.q[kKFinal], 200);
  EXPECT_DOUBLE_EQ(m.q[kEntropy], 3.1);

  EXPECT_FALSE(metrics_from_jsonl(R"({"type":"state"})").ok);  // no job line: did not finish
  const RunMetrics nofit = metrics_from_jsonl(R"({"type":"cycle","cycle":1,"mu_m":null,"k_final_mpa":1}
{"type":"job","steps":1})");
  EXPECT_FALSE(nofit.ok);
  EXPECT_NE(nofit.error.find("Mohr"), std::string::npos) << nofit.error;
  EXPECT_FALSE(metrics_from_jsonl("not json\n").ok);
}

TEST(StudyMetrics, DeviationsSpreadsAndTolerances) {
  const Values ref{0.5, 100, 0.5, 4, 0.2, 3};
  const Values x{0.51, 97, 0.5, 4, 0.2, kNaN};
  const Values d = relative_deviation(x, ref);
  EXPECT_NEAR(d[kMuM], 0.02, 1e-12);
  EXPECT_NEAR(d[kKFinal], 0.03, 1e-12);
  EXPECT_EQ(d[kAlpha], 0.0);
  EXPECT_TRUE(std::isnan(d[kEntropy]));

  // Spread of {1, 2, 3}: std 1 over mean 2.
  const Values s = relative_spread({{1, 1, 1, 1, 1, 1}, {2, 2, 2, 2, 2, 2}, {3, 3, 3, 3, 3, 3}});
  EXPECT_NEAR(s[kZ], 0.5, 1e-12);
  EXPECT_TRUE(std::isnan(relative_spread({ref})[kMuM]));  // one seed has no spread

  Tolerances t = parse_tolerances("mu_m=0.025,k_final=0.05,entropy=inf");
  EXPECT_DOUBLE_EQ(t.tol[kMuM], 0.025);
  EXPECT_TRUE(within(d, t));  // entropy NaN is not judged
  t = parse_tolerances("k_final=0.02", t);
  EXPECT_FALSE(within(d, t));
  EXPECT_DOUBLE_EQ(parse_tolerances("imbalance=0.05").imbalance, 0.05);
  EXPECT_TRUE(balanced(0.01, t));
  EXPECT_FALSE(balanced(0.03, t));
  EXPECT_TRUE(balanced(kNaN, t));  // unknown (server rows) is not judged
  EXPECT_THROW(parse_tolerances("mu=0.02"), UsageError);
  EXPECT_THROW(parse_tolerances("mu_m=-1"), UsageError);
  EXPECT_THROW(parse_tolerances("mu_m"), UsageError);
  // Any judged quantity that is NaN fails.
  EXPECT_FALSE(within(d, Tolerances{}));
}

TEST(StudyChoice, CheapestWithinToleranceAndStaticPerAxis) {
  const StudyGrid g = small_grid();
  std::vector<StudySetting> s = {
      {"reference", "reference", g.reference, json::object()},
      {"dt", "a", g.reference, {{"dt_safety", 0.1}}},
      {"dt", "b", g.reference, {{"dt_safety", 0.2}}},
      {"dt", "c", g.reference, {{"dt_safety", 0.25}}},
      {"relax", "d", g.reference, {{"relax_tol", 1e-3}}},
      {"damp", "e", g.reference, {{"cundall_alpha", 0.3}}},
  };
  auto run = [](double cost, double mu, std::int64_t unconverged = 0) {
    RunMetrics m;
    m.ok = true;
    m.core_s = cost;
    m.unconverged = unconverged;
    m.q = {mu, 100, 0.5, 4, 0.2, 3};
    return m;
  };
  const std::vector<RunMetrics> m = {run(10, 0.5), run(5, 0.505), run(3, 0.6) /* out */,
                                     run(2, 0.5, 1) /* not static */, run(4, 0.5), run(20, 0.5) /* dearer */};
  std::vector<std::string> why;
  const json chosen = choose_overrides(s, m, Tolerances{}, &why);
  EXPECT_EQ(chosen, (json{{"dt_safety", 0.1}, {"relax_tol", 1e-3}}));
  ASSERT_EQ(why.size(), 3u);
  EXPECT_NE(why[2].find("reference's value"), std::string::npos) << why[2];
}

TEST(StudyChoice, TighterSettingsSetTheNoiseFloorAndAreNeverChosen) {
  const StudyGrid g = small_grid();
  std::vector<StudySetting> s = {{"reference", "reference", g.reference, json::object()},
                                 {"tighter", "t1", g.reference, {{"dt_safety", 0.01}}},
                                 {"tighter", "t2", g.reference, {{"relax_tol", 1e-7}}},
                                 {"dt", "a", g.reference, {{"dt_safety", 0.1}}}};
  auto run = [](double cost, double mu, double k) {
    RunMetrics m;
    m.ok = true;
    m.core_s = cost;
    m.q = {mu, k, 0.5, 4, 0.2, 3};
    return m;
  };
  // The tighter runs move mu_M by 4% and 1%, K by 0.5% and 1%; "a" moves mu_M by 3%.
  const std::vector<RunMetrics> m = {run(10, 0.5, 100), run(1, 0.52, 100.5), run(1, 0.495, 101), run(5, 0.515, 100)};
  const Values floor = numerical_floor(s, m);
  EXPECT_NEAR(floor[kMuM], 0.04, 1e-12);
  EXPECT_NEAR(floor[kKFinal], 0.01, 1e-12);
  EXPECT_EQ(floor[kZ], 0.0);
  const Tolerances eff = effective_tolerances(Tolerances{}, floor);
  EXPECT_NEAR(eff.tol[kMuM], 0.04, 1e-12);  // raised to the floor
  EXPECT_DOUBLE_EQ(eff.tol[kKFinal], 0.02);  // the stated tolerance is larger
  EXPECT_EQ(choose_overrides(s, m, Tolerances{}, nullptr), json::object()) << "3% > 2%, and tighter is never chosen";
  EXPECT_EQ(choose_overrides(s, m, eff, nullptr), (json{{"dt_safety", 0.1}}));
}

TEST(Pareto, FrontOfCostAndError) {
  const std::vector<CostError> p = {{1, 10}, {2, 5}, {3, 7} /* dominated by (2,5) */, {4, 1},
                                    {4, 1} /* a tie stays */, {NAN, 0}, {5, 1} /* dominated */};
  const auto on = pareto_front(p);
  EXPECT_EQ(on, (std::vector<bool>{true, true, false, true, true, false, false}));
  const auto idx = pareto_indices(p);
  ASSERT_EQ(idx.size(), 4u);
  EXPECT_EQ(idx[0], 0u);
  EXPECT_EQ(idx[1], 1u);
  EXPECT_TRUE(pareto_front({}).empty());
}

TEST(Projection, PowerLawFitAndProgrammeCost) {
  const PowerLaw f = fit_power_law({{100, 2 * std::pow(100.0, 1.5)}, {400, 2 * std::pow(400.0, 1.5)}, {0, 5}});
  EXPECT_EQ(f.points, 2);
  EXPECT_NEAR(f.exponent, 1.5, 1e-9);
  EXPECT_NEAR(f.prefactor, 2, 1e-9);
  const PowerLaw one = fit_power_law({{100, 50}});
  EXPECT_EQ(one.exponent, 1.0);  // one box cannot give an exponent: linear assumed
  EXPECT_NEAR(one.at(200), 100, 1e-9);

  Programme p;
  p.grains = 1000;
  p.sample_fraction = 1;
  p.cycles = 2;
  p.mu_values = 3;
  p.deltas = {0.5, 0.75};
  p.betas = {0, 0.5};
  p.seeds = 2;
  p.clump_cost_factor = 3;
  p.cores = 4;
  const Projection r = project(p, PowerLaw{1.0, 1.0, 2}, 0.5);  // 1 core-s per grain per cycle
  EXPECT_DOUBLE_EQ(r.core_s_per_cycle, 1000);
  EXPECT_DOUBLE_EQ(r.jobs, 24);
  // Factors per (delta, beta): delta 0.5 -> 1, 0.75 -> 2; beta 0 -> 1, 0.5 -> 3.
  // Sum 1 + 3 + 2 + 6 = 12; per job 2 cycles x 1000 s; x 3 mu x 2 seeds.
  EXPECT_NEAR(r.core_hours, 2000.0 * 12 * 6 / 3600, 1e-9);
  EXPECT_NEAR(r.longest_job_hours, 2000.0 * 6 / 3600, 1e-9);
  EXPECT_NEAR(r.wall_hours, std::max(r.core_hours / 4, r.longest_job_hours), 1e-12);
}

TEST(StudyReport, VerdictNamesTheQuantitiesOutOfTolerance) {
  EXPECT_EQ(verdict_of({0.01, 0.01, 0.05, 0.001, 0.001, 0.001}, Tolerances{}), "within");
  EXPECT_EQ(verdict_of({0.03, 0.01, 0.2, 0.001, 0.001, 0.001}, Tolerances{}), "OUT: μ_M, α");
  EXPECT_EQ(verdict_of({0.01, 0.01, 0.05, 0.001, 0.001, 0.001}, Tolerances{}, 0.05), "OUT: imbalance");
  StudyRow r;
  r.axis = "dt_safety";
  r.label = "dt_safety=0.1";
  r.m.ok = true;
  r.m.steps = 1234;
  r.m.states = 10;
  r.core_s = 2.5;
  r.dev = {0.01, 0.02, 0.03, 0.04, 0.05, 0.06};
  r.verdict = "within";
  const TextTable csv = study_table({r}, false);
  const TextTable text = study_table({r}, true);
  EXPECT_EQ(csv.columns.size(), csv.rows[0].size());
  EXPECT_EQ(text.columns.size(), text.rows[0].size());
  EXPECT_EQ(csv.rows[0][7], "0.01");  // dev_mu_m as a fraction with every digit
  EXPECT_EQ(text.rows[0][7], "1");    // Δμ_M in %
}

}  // namespace
}  // namespace granlab::cli
