// Numerically hard cases of geometry (docs/physics.md, Numerically hard
// cases): grains on the periodic seam, boxes too narrow, coincident centres
// and the absolute scale; the checks of test_hard_cases.cc (hard_cases.h).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "hard_cases.h"

namespace granlab {
namespace {

using namespace hard_cases;

// --- the periodic seam ---------------------------------------------------------

// A deposited packing, shifted along x so that one sample grain sits exactly
// on x = 0 (variant "on x = 0"), or on x = nextafter(W, 0), just below W
// (the same place up to one ulp, variant "just below W"), compared with the
// unshifted packing and with a generic shift (0.37 W, nothing special on
// the seam). A shift is a symmetry, so seam grains must find their
// neighbours across the boundary and the runs must agree as closely as the
// generic shift does:
// - short run (one strain step, 2000 steps): the layouts differ by the
//   rounding of the shift (~1e-16 relative); the deposit's exactly touching
//   contacts (which open or close on rounding) amplify that, and the generic
//   shift ends ~5e-8 relative apart in piston force and ~4e-8 R_av in
//   positions. Tolerances 1e-5 and 1e-6 R_av (20x margin and more), and the
//   same contact count;
// - a relaxed compression to eps = 0.01: slip events amplify rounding
//   further (generic shift: ~1e-4 on stresses, 2e-5 on porosity), so 2e-3
//   on sigma_yy and lw_xx, 1e-4 on porosity and 4 contacts out of ~400.
// A missed neighbour across the seam lets two grains interpenetrate
// freely: one contact of ~20 carrying a column is a 5% force error.
// The sample grain nearest the middle of the sample.
std::size_t middle_sample_grain(const Layout& ref) {
  double ylo = INFINITY, yhi = -INFINITY;
  for (const auto& g : ref.grains) {
    ylo = std::min(ylo, g.y);
    yhi = std::max(yhi, g.y);
  }
  std::size_t k = 0;
  for (std::size_t q = 0; q < ref.grains.size(); ++q)
    if (ref.grains[q].group == 0 &&
        std::fabs(ref.grains[q].y - 0.5 * (ylo + yhi)) < std::fabs(ref.grains[k].y - 0.5 * (ylo + yhi)))
      k = q;
  return k;
}

Layout shifted(const Layout& ref, double c) {
  const double W = ref.width;
  Layout l = ref;
  for (auto& g : l.grains) {
    g.x -= c;
    if (g.x < 0) g.x += W;
    if (g.x >= W) g.x -= W;
  }
  return l;
}

// The reference layout and its three shifted copies.
struct SeamVariants {
  double shifts[4];
  const Layout* layouts[4];
  const char* names[4] = {"reference", "generic shift", "on x = 0", "just below W"};
};

// One strain step and 2000 steps of each variant.
void expect_short_runs_agree(const Scene& s, const SeamVariants& sv) {
  const double W = sv.layouts[0]->width;
  std::vector<std::vector<double>> xs(4), ys(4);
  std::vector<double> force(4);
  std::vector<std::int64_t> contacts(4);
  for (int v = 0; v < 4; ++v) {
    auto sys = System::from_layout(s, *sv.layouts[v]);
    ASSERT_TRUE(sys.ok()) << sys.status().ToString();
    sys->strain_y(0.0025, strain_centre(*sys));
    ASSERT_TRUE(sys->run(2000).ok());
    const State& st = sys->state();
    xs[v].assign(st.p.size(), 0);
    ys[v].assign(st.p.size(), 0);
    for (std::size_t i = 0; i < st.p.size(); ++i) {
      double x = std::fmod(st.p.x[i] + sv.shifts[v] + 2 * W, W);  // back to the reference frame
      xs[v][static_cast<std::size_t>(st.p.id[i])] = x;
      ys[v][static_cast<std::size_t>(st.p.id[i])] = st.p.y[i];
    }
    force[v] = sys->piston_force(1);
    contacts[v] = sys->contacts();
  }
  EXPECT_GT(force[0], 0.0);
  for (int v = 1; v < 4; ++v) {
    EXPECT_EQ(contacts[v], contacts[0]) << sv.names[v];
    EXPECT_NEAR(force[v], force[0], 1e-5 * force[0]) << sv.names[v];
    double worst = 0;
    for (std::size_t i = 0; i < xs[0].size(); ++i) {
      double dx = std::fabs(xs[v][i] - xs[0][i]);
      dx = std::min(dx, W - dx);
      worst = std::max({worst, dx, std::fabs(ys[v][i] - ys[0][i])});
    }
    EXPECT_LT(worst, 1e-6 * s.r_av) << sv.names[v];
  }
}

// A relaxed compression of each variant to eps = 0.01.
void expect_compressions_agree(const Scene& s, const SeamVariants& sv) {
  const double W = sv.layouts[0]->width;
  std::vector<Compressed> runs;
  for (int v = 0; v < 4; ++v) {
    auto sys = System::from_layout(s, *sv.layouts[v]);
    ASSERT_TRUE(sys.ok());
    runs.push_back(compress(*sys, 0.01, 0.0025, 1e-6, 100000));
    ASSERT_TRUE(runs.back().ok);
    EXPECT_TRUE(finite_state(*sys));
    for (double x : sys->state().p.x) {  // wrapped at rebuilds; never far out
      EXPECT_GE(x, -0.5 * W);
      EXPECT_LE(x, 1.5 * W);
    }
  }
  for (int v = 1; v < 4; ++v)
    for (std::size_t q = 0; q < runs[0].states.size(); ++q) {
      const StateMeasure &p = runs[0].states[q], &m = runs[v].states[q];
      EXPECT_GT(p.sigma_yy, 1e6);
      EXPECT_NEAR(m.sigma_yy, p.sigma_yy, 2e-3 * p.sigma_yy) << sv.names[v] << ", state " << q;
      EXPECT_NEAR(m.lw_xx, p.lw_xx, 2e-3 * p.lw_xx) << sv.names[v] << ", state " << q;
      EXPECT_NEAR(static_cast<double>(m.contacts), static_cast<double>(p.contacts), 4.0)
          << sv.names[v] << ", state " << q;
      EXPECT_NEAR(m.porosity, p.porosity, 1e-4) << sv.names[v] << ", state " << q;
    }
}

TEST(HardCasePeriodic, GrainsExactlyOnTheBoundary) {
  Scene s = small_scene(0.5, 0.5, true);
  // The old default step (0.05 of t_c), set explicitly: this test was written
  // for it, and at the new default 0.2 the shifted copies drift apart by
  // more than its 1e-6 R in 2000 steps (not loosened: kept as written).
  s.dt_safety = 0.05;
  const Layout ref = layout_of(build_or_die(s));
  const double W = ref.width;
  const std::size_t k = middle_sample_grain(ref);
  ASSERT_EQ(ref.grains[k].group, 0);
  const double xk = ref.grains[k].x;
  const Layout generic = shifted(ref, 0.37 * W), on_zero = shifted(ref, xk);
  ASSERT_EQ(on_zero.grains[k].x, 0.0);
  Layout below_w = on_zero;
  below_w.grains[k].x = std::nextafter(W, 0.0);
  const SeamVariants sv{{0.0, 0.37 * W, xk, xk}, {&ref, &generic, &on_zero, &below_w}};
  ASSERT_NO_FATAL_FAILURE(expect_short_runs_agree(s, sv));
  expect_compressions_agree(s, sv);
}

// --- narrow boxes ---------------------------------------------------------------

TEST(HardCaseNarrowBox, SceneValidationNamesTheWidth) {
  Scene s = small_scene(0.5, 0.5, true);
  s.width_rmax = 3.9;
  const Status st = s.validate();
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("width_rmax"), std::string::npos) << st.message();
  auto b = System::build(s);
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("width_rmax"), std::string::npos) << b.status().message();
  // The same through JSON.
  auto p = Scene::parse(R"({"width_rmax": 3.99})");
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("width_rmax"), std::string::npos) << p.status().message();
  // Exactly 4 Rmax is the limit and is allowed.
  s.width_rmax = 4.0;
  EXPECT_TRUE(s.validate().ok()) << s.validate().ToString();
  // Clumps reach further than Rmax: 4 circumscribed radii are needed.
  s.angularity = 0.9;
  s.width_rmax = 5.0;
  const Status sc = s.validate();
  ASSERT_FALSE(sc.ok());
  EXPECT_NE(sc.message().find("width_rmax"), std::string::npos) << sc.message();
}

