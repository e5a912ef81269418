// Moves made outside the integrator (affine strain steps, piston jumps) must
// load every touching pair's Mindlin spring as the same displacement would in
// dynamics. The reference here is dynamics itself: the production pair loop
// (compute_pair_forces) stepped along the same straight path in many small
// steps with the velocities that produce it, which integrates xsdot dt and
// applies the Coulomb limit at every step. Nothing of the move code is used
// by the reference.
#include <cmath>
#include <map>
#include <utility>

#include "dem/contact_kernel.h"
#include "dem/forces.h"
#include "dem/measure.h"
#include "dem/pair_list.h"
#include "test_helpers.h"

namespace granlab {
namespace {

using namespace testing;  // granlab::testing, the core tests' builders

constexpr double kKn = 191.3e9, kKs = 183.32e9;

// Two disks: i fixed at the origin, j at angle phi from the vertical with
// overlap xi0; j is carried by `move` (dx, dy) and turned by spin_j (rad)
// over n dynamic steps. Returns j's spring at the end.
struct PairRun {
  double r = 1e-3, phi = 0.5, xi0 = 2e-5, mu = 10.0;
  double xs0 = 0.0;
};
State pair_state(const PairRun& c) {
  State s;
  auto& p = s.p;
  const double d = 2 * c.r - c.xi0;
  p.x = {0.0, d * std::sin(c.phi)};
  p.y = {0.0, d * std::cos(c.phi)};
  p.vx = {0.0, 0.0};
  p.vy = {0.0, 0.0};
  p.fx = {0.0, 0.0};
  p.fy = {0.0, 0.0};
  p.r = {c.r, c.r};
  p.omega = {0.0, 0.0};
  p.torque = {0.0, 0.0};
  p.id = {0, 1};
  s.pairs = {Pair{0, 1, 0.0, 2 * c.r, std::sqrt(c.r / 2)}};
  s.history = {c.xs0};
  index_rows(s);
  return s;
}

double dynamic_spring(const PairRun& c, double mx, double my, double spin_j, int n) {
  State s = pair_state(c);
  ForceCtx ctx;
  ctx.cp = ContactParams{kKn, kKs, 0.0, 0.0, c.mu};
  ctx.dt = 1e-9;
  ctx.overlap_limit = 0.5;
  s.p.vx[1] = mx / (n * ctx.dt);
  s.p.vy[1] = my / (n * ctx.dt);
  s.p.omega[1] = spin_j / (n * ctx.dt);
  for (int k = 0; k < n; ++k) {
    s.p.x[1] += s.p.vx[1] * ctx.dt;
    s.p.y[1] += s.p.vy[1] * ctx.dt;
    s.p.fx = {0, 0};
    s.p.fy = {0, 0};
    s.p.torque = {0, 0};
    compute_pair_forces<Features{true, true, false}>(s, ctx);
  }
  return s.history[0];
}

double moved_spring(const PairRun& c, double mx, double my, double spin_j) {
  const State s = pair_state(c);
  const double d0x = s.p.x[1], d0y = s.p.y[1];
  return spring_after_move(c.xs0, d0x, d0y, d0x + mx, d0y + my, 2 * c.r, c.r * spin_j, c.mu * kKn / kKs);
}

// Dynamics with n and 2n steps, extrapolated (its error is O(1/n)).
double dynamic_limit(const PairRun& c, double mx, double my, double spin_j) {
  const int n = 20000;
  return 2.0 * dynamic_spring(c, mx, my, spin_j, 2 * n) - dynamic_spring(c, mx, my, spin_j, n);
}

TEST(ExternalMove, SpringMatchesDynamicsAndTheErrorShrinksFasterThanTheSquareOfTheStep) {
  // An oblique move (approach plus shear) at three sizes. A move that used
  // the tangent of one end only would be off by ~|move|^2 / (2 d): relative
  // error ~|move|/d, far above the bound asserted here.
  PairRun c;
  const double d = 2 * c.r;
  for (double size : {0.02, 0.01, 0.005}) {
    const double mx = -size * d * 0.8, my = -size * d * 0.3;
    const double ref = dynamic_limit(c, mx, my, 0.0);
    const double got = moved_spring(c, mx, my, 0.0);
    ASSERT_GT(std::fabs(ref), 0.5 * size * d * 0.5) << "the move must load the spring";
    EXPECT_LT(std::fabs(got - ref), std::fabs(ref) * size * size) << "size " << size << ": " << got << " vs " << ref;
  }
}

TEST(ExternalMove, TurningSurfacesLoadTheSpringLikeSpin) {
  // j turns by 1e-3 rad while it slides: the slip is the translation's part
  // minus R_j dtheta, as the rotating pair loop integrates it.
  PairRun c;
  const double mx = -1e-5, my = 2e-6, turn = 1e-2;
  const double ref = dynamic_limit(c, mx, my, turn);
  const double got = moved_spring(c, mx, my, turn);
  EXPECT_GT(std::fabs(ref - dynamic_limit(c, mx, my, 0.0)), 0.5 * c.r * turn);
  EXPECT_LT(std::fabs(got - ref), 1e-6 * std::fabs(ref));
}

TEST(ExternalMove, ASlidingContactEndsExactlyAtTheCoulombLimit) {
  PairRun c;
  c.mu = 0.3;
  c.xs0 = 0.5 * c.mu * kKn / kKs * c.xi0;  // half mobilised before the move
  const double mx = -4e-5, my = -1e-6;       // far past the slip distance
  const double got = moved_spring(c, mx, my, 0.0);
  State s = pair_state(c);
  const double d1x = s.p.x[1] + mx, d1y = s.p.y[1] + my;
  const double xi1 = 2 * c.r - std::hypot(d1x, d1y);
  // mu |F_n| / (k_s sqrt(xi R_eff)) with the elastic F_n = k_n sqrt(xi R_eff) xi.
  const double sq = std::sqrt(xi1 * c.r / 2);
  const double limit = c.mu * (kKn * sq * xi1) / (kKs * sq);
  EXPECT_NEAR(std::fabs(got), limit, 1e-12 * limit);
  EXPECT_NEAR(got, dynamic_limit(c, mx, my, 0.0), 1e-9 * limit);
  // Moving back a little from the limit sticks: no truncation.
  c.xs0 = got;
  const double back = moved_spring(PairRun{c.r, c.phi, c.xi0, c.mu, got}, 1e-7, 0.0, 0.0);
  EXPECT_LT(std::fabs(back), limit);
}

TEST(ExternalMove, AContactThatClosesDuringTheMoveStartsFromZeroWhereItTouches) {
  PairRun c;
  c.xi0 = -2e-6;  // a gap: open at the start
  const double mx = -1.5e-5 * std::sin(c.phi) - 4e-6, my = -1.5e-5 * std::cos(c.phi);
  const double ref = dynamic_limit(c, mx, my, 0.0);
  const double got = moved_spring(c, mx, my, 0.0);
  ASSERT_NE(ref, 0.0);
  EXPECT_LT(std::fabs(got - ref), 1e-4 * std::fabs(ref));
  // Open at the end: no spring at all.
  EXPECT_EQ(moved_spring(c, 1e-5, 1e-5, 0.0), 0.0);
}

// --- the whole system: strain_y and move_pistons against dynamics ---------

// A block of grains pressed between two piston rows, at rest.
Layout block(int nx, int ny, double r, std::uint64_t seed, double spacing, double squeeze, double jitter = 0.05) {
  testing::GridLayout o;
  o.jitter = jitter;
  o.speed = 0.0;
  o.spacing = spacing;
  o.y_squeeze = squeeze;
  o.delta = 0.02;
  return testing::grid_layout(nx, ny, r, seed, o);
}

using PairKey = std::pair<std::int64_t, std::int64_t>;
std::map<PairKey, double> springs_by_id(const State& s) {
  std::map<PairKey, double> m;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    std::int64_t a = s.p.id[s.pairs[k].i], b = s.p.id[s.pairs[k].j];
    if (a > b) std::swap(a, b);
    if (s.history[k] != 0.0) m[{a, b}] = s.history[k];
  }
  return m;
}

template <Features F>
void step_forces(State& s, const ForceCtx& c) {
  std::fill(s.p.fx.begin(), s.p.fx.end(), 0.0);
  std::fill(s.p.fy.begin(), s.p.fy.end(), 0.0);
  if (F.rotation) std::fill(s.p.torque.begin(), s.p.torque.end(), 0.0);
  compute_pair_forces<F>(s, c);
}

// Carries every particle of `before` to its position in `after` (matched by
// id) along a straight line in n dynamic steps of the production pair loop.
template <Features F>
std::map<PairKey, double> dynamic_reference(State ref, const State& after, const Scene& sc, double width, int n) {
  std::map<std::int64_t, std::size_t> at;
  for (std::size_t q = 0; q < after.p.size(); ++q) at[after.p.id[q]] = q;
  const std::size_t np = ref.p.size();
  std::vector<double> dx(np), dy(np);
  for (std::size_t q = 0; q < np; ++q) {
    const std::size_t a = at.at(ref.p.id[q]);
    // Positions are wrapped at rebuilds: the displacement is the nearest image.
    dx[q] = after.p.x[a] - ref.p.x[q];
    dx[q] -= width * std::nearbyint(dx[q] / width);
    dy[q] = after.p.y[a] - ref.p.y[q];
  }
  ForceCtx c;
  c.cp = ContactParams{sc.kn, sc.ks, 0.0, 0.0, sc.mu};
  c.dt = 1e-9;
  c.overlap_limit = 0.5;
  ref.pair_w.assign(ref.pairs.size(), 1.0);  // weights scale forces, never springs
  for (std::size_t q = 0; q < np; ++q) {
    ref.p.vx[q] = dx[q] / (n * c.dt);
    ref.p.vy[q] = dy[q] / (n * c.dt);
  }
  if (F.rotation) std::fill(ref.p.omega.begin(), ref.p.omega.end(), 0.0);
  for (int k = 0; k < n; ++k) {
    for (std::size_t q = 0; q < np; ++q) {
      ref.p.x[q] += ref.p.vx[q] * c.dt;
      ref.p.y[q] += ref.p.vy[q] * c.dt;
    }
    step_forces<F>(ref, c);
  }
  return springs_by_id(ref);
}

std::map<PairKey, double> reference_for(const System& sys, const State& before, int n) {
  const Features f = sys.features();
  if (f.weighted) return dynamic_reference<Features{true, true, false, true}>(before, sys.state(), sys.scene(), sys.width(), n);
  if (f.rotation) return dynamic_reference<Features{true, true, false}>(before, sys.state(), sys.scene(), sys.width(), n);
  return dynamic_reference<Features{false, true, false}>(before, sys.state(), sys.scene(), sys.width(), n);
}

void expect_same_springs(const std::map<PairKey, double>& got, const std::map<PairKey, double>& ref, double slip,
                         int min_loaded) {
  int loaded = 0;
  for (const auto& [key, x] : ref) {
    auto it = got.find(key);
    ASSERT_NE(it, got.end()) << "pair " << key.first << "-" << key.second << " has no spring after the move";
    EXPECT_NEAR(it->second, x, 1e-5 * slip) << "pair " << key.first << "-" << key.second;
    loaded += std::fabs(x) > 1e-2 * slip;
  }
  for (const auto& [key, x] : got) EXPECT_TRUE(ref.count(key)) << "spring on a pair dynamics leaves open";
  EXPECT_GE(loaded, min_loaded);
}

class StrainStep : public ::testing::TestWithParam<Bodies> {};

TEST_P(StrainStep, LoadsEverySpringAsDynamicsDoes) {
  const Bodies cs = GetParam();
  Scene s = cs.scene();
  const double r = 1e-3;
  // Clumps of beta = 0.4 reach 1.46 r from their centre.
  Layout l = cs.angularity > 0 ? block(8, 8, r, 3, 1.3, 1.0) : block(8, 8, r, 3, 0.98, 0.97, 0.3);
  for (GrainSpec& g : l.grains) g.theta = 0.3 * g.x / r;
  System sys = make(s, l);
  // Load the springs a first time (no history yet), then move again: the
  // second step starts from loaded and partly sliding contacts.
  double fb = 0, ft = 0;
  const double h = sample_height(sys, &fb, &ft);
  sys.strain_y(2e-3, 0.5 * (fb + ft));
  const State before = sys.state();
  sys.strain_y(2e-3, 0.5 * (fb + ft));
  // The slip a step imposes on a contact at 45 degrees: d_eps d / 2.
  const double slip = 2e-3 * r;
  expect_same_springs(springs_by_id(sys.state()), reference_for(sys, before, 4000), slip, 10);
  EXPECT_GT(h, 0.0);
}

INSTANTIATE_TEST_SUITE_P(Bodies, StrainStep,
                         ::testing::Values(Bodies{"disks", 0.5, false, 0.0}, Bodies{"rotating", 0.5, true, 0.0},
                                           Bodies{"sliding", 0.02, false, 0.0}, Bodies{"clumps", 0.5, true, 0.4}),
                         bodies_name);

TEST(PistonJump, LoadsThePistonContactsAndThoseItCloses) {
  // A jump of the top piston larger than half the Verlet skin: contacts the
  // list did not hold before the move close during it.
  Scene s = undamped_scene(0.5, false);
  const double r = 1e-3;
  System sys = make(s, block(8, 6, r, 5, 0.98, 0.97, 0.3));
  const State before = sys.state();
  const double jump = 0.6 * s.skin_rmax * r;
  // Pistons move along y only; the oblique contacts under the top one slip.
  sys.move_pistons(0.0, -jump);
  expect_same_springs(springs_by_id(sys.state()), reference_for(sys, before, 4000), jump, 3);
}

}  // namespace
}  // namespace granlab
