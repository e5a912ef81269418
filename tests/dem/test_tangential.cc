// Tangential law and torques (docs/physics.md, Contact law) through the
// production pair loop, with imposed kinematics: a grain pressed onto a fixed
// grain of a row at constant overlap and pushed sideways; a spinning disk on a
// fixed one; rolling.
#include <cmath>

#include "dem/forces.h"
#include "dem/pair_list.h"
#include "test_helpers.h"

namespace granlab {
namespace {

constexpr Features kRotTan{true, true, false};

// Particle 0 = the moving grain j... the pair loop wants i < j, so the fixed
// grain is index 0 (i) and the moving grain index 1 (j), directly above it.
State two_grains(double r, double overlap) {
  State s;
  auto& p = s.p;
  p.x = {0.0, 0.0};
  p.y = {0.0, 2 * r - overlap};
  p.vx = {0.0, 0.0};
  p.vy = {0.0, 0.0};
  p.fx = {0.0, 0.0};
  p.fy = {0.0, 0.0};
  p.r = {r, r};
  p.omega = {0.0, 0.0};
  p.torque = {0.0, 0.0};
  p.id = {0, 1};
  s.pairs = {Pair{0, 1, 0.0, 2 * r, std::sqrt(r / 2)}};
  s.history = {0.0};
  index_rows(s);
  return s;
}

ForceCtx ctx(double mu, double dt) {
  ForceCtx c;
  c.cp = ContactParams{191.3e9, 183.32e9, 0.0, 0.0, mu};
  c.dt = dt;
  c.overlap_limit = 0.5;
  return c;
}

void eval(State& s, const ForceCtx& c) {
  s.p.fx = {0, 0};
  s.p.fy = {0, 0};
  s.p.torque = {0, 0};
  compute_pair_forces<kRotTan>(s, c);
}

TEST(Tangential, SpringThenCoulombThenReversalFromTheLimit) {
  const double r = 1e-3, xi = 1e-5, mu = 0.4, dt = 1e-8, v = 0.01;
  State s = two_grains(r, xi);
  const ForceCtx c = ctx(mu, dt);
  const double sq = std::sqrt(xi * r / 2);
  const double fn = sq * c.cp.kn * xi;
  const double lim = mu * fn;
  // Push j along +x. t = n rotated +90 = (-1, 0), so the slip rate is -v and
  // the force on j is -f t = f x_hat with f < 0: it resists the push.
  s.p.vx[1] = v;
  int k = 0;
  double slip = 0;
  for (; k < 100000; ++k) {
    eval(s, c);
    slip += v * dt;
    const double expected_spring = std::min(sq * c.cp.ks * slip, lim);
    EXPECT_NEAR(-s.p.fx[1], expected_spring, 1e-9 * lim) << "step " << k;
    EXPECT_NEAR(s.p.fy[1], fn, 1e-9 * fn);
    if (sq * c.cp.ks * slip > 1.5 * lim) break;
  }
  // Sliding: exactly at the Coulomb limit, and the spring is truncated to it.
  EXPECT_NEAR(-s.p.fx[1], lim, 1e-12 * lim);
  EXPECT_NEAR(std::fabs(s.history[0]) * sq * c.cp.ks, lim, 1e-9 * lim);
  // Reverse: the force must start from the limit and fall linearly, reaching
  // the opposite limit after exactly 2 lim / (k sq v dt) steps.
  s.p.vx[1] = -v;
  const double per_step = sq * c.cp.ks * v * dt;
  eval(s, c);
  EXPECT_NEAR(-s.p.fx[1], lim - per_step, 1e-9 * lim);
  const int n_flip = static_cast<int>(std::floor(2 * lim / per_step));
  for (int q = 1; q < n_flip - 1; ++q) eval(s, c);
  EXPECT_GT(-s.p.fx[1], -lim);  // not yet at the opposite limit
  eval(s, c);
  eval(s, c);
  eval(s, c);
  EXPECT_NEAR(-s.p.fx[1], -lim, 1e-9 * lim);
}

TEST(Tangential, NoHistoryAfterTheContactOpens) {
  const double r = 1e-3;
  State s = two_grains(r, 1e-5);
  const ForceCtx c = ctx(0.5, 1e-8);
  s.p.vx[1] = 0.01;
  for (int k = 0; k < 100; ++k) eval(s, c);
  ASSERT_NE(s.history[0], 0.0);
  s.p.y[1] = 2 * r + 1e-9;  // separated
  eval(s, c);
  EXPECT_EQ(s.history[0], 0.0);
  EXPECT_EQ(s.p.fx[1], 0.0);
}

TEST(Tangential, SpinningDiskIsBraked) {
  const double r = 1e-3, xi = 1e-5;
  State s = two_grains(r, xi);
  const ForceCtx c = ctx(0.5, 1e-8);
  s.p.omega[1] = 100.0;  // counter-clockwise
  eval(s, c);
  for (int k = 0; k < 10; ++k) eval(s, c);
  EXPECT_LT(s.p.torque[1], 0.0) << "the torque must oppose the spin";
  // The fixed disk feels the same sense of torque (tau_i = +f R_i), and the
  // tangential force on j points along the friction direction: the contact
  // point of j (bottom) moves -x under CCW spin... surface velocity
  // omega x (-R y) = +omega R x, so friction on j is along -x.
  EXPECT_LT(s.p.fx[1], 0.0);
  EXPECT_NEAR(s.p.fx[0], -s.p.fx[1], 1e-15);
}

TEST(Tangential, RollingWithoutSlipFeelsNoTangentialForce) {
  const double r = 1e-3, xi = 1e-5, v = 0.05;
  State s = two_grains(r, xi);
  const ForceCtx c = ctx(0.5, 1e-8);
  s.p.vx[1] = v;
  s.p.omega[1] = -v / r;  // clockwise: rolls towards +x over the fixed disk
  for (int k = 0; k < 1000; ++k) eval(s, c);
  EXPECT_EQ(s.history[0], 0.0);
  EXPECT_EQ(s.p.fx[1], 0.0);
  EXPECT_EQ(s.p.torque[1], 0.0);
  // The same speed without the spin slides and is resisted.
  s.p.omega[1] = 0.0;
  for (int k = 0; k < 10; ++k) eval(s, c);
  EXPECT_LT(s.p.fx[1], 0.0);
}

// Dynamic check against the analytic sliding decay: a disk spinning on a
// fixed disk at constant overlap slides at the Coulomb limit, so its spin
// falls linearly at d omega/dt = -mu F_n R / I until it stops.
TEST(Tangential, SlidingSpinDecaysAtTheCoulombRate) {
  const double r = 1e-3, xi = 1e-9, mu = 0.5, dt = 1e-7;
  State s = two_grains(r, xi);
  const ForceCtx c = ctx(mu, dt);
  const double I = 0.4 * testing::mass(r, 2650) * r * r;
  const double fn = c.cp.kn * std::sqrt(r / 2) * std::pow(xi, 1.5);
  const double rate = mu * fn * r / I;
  const double w0 = 50.0;
  s.p.omega[1] = w0;
  const int n = 10000;  // 1 ms: well before it stops (w0 / rate ~ 3 ms)
  ASSERT_LT(n * dt * rate, 0.5 * w0);
  for (int k = 0; k < n; ++k) {
    eval(s, c);
    s.p.omega[1] += dt * s.p.torque[1] / I;
  }
  const double expected = w0 - rate * n * dt;
  EXPECT_NEAR(s.p.omega[1], expected, 0.01 * (w0 - expected));
}

}  // namespace
}  // namespace granlab