TEST(HardCaseNarrowBox, LayoutNarrowerThanFourRmaxIsRejected) {
  Scene s = small_scene(0.0, 0.5, true);
  const double r = 1e-3;
  auto layout = [r](double w) {
    Layout l;
    l.width = w;
    l.grains = {GrainSpec{.x = 0.0, .y = 0.01, .r = r}, GrainSpec{.x = 0.5 * w, .y = 0.01, .r = 0.5 * r}};
    return l;
  };
  auto bad = System::from_layout(s, layout(std::nextafter(4 * r, 0.0)));
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("narrower than 4 Rmax"), std::string::npos) << bad.status().message();
  EXPECT_TRUE(System::from_layout(s, layout(4 * r)).ok());
  // Clumps: the reach is the circumscribed radius R (1 + 2 beta / sqrt 3).
  s.angularity = 0.9;
  s.width_rmax = 20;
  auto clump_bad = System::from_layout(s, layout(6 * r));
  ASSERT_FALSE(clump_bad.ok());
  EXPECT_NE(clump_bad.status().message().find("narrower than 4 Rmax"), std::string::npos);
  EXPECT_TRUE(System::from_layout(s, layout(4 * r * (1 + 1.8 / std::sqrt(3.0)) * (1 + 1e-12))).ok());
}

