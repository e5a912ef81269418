// Composition (pay only for what a scene asks), periodicity, invariances,
// determinism, clumps, energy and the guards, on hand-made configurations.
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "dem/rng.h"
#include "test_helpers.h"

namespace granlab {
namespace {

using testing::make;
using testing::GridLayout;
using testing::undamped_scene;

// A jittered, slightly compressed square arrangement of nx x ny disks, the
// bottom and top rows as pistons, small random velocities.
Layout jammed_layout(int nx, int ny, double r, std::uint64_t seed, double delta = 0.3) {
  GridLayout o;
  o.delta = delta;
  return testing::grid_layout(nx, ny, r, seed, o);
}

TEST(Composition, NonRotatingDisksHaveNoAngularState) {
  Scene s = undamped_scene(0.5, false);
  System sys = make(s, jammed_layout(8, 8, 1e-3, 1));
  EXPECT_FALSE(sys.features().rotation);
  EXPECT_TRUE(sys.features().tangential);
  EXPECT_TRUE(sys.state().p.omega.empty());
  EXPECT_TRUE(sys.state().p.torque.empty());
  EXPECT_TRUE(sys.state().p.inv_inertia.empty());
  EXPECT_TRUE(sys.state().b.x.empty());
  EXPECT_EQ(sys.pipeline(), std::string("bodies=disks forces<rotation=0,tangential=1,damping=study_gamma,kernel=") +
                                force_kernel_name(best_force_kernel()) + "> integrate<rotation=0,body_damping=none>");
  ASSERT_TRUE(sys.run(100).ok());
}

TEST(Composition, FrictionlessHasNoHistory) {
  Scene s = undamped_scene(0.0, true);
  System sys = make(s, jammed_layout(8, 8, 1e-3, 1));
  EXPECT_FALSE(sys.features().tangential);
  EXPECT_TRUE(sys.state().history.empty());
  EXPECT_EQ(sys.pipeline(), std::string("bodies=disks forces<rotation=1,tangential=0,damping=study_gamma,kernel=") +
                                force_kernel_name(best_force_kernel()) + "> integrate<rotation=1,body_damping=none>");
}

TEST(Composition, DampingModelsAreChosenOnce) {
  Scene s = undamped_scene(0.3, true);
  s.damping = Damping::kCundall;
  EXPECT_NE(make(s, jammed_layout(6, 6, 1e-3, 1)).pipeline().find("body_damping=cundall"), std::string::npos);
  s.damping = Damping::kViscous;
  EXPECT_NE(make(s, jammed_layout(6, 6, 1e-3, 1)).pipeline().find("body_damping=viscous"), std::string::npos);
  s.damping = Damping::kRestitution;
  System r = make(s, jammed_layout(6, 6, 1e-3, 1));
  EXPECT_NE(r.pipeline().find("damping=tsuji"), std::string::npos);
  EXPECT_NE(r.pipeline().find("body_damping=none"), std::string::npos);
  EXPECT_EQ(r.state().eta.size(), r.state().pairs.size());
  s.damping = Damping::kCundall;
  EXPECT_TRUE(make(s, jammed_layout(6, 6, 1e-3, 1)).state().eta.empty());
}

TEST(Composition, ClumpsUseBodies) {
  Scene s = undamped_scene(0.3, false);  // clumps rotate regardless
  s.angularity = 0.5;
  Layout l;
  l.width = 0.05;
  l.grains = {GrainSpec{.x = 0.01, .y = 0.01, .r = 1e-3}, GrainSpec{.x = 0.02, .y = 0.01, .r = 1e-3}};
  System sys = make(s, l);
  EXPECT_TRUE(sys.features().rotation);
  EXPECT_EQ(sys.state().b.size(), 2u);
  EXPECT_EQ(sys.state().p.size(), 6u);
  EXPECT_EQ(sys.pipeline().rfind("bodies=clumps", 0), 0u);
  EXPECT_NE(sys.pipeline().find("member_weights=1"), std::string::npos);
  EXPECT_TRUE(sys.state().pairs.empty()) << "members of one clump must never be paired";
}

// A pair straddling x = 0 gets exactly the force of the same pair mid-box.
// All coordinates are dyadic, so both evaluations are exact and comparable
// bit for bit.
TEST(Periodic, StraddlingPairEqualsMidBoxPair) {
  Scene s = undamped_scene(0.5, true);
  const double W = 1.0 / 8, r = 1.0 / 512, ov = 1.0 / 65536;
  auto force_on_j = [&](double xi) {
    Layout l;
    l.width = W;
    const double xj = std::fmod(xi + 2 * r - ov + W, W);
    l.grains = {GrainSpec{.x = xi, .y = 0.25, .r = r, .vx = 0.001},
                GrainSpec{.x = xj, .y = 0.25 + 1.0 / 4096, .r = r, .vx = -0.002, .omega = 1.0}};
    System sys = make(s, l);  // forces of the initial state, no step taken
    const State& st = sys.state();
    const std::size_t j = st.p.id[0] == 1 ? 0 : 1;
    return std::array<double, 3>{st.p.fx[j], st.p.fy[j], st.p.vx[j]};
  };
  const auto mid = force_on_j(W / 2 - r / 2);
  const auto edge = force_on_j(W - r / 2);  // j wraps to the left edge
  EXPECT_NE(mid[0], 0.0);
  EXPECT_EQ(mid, edge);
}

std::map<std::int64_t, std::array<double, 2>> positions_by_id(const System& sys, double shift, double W) {
  std::map<std::int64_t, std::array<double, 2>> out;
  const State& st = sys.state();
  for (std::size_t i = 0; i < st.p.size(); ++i) {
    double x = std::fmod(st.p.x[i] - shift + 2 * W, W);
    out[st.p.id[i]] = {x, st.p.y[i]};
  }
  return out;
}

void expect_same_positions(const System& a, const System& b, double shift_b, double W, double tol) {
  const auto pa = positions_by_id(a, 0.0, W), pb = positions_by_id(b, shift_b, W);
  ASSERT_EQ(pa.size(), pb.size());
  for (const auto& [id, xy] : pa) {
    double dx = std::fabs(xy[0] - pb.at(id)[0]);
    dx = std::min(dx, W - dx);
    EXPECT_LT(dx, tol) << "id " << id;
    EXPECT_LT(std::fabs(xy[1] - pb.at(id)[1]), tol) << "id " << id;
  }
}

TEST(Periodic, ShiftOfEveryXLeavesTheDynamicsInvariant) {
  Scene s = undamped_scene(0.5, true);
  const double r = 1e-3;
  Layout l = jammed_layout(10, 10, r, 3);
  Layout shifted = l;
  const double c = 0.37 * l.width;
  for (auto& g : shifted.grains) g.x = std::fmod(g.x + c, l.width);
  System a = make(s, l), b = make(s, shifted);
  ASSERT_TRUE(a.run(300).ok());
  ASSERT_TRUE(b.run(300).ok());
  expect_same_positions(a, b, c, l.width, 1e-9 * r);
}

TEST(Invariance, PermutationOfGrainOrderInMemory) {
  Scene s = undamped_scene(0.5, true);
  const double r = 1e-3;
  Layout l = jammed_layout(10, 10, r, 4);
  Layout perm = l;
  std::vector<std::size_t> idx(l.grains.size());
  std::iota(idx.begin(), idx.end(), 0);
  Rng rng(9);
  for (std::size_t k = idx.size() - 1; k > 0; --k) std::swap(idx[k], idx[rng.next_u64() % (k + 1)]);
  // Ids follow the layout index, so permute and remember the mapping.
  for (std::size_t k = 0; k < idx.size(); ++k) perm.grains[k] = l.grains[idx[k]];
  System a = make(s, l), b = make(s, perm);
  ASSERT_TRUE(a.run(300).ok());
  ASSERT_TRUE(b.run(300).ok());
  const auto pa = positions_by_id(a, 0, l.width), pb = positions_by_id(b, 0, l.width);
  for (std::size_t k = 0; k < idx.size(); ++k) {
    const auto& u = pa.at(static_cast<std::int64_t>(idx[k]));
    const auto& v = pb.at(static_cast<std::int64_t>(k));
    EXPECT_NEAR(u[0], v[0], 1e-9 * r);
    EXPECT_NEAR(u[1], v[1], 1e-9 * r);
  }
}

TEST(Determinism, SameLayoutSameHash) {
  Scene s = undamped_scene(0.5, true);
  s.damping = Damping::kCundall;
  Layout l = jammed_layout(12, 12, 1e-3, 5);
  System a = make(s, l), b = make(s, l);
  ASSERT_TRUE(a.run(2000).ok());
  ASSERT_TRUE(b.run(2000).ok());
  EXPECT_EQ(a.state_hash(), b.state_hash());
  ASSERT_TRUE(b.run(1).ok());
  EXPECT_NE(a.state_hash(), b.state_hash());
}

TEST(Clumps, FreeFlightKeepsTheShapeExactly) {
  Scene s = undamped_scene(0.3, true);
  s.angularity = 0.9;
  Layout l;
  l.width = 0.1;
  l.grains = {GrainSpec{.x = 0.05, .y = 0.05, .r = 1e-3, .vx = 0.3, .vy = -0.2, .omega = 500.0, .theta = 0.3}};
  System sys = make(s, l);
  const double side = 2 * 0.9 * 1e-3;
  ASSERT_TRUE(sys.run(20000).ok());
  const State& st = sys.state();
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3;
    EXPECT_NEAR(std::hypot(st.p.x[a] - st.p.x[b], st.p.y[a] - st.p.y[b]), side, 1e-12 * side);
  }
  EXPECT_NEAR(st.b.omega[0], 500.0, 1e-12);
  EXPECT_NEAR(st.b.vx[0], 0.3, 1e-15);
  EXPECT_NEAR(st.b.y[0], 0.05 - 0.2 * st.time, 1e-12);
}

TEST(Clumps, UndampedCollisionConservesMomentum) {
  Scene s = undamped_scene(0.5, true);
  s.angularity = 0.6;
  s.dt_safety = 0.01;
  const double r = 1e-3;
  Layout l;
  l.width = 0.1;
  l.grains = {GrainSpec{.x = 0.02, .y = 0.02, .r = r, .vx = 0.5, .omega = 200.0, .theta = 0.1},
              GrainSpec{.x = 0.02 + 5.5 * r, .y = 0.02 + 1.1 * r, .r = r, .vx = -0.5, .omega = -100.0, .theta = 1.0}};
  System sys = make(s, l);
  const BodyArrays& B = sys.state().b;
  auto mom = [&](double& px, double& py, double& L) {
    px = py = L = 0;
    for (std::size_t b = 0; b < 2; ++b) {
      const double m = 1 / B.inv_mass[b], I = 1 / B.inv_inertia[b];
      px += m * B.vx[b];
      py += m * B.vy[b];
      L += m * (B.x[b] * B.vy[b] - B.y[b] * B.vx[b]) + I * B.omega[b];
    }
  };
  double px0, py0, L0, px, py, L;
  mom(px0, py0, L0);
  double xi_max = 0;
  bool touched = false;
  for (int k = 0; k < 400000; ++k) {
    ASSERT_TRUE(sys.run(1).ok());
    const auto c = sys.contacts();
    touched |= c > 0;
    xi_max = std::max(xi_max, sys.max_overlap_ratio() * 2 * r);
    if (touched && c == 0) break;
  }
  ASSERT_TRUE(touched);
  mom(px, py, L);
  const double m = 1 / B.inv_mass[0];
  EXPECT_NEAR(px, px0, 1e-12 * m);
  EXPECT_NEAR(py, py0, 1e-12 * m);
  // As for disks, the study's torques f R break the couple by f xi per contact.
  const double v_n = 1.0 + 300.0 * 4 * r;  // bound on the approach speed at any contact
  EXPECT_LE(std::fabs(L - L0), xi_max * s.mu * 2 * 0.5 * m * v_n * 4) << "L0 " << L0 << " L " << L;
}

// Frictionless, undamped, fixed pistons: total energy is conserved. Verlet's
// energy error is bounded (no drift) and O((omega dt)^2) ~ 1e-1 for a single
// oscillator at dt_safety 0.05; for the whole packing we allow 1%.
TEST(Energy, UndampedFrictionlessPackingConserves) {
  Scene s = undamped_scene(0.0, true);
  // Energy conservation is a property of the integrator at a resolved step:
  // keep the old default 0.05 (the protocol's default of 0.2 is for damped
  // relaxation, chosen by the accuracy study).
  s.dt_safety = 0.05;
  System sys = make(s, jammed_layout(16, 16, 1e-3, 6));
  const double e0 = sys.kinetic_energy() + sys.elastic_energy();
  ASSERT_GT(sys.elastic_energy(), 0.0);
  double worst = 0;
  for (int k = 0; k < 100; ++k) {
    ASSERT_TRUE(sys.run(1000).ok());
    const double e = sys.kinetic_energy() + sys.elastic_energy();
    worst = std::max(worst, std::fabs(e - e0) / e0);
  }
  EXPECT_LT(worst, 0.01) << "relative energy error over 1e5 steps";
}

// With friction the Mindlin spring (stiffness growing with overlap) and
// Coulomb sliding make it non-conservative, but it must never create energy
// beyond the same bound.
TEST(Energy, UndampedFrictionalPackingNeverGainsEnergy) {
  Scene s = undamped_scene(0.5, true);
  System sys = make(s, jammed_layout(16, 16, 1e-3, 7));
  const double e0 = sys.kinetic_energy() + sys.elastic_energy();
  for (int k = 0; k < 100; ++k) {
    ASSERT_TRUE(sys.run(1000).ok());
    EXPECT_LT(sys.kinetic_energy() + sys.elastic_energy(), e0 * 1.01);
  }
}

TEST(Guards, CoincidentCentresAreAClearError) {
  Scene s = undamped_scene(0.5, true);
  Layout l;
  l.width = 0.05;
  l.grains = {GrainSpec{.x = 0.01, .y = 0.01, .r = 1e-3}, GrainSpec{.x = 0.01, .y = 0.01, .r = 1e-3}};
  auto r = System::from_layout(s, l);
  ASSERT_TRUE(r.ok());
  const Status st = r->run(10);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("coincident"), std::string::npos) << st.message();
  EXPECT_TRUE(std::isfinite(r->kinetic_energy()));
}

