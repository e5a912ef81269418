// FIRE relaxation (dem/fire.cc) for frictional grains. The references are
// not FIRE: damped dynamics for the frictionless minimum, the production
// pair loop stepped in many small uniform steps along FIRE's own path for
// the spring, the Coulomb limit for sliding, and an uninterrupted run for a
// checkpoint.
#include <cmath>
#include <vector>

#include "dem/contact_kernel.h"
#include "dem/forces.h"
#include "dem/pair_list.h"
#include "dem/relax.h"
#include "test_helpers.h"

namespace granlab {
namespace {

using testing::grid_layout;
using testing::make;

Scene fire_scene(double mu, bool rotation, Relaxation method) {
  Scene s;
  s.mu = mu;
  s.rotation = rotation;
  s.polydispersity = 0.0;
  s.r_av = 1e-3;
  s.relaxation = method;
  s.relax_criterion = RelaxCriterion::kForceRatio;
  s.relax_max_steps = 2000000;
  s.relax_check_every = 50;
  return s;
}

// A frictionless packing has an energy, so both methods go down to its
// minimum; from the same start they find the same one.
TEST(Fire, FrictionlessPackingRelaxesToTheDampedMinimum) {
  testing::GridLayout o;
  o.spacing = 0.9;  // area fraction ~0.97: jammed, whatever the arrangement
  o.y_squeeze = 0.9;
  o.delta = 0.1;
  const Layout l = grid_layout(8, 8, 1e-3, 11, o);
  Scene damped = fire_scene(0.0, false, Relaxation::kDamped);
  damped.relax_tol = 1e-9;
  Scene fire = damped;
  fire.relaxation = Relaxation::kFire;
  System a = make(damped, l), b = make(fire, l);
  auto ra = relax(a), rb = relax(b);
  ASSERT_TRUE(ra.ok() && rb.ok());
  ASSERT_TRUE(ra->converged) << ra->steps << " steps, criterion " << ra->criterion;
  ASSERT_TRUE(rb->converged) << rb->steps << " steps, criterion " << rb->criterion;
  double dmax = 0;
  for (std::size_t i = 0; i < a.state().n_sample; ++i)
    dmax = std::max(dmax, std::hypot(a.state().p.x[i] - b.state().p.x[i], a.state().p.y[i] - b.state().p.y[i]));
  // 1e-9 of the contact force out of balance moves a grain by about that
  // fraction of the mean overlap (here ~1e-3 R); 1e-6 R is far beyond it
  // and far below any other minimum.
  EXPECT_LT(dmax, 1e-6 * 1e-3);
  EXPECT_NEAR(a.piston_force(1), b.piston_force(1), 1e-6 * std::fabs(a.piston_force(1)));
}

// A sample disk pressed between a bottom-piston and a top-piston disk (both
// fixed), launched with velocity (vx, vy) and spin: it has a static state in
// the middle, and its two springs load on the way there. It starts 5e-6 m
// low, pushed up, so that a launch with vy > 0 has P > 0.
Layout sandwich_layout(double vx, double vy, double spin) {
  const double r = 1e-3, d = 2 * r - 2e-5;
  Layout l;
  l.width = 20 * r;
  l.grains.push_back(GrainSpec{5 * r, 5 * r, r, 0, 0, 0, 0, 1});
  l.grains.push_back(GrainSpec{5 * r, 5 * r + d - 5e-6, r, vx, vy, spin, 0, 0});
  l.grains.push_back(GrainSpec{5 * r, 5 * r + 2 * d, r, 0, 0, 0, 0, 2});
  return l;
}

// The production pair loop carrying the springs of `s` while sample disk 0
// goes from where it is to (x1, y1) in n uniform dynamic steps, turning by
// `turn` (rad).
void dynamic_segment(State& s, const ForceCtx& base, bool rotation, double x1, double y1, double turn, int n) {
  ForceCtx c = base;
  c.dt = 1e-9;
  const double x0 = s.p.x[0], y0 = s.p.y[0];
  std::fill(s.p.vx.begin(), s.p.vx.end(), 0.0);
  std::fill(s.p.vy.begin(), s.p.vy.end(), 0.0);
  s.p.vx[0] = (x1 - x0) / (n * c.dt);
  s.p.vy[0] = (y1 - y0) / (n * c.dt);
  if (rotation) {
    std::fill(s.p.omega.begin(), s.p.omega.end(), 0.0);
    s.p.omega[0] = turn / (n * c.dt);
  }
  for (int k = 1; k <= n; ++k) {
    s.p.x[0] = x0 + (x1 - x0) * k / n;
    s.p.y[0] = y0 + (y1 - y0) * k / n;
    if (rotation) compute_pair_forces<Features{true, true, false}>(s, c);
    else compute_pair_forces<Features{false, true, false}>(s, c);
  }
}

// FIRE changes its step every few steps and steps back on P <= 0; the
// springs must still be the ones the path itself loads. The path is read off
// FIRE's public state step by step (a step back by dt v / 2 when the step
// reset n_pos, then the drift to where the step ended, turning by the
// drift's omega dt) and replayed by the pair loop in 50 uniform steps a
// segment, which knows nothing of FIRE's step or of its step back.
TEST(Fire, SpringIsTheOneItsPathLoadsUnderDynamics) {
  for (bool rotation : {false, true}) {
    SCOPED_TRACE(rotation ? "rotating" : "not rotating");
    Scene sc = fire_scene(10.0, rotation, Relaxation::kFire);
    sc.gamma_n = sc.gamma_s = 0.0;
    System sys = make(sc, sandwich_layout(3.0, 0.5, rotation ? 2000.0 : 0.0));
    ASSERT_EQ(sys.state().n_sample, 1u);
    State ref = sys.state();
    ForceCtx fc;
    fc.cp = ContactParams{sc.kn, sc.ks, 0.0, 0.0, sc.mu};
    fc.overlap_limit = 0.5;
    FireStepper fire(sys);
    fire.begin();
    int step_backs = 0;
    double dt_lo = 1e300, dt_hi = 0, xs_max = 0;
    // A step of either integrator loads its spring with the tangent at the
    // step's end: off the path's integral by at most |move|^2 / |d| a step
    // (the normal turns by |move| / |d|), which the replay's 50 steps a
    // segment all but remove. A wrong step in the spring, or a step back
    // that left the spring alone, would be off by the whole move.
    double tol = 0;
    const State& s = sys.state();
    for (int k = 0; k < 600; ++k) {
      const double x0 = s.p.x[0], y0 = s.p.y[0], vx0 = s.p.vx[0], vy0 = s.p.vy[0];
      const double w0 = rotation ? s.p.omega[0] : 0.0;
      ASSERT_TRUE(fire.run(1).ok());
      const double h = s.fire.dt;
      if (s.fire.n_pos == 0) {  // this step began with a step back
        ++step_backs;
        dynamic_segment(ref, fc, rotation, x0 - 0.5 * h * vx0, y0 - 0.5 * h * vy0, -0.5 * h * w0, 50);
        tol += 0.25 * h * h * (vx0 * vx0 + vy0 * vy0) / (2e-3);
      }
      const double sx = s.p.x[0] - ref.p.x[0], sy = s.p.y[0] - ref.p.y[0];
      dynamic_segment(ref, fc, rotation, s.p.x[0], s.p.y[0], rotation ? h * s.p.omega[0] : 0.0, 50);
      tol += (sx * sx + sy * sy) / (2e-3);
      dt_lo = std::min(dt_lo, h);
      dt_hi = std::max(dt_hi, h);
      ASSERT_EQ(s.history.size(), ref.history.size());
      for (std::size_t q = 0; q < s.history.size(); ++q) {
        ASSERT_NEAR(s.history[q], ref.history[q], tol + 1e-18)
            << "step " << k << " pair " << q;
        xs_max = std::max(xs_max, std::fabs(s.history[q]));
      }
    }
    // The case must exercise what it tests: loaded springs, a changing
    // step and step backs.
    EXPECT_GT(step_backs, 0);
    EXPECT_GT(dt_hi, 2.0 * dt_lo);
    EXPECT_GT(xs_max, 1e-7);
  }
}

// A disk launched sideways slides: under FIRE, as under dynamics, the
// tangential force is truncated at mu |F_n| and never exceeds it, through
// the kicks, the growing step and the step backs, and the contact ends
// static below the limit.
TEST(Fire, SlidingContactStopsAtTheCoulombLimit) {
  const double mu = 0.2;
  Scene sc = fire_scene(mu, true, Relaxation::kFire);
  sc.gamma_n = sc.gamma_s = 0.0;
  sc.relax_tol = 1e-8;
  System sys = make(sc, sandwich_layout(50.0, 1.0, 0.0));
  FireStepper fire(sys);
  fire.begin();
  int at_limit = 0;
  for (int k = 0; k < 2000; ++k) {
    ASSERT_TRUE(fire.run(1).ok());
    const State& s = sys.state();
    for (std::size_t q = 0; q < s.pairs.size(); ++q) {
      const double xi = separation(s.p, s.pairs[q]).overlap(s.pairs[q].sumr);
      if (xi <= 0) continue;
      const double sq = std::sqrt(xi) * s.pairs[q].sqrt_reff;
      const double ft = sq * sc.ks * std::fabs(s.history[q]), fn = hertz_force(sq, xi, sc.kn);
      ASSERT_LE(ft, mu * fn * (1 + 1e-12)) << "step " << k;
      at_limit += ft >= mu * fn * (1 - 1e-12);
    }
  }
  EXPECT_GT(at_limit, 0) << "the disk never slid";
  auto r = relax(sys);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->converged);
}

// The checkpoint holds FIRE's step, ceiling, mixing and counters: a
// relaxation stopped anywhere continues as if it had not been.
TEST(Fire, CheckpointInsideARelaxationResumesBitForBit) {
  testing::GridLayout o;
  o.spin = 50.0;
  const Layout l = grid_layout(8, 8, 1e-3, 5, o);
  Scene sc = fire_scene(0.5, true, Relaxation::kFire);
  sc.polydispersity = 0.3;
  System a = make(sc, l);
  a.strain_y(2e-3, 4e-3);
  FireStepper fire_a(a);
  fire_a.begin();
  ASSERT_TRUE(fire_a.run(137).ok());
  const std::string saved = a.save();
  System b = make(sc, l);
  ASSERT_TRUE(b.restore(saved).ok());
  FireStepper fire_b(b);  // no begin(): it continues the relaxation in b's state
  ASSERT_TRUE(fire_a.run(2500).ok());
  ASSERT_TRUE(fire_b.run(2500).ok());
  EXPECT_EQ(a.state_hash(), b.state_hash());
  EXPECT_EQ(a.state().fire.dt, b.state().fire.dt);
  EXPECT_EQ(a.state().fire.alpha, b.state().fire.alpha);
  EXPECT_EQ(a.state().fire.n_pos, b.state().fire.n_pos);
  EXPECT_NE(a.state().fire.dt, a.dt()) << "FIRE never changed its step: the case tests nothing";
}

}  // namespace
}  // namespace granlab