// --- coincident centres ----------------------------------------------------------

// A grain placed exactly on another's centre inside a compressed packing:
// the run stops with an error naming the cause at the first step, and
// nothing in the state or the measurement is NaN.
TEST(HardCaseCoincident, InsideAPackingIsAClearErrorNeverNaN) {
  Scene s = small_scene(0.5, 0.5, true);
  Layout l = layout_of(build_or_die(s));
  // Duplicate a sample grain (group 0) in the middle of the packing.
  std::size_t k = 0;
  double best = INFINITY, ymid = 0;
  for (const auto& g : l.grains) ymid += g.y / static_cast<double>(l.grains.size());
  for (std::size_t q = 0; q < l.grains.size(); ++q)
    if (l.grains[q].group == 0 && std::fabs(l.grains[q].y - ymid) < best) {
      best = std::fabs(l.grains[q].y - ymid);
      k = q;
    }
  GrainSpec twin = l.grains[k];
  twin.r *= 0.8;
  l.grains.push_back(twin);
  auto made = System::from_layout(s, l);
  if (!made.ok()) {  // rejecting the layout outright is also a clear error
    EXPECT_NE(made.status().message().find("coincident"), std::string::npos) << made.status().message();
    return;
  }
  System sys = std::move(made).value();
  EXPECT_TRUE(finite_state(sys)) << "composing the system produced NaN";
  const Status st = sys.run(100);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.code(), StatusCode::kNumericalFailure);
  EXPECT_NE(st.message().find("coincident"), std::string::npos) << st.message();
  EXPECT_EQ(sys.state().steps, 1) << "the error must come at the first step";
  EXPECT_TRUE(finite_state(sys));
  MeasureParams mp;
  mp.h0 = sample_height(sys);
  auto m = measure(sys, mp);
  if (m.ok()) EXPECT_TRUE(finite_measure(*m));
  else EXPECT_FALSE(m.status().message().empty());
  // With a piston grain too.
  Layout lp = layout_of(build_or_die(s));
  for (const auto& g : lp.grains)
    if (g.group == 1) {
      GrainSpec t = g;
      t.group = 0;
      t.r *= 0.5;
      lp.grains.push_back(t);
      break;
    }
  auto mp2 = System::from_layout(s, lp);
  if (mp2.ok()) {
    const Status st2 = mp2->run(100);
    ASSERT_FALSE(st2.ok());
    EXPECT_NE(st2.message().find("coincident"), std::string::npos) << st2.message();
    EXPECT_TRUE(finite_state(*mp2));
  }
}

// --- scale invariance ------------------------------------------------------------

struct ScaleRun {
  double rav = 0;
  std::size_t n = 0;
  std::vector<double> x, y, r;  // / R_av, by id
  double dt = 0;                // / R_av
  std::vector<StateMeasure> states;
};
ScaleRun run_at_scale(Scene s, double rav) {
  s.r_av = rav;
  ScaleRun out;
  out.rav = rav;
  System sys = build_or_die(s);
  const State& st = sys.state();
  out.n = st.p.size();
  out.x.assign(out.n, 0);
  out.y.assign(out.n, 0);
  out.r.assign(out.n, 0);
  for (std::size_t i = 0; i < out.n; ++i) {
    const auto id = static_cast<std::size_t>(st.p.id[i]);
    out.x[id] = st.p.x[i] / rav;
    out.y[id] = st.p.y[i] / rav;
    out.r[id] = st.p.r[i] / rav;
  }
  out.dt = sys.dt() / rav;
  Compressed c = compress(sys, 0.02, 0.005, 1e-5, 100000);
  EXPECT_TRUE(c.ok);
  out.states = c.states;
  return out;
}