TEST(Guards, NarrowBoxIsRejected) {
  Scene s = undamped_scene(0.5, true);
  Layout l;
  l.width = 3.9e-3;
  l.grains = {GrainSpec{.x = 0.001, .y = 0.01, .r = 1e-3}};
  auto r = System::from_layout(s, l);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("narrower than 4 Rmax"), std::string::npos) << r.status().message();
}

// An impact far faster than the time step was sized for: the guard must
// shrink dt and retry, ending with a finite state and a larger dt_overlap.
TEST(Guards, LargeOverlapShrinksTheStepAndRetries) {
  Scene s = undamped_scene(0.0, true);
  s.dt_overlap = 0.01;
  Layout l;
  l.width = 0.05;
  l.grains = {GrainSpec{.x = 0.01, .y = 0.01, .r = 1e-3, .vx = 100.0},
              GrainSpec{.x = 0.0122, .y = 0.01, .r = 1e-3, .vx = -100.0}};
  System sys = make(s, l);
  const double dt0 = sys.dt();
  ASSERT_TRUE(sys.run(20000).ok());
  EXPECT_GT(sys.profile().retries, 0);
  EXPECT_LT(sys.dt(), dt0);
  EXPECT_TRUE(std::isfinite(sys.kinetic_energy()));
}

}  // namespace
}  // namespace granlab