// R_av = 1 um and 10 cm (docs/physics.md, Numerically hard cases). Every
// length scales with R, times with R (t_c ~ R sqrt(rho/k_n)), forces with R^2
// (k_n sqrt(R) xi^1.5) and the thickness t = 2 R_av with R, so stresses at
// equal strain are scale free; so are porosity, Z and the entropy. The only
// scale-dependent term is the study's gamma
// (F_gamma/F_elastic ~ gamma xidot / (k_n xi) ~ 1/R), a relative 1e-8 at
// 1 um, negligible. The two runs differ by rounding (1e5 is not a power of
// two, ~1e-16 relative), which the deposition keeps (1e-12 on positions/R)
// and slip events in the relaxation amplify: 1% on
// stresses, 1e-4 on porosity, 4/N on Z (two contacts), 0.01 nats.
TEST(HardCaseScale, MicronAndDecimetreGrainsGiveTheSameDimensionlessResults) {
  Scene s = small_scene(0.5, 0.5, true);
  const ScaleRun a = run_at_scale(s, 1e-6), b = run_at_scale(s, 0.1);
  ASSERT_EQ(a.n, b.n);
  for (std::size_t i = 0; i < a.n; ++i) {
    ASSERT_NEAR(a.x[i], b.x[i], 1e-12 * 200) << "grain " << i;
    ASSERT_NEAR(a.y[i], b.y[i], 1e-12 * 200) << "grain " << i;
    ASSERT_NEAR(a.r[i], b.r[i], 1e-12) << "grain " << i;
  }
  EXPECT_NEAR(a.dt, b.dt, 1e-12 * a.dt);
  ASSERT_EQ(a.states.size(), b.states.size());
  const double n_sample = static_cast<double>(a.states[0].n_grains);
  for (std::size_t k = 0; k < a.states.size(); ++k) {
    const StateMeasure &p = a.states[k], &q = b.states[k];
    EXPECT_NEAR(p.eps_yy, q.eps_yy, 1e-12);
    EXPECT_NEAR(p.sigma_yy, q.sigma_yy, 0.01 * p.sigma_yy) << "state " << k;
    EXPECT_NEAR(p.sigma_xx_line, q.sigma_xx_line, 0.01 * p.sigma_xx_line) << "state " << k;
    EXPECT_NEAR(p.lw_xx, q.lw_xx, 0.01 * p.lw_xx) << "state " << k;
    EXPECT_NEAR(p.porosity, q.porosity, 1e-4) << "state " << k;
    EXPECT_NEAR(p.coordination, q.coordination, 4.0 / n_sample) << "state " << k;
    EXPECT_NEAR(p.entropy, q.entropy, 0.01) << "state " << k;
    EXPECT_NEAR(p.overlap_mean, q.overlap_mean, 0.01 * p.overlap_mean) << "state " << k;
    // Not trivially equal: the stress is a real, large number.
    EXPECT_GT(p.sigma_yy, 1e6);
  }
}

// With a scale ratio that is a power of 4 (2^-20 m ~ 1 um and 2^-4 m ~ 6 cm)
// and gamma = 0, every operation scales exactly in binary floating point
// (products and quotients by powers of two, square roots of lengths times
// 4^k), so the dimensionless results must be bit-for-bit identical: any
// absolute length, time or energy constant hidden in the code would show.
TEST(HardCaseScale, PowerOfFourScaleIsBitExact) {
  Scene s = small_scene(0.5, 0.5, true);
  s.gamma_n = s.gamma_s = 0.0;
  const ScaleRun a = run_at_scale(s, 0x1.0p-20), b = run_at_scale(s, 0x1.0p-4);
  ASSERT_EQ(a.n, b.n);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.r, b.r);
  EXPECT_EQ(a.dt, b.dt);
  ASSERT_EQ(a.states.size(), b.states.size());
  for (std::size_t k = 0; k < a.states.size(); ++k) {
    const StateMeasure &p = a.states[k], &q = b.states[k];
    EXPECT_EQ(p.sigma_yy, q.sigma_yy) << "state " << k;
    EXPECT_EQ(p.lw_xx, q.lw_xx) << "state " << k;
    EXPECT_EQ(p.porosity, q.porosity) << "state " << k;
    EXPECT_EQ(p.coordination, q.coordination) << "state " << k;
    EXPECT_EQ(p.entropy, q.entropy) << "state " << k;
    EXPECT_EQ(p.kinetic / p.elastic, q.kinetic / q.elastic) << "state " << k;
  }
}

}  // namespace
}  // namespace granlab
