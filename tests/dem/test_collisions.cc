// Two-grain collisions against the analytic Hertz impact (docs/physics.md,
// Contact law): contact duration, restitution with and without damping,
// momentum conservation.
#include <cmath>

#include "test_helpers.h"

namespace granlab {
namespace {

using testing::make;
using testing::mass;
using testing::undamped_scene;

struct Impact {
  double duration = 0;     // s, contact start to end (interpolated)
  double restitution = 0;  // -(v_rel after)/(v_rel before) along the line
  double max_overlap = 0;
};

// Head-on impact of disks r1, r2 approaching at relative speed v0 along x.
Impact head_on(Scene s, double r1, double r2, double v0) {
  Layout l;
  l.width = 40.0 * std::max(r1, r2);
  const double gap = 0.05 * (r1 + r2);
  l.grains = {GrainSpec{.x = 0.3 * l.width, .y = 0.0, .r = r1, .vx = 0.5 * v0},
              GrainSpec{.x = 0.3 * l.width + r1 + r2 + gap, .y = 0.0, .r = r2, .vx = -0.5 * v0}};
  System sys = make(s, l);
  const State& st = sys.state();
  auto idx = [&](int id) { return st.p.id[0] == id ? 0 : 1; };
  auto sep = [&]() { return st.p.x[idx(1)] - st.p.x[idx(0)] - (r1 + r2); };  // < 0 in contact
  Impact out;
  double prev = sep(), t_prev = st.time;
  double t_start = -1, t_end = -1;
  for (int k = 0; k < 2000000 && t_end < 0; ++k) {
    EXPECT_TRUE(sys.run(1).ok());
    const double cur = sep();
    out.max_overlap = std::max(out.max_overlap, -cur);
    if (t_start < 0 && prev >= 0 && cur < 0) t_start = t_prev + (st.time - t_prev) * prev / (prev - cur);
    if (t_start >= 0 && prev < 0 && cur >= 0) t_end = t_prev + (st.time - t_prev) * prev / (prev - cur);
    prev = cur;
    t_prev = st.time;
  }
  EXPECT_GT(t_end, 0) << "the grains never separated";
  out.duration = t_end - t_start;
  out.restitution = (st.p.vx[idx(1)] - st.p.vx[idx(0)]) / v0;
  return out;
}

// Hertz impact: m xi'' = -K xi^(3/2), K = k_n sqrt(R_eff). Energy gives
// xi_max = (5 m v0^2 / (4 K))^(2/5) and T = 2 (xi_max / v0) I with
// I = int_0^1 dx / sqrt(1 - x^(5/2)) = (2/5) B(2/5, 1/2).
double hertz_duration(double m_eff, double k_n, double reff, double v0) {
  const double K = k_n * std::sqrt(reff);
  const double xi_max = std::pow(5.0 * m_eff * v0 * v0 / (4.0 * K), 0.4);
  const double I = 0.4 * std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);
  return 2.0 * xi_max / v0 * I;
}

class HeadOn : public ::testing::TestWithParam<double> {};  // size ratio

TEST_P(HeadOn, DurationMatchesHertzAndRestitutionIsOne) {
  const double ratio = GetParam();
  Scene s = undamped_scene(0.0, true);
  s.dt_safety = 0.002;  // resolve the impact with hundreds of steps
  const double r1 = 1e-3, r2 = r1 / ratio, v0 = 1.0;
  const Impact im = head_on(s, r1, r2, v0);
  const double m1 = mass(r1, s.rho), m2 = mass(r2, s.rho);
  const double T = hertz_duration(m1 * m2 / (m1 + m2), s.kn, r1 * r2 / (r1 + r2), v0);
  EXPECT_NEAR(im.duration / T, 1.0, 0.01) << "measured " << im.duration << " s, Hertz " << T << " s";
  EXPECT_NEAR(im.restitution, 1.0, 1e-4);
}

INSTANTIATE_TEST_SUITE_P(SizeRatios, HeadOn, ::testing::Values(1.0, 5.0));

struct RestCase {
  double e, ratio;
};
class Restitution : public ::testing::TestWithParam<RestCase> {};

TEST_P(Restitution, MeasuredMatchesRequested) {
  Scene s = undamped_scene(0.0, true);
  s.damping = Damping::kRestitution;
  s.restitution = GetParam().e;
  s.dt_safety = 0.002;
  const double r1 = 1e-3, r2 = r1 / GetParam().ratio;
  for (double v0 : {0.1, 3.0}) {  // e must not depend on the impact speed
    const Impact im = head_on(s, r1, r2, v0);
    EXPECT_NEAR(im.restitution / GetParam().e, 1.0, 0.02) << "v0 = " << v0 << " measured e = " << im.restitution;
  }
}

INSTANTIATE_TEST_SUITE_P(Coefficients, Restitution,
                         ::testing::Values(RestCase{0.3, 1}, RestCase{0.6, 1}, RestCase{0.9, 1}, RestCase{0.3, 5},
                                           RestCase{0.6, 5}, RestCase{0.9, 5}));

// Oblique, frictional, undamped impact of two spinning disks: linear momentum
// is conserved to round-off. With the study's torques tau = f R_i, f R_j the
// couple does not balance exactly (the lever arms sum to R_i + R_j, not the
// centre distance d), so angular momentum changes by int f xi dt, bounded by
// xi_max * mu * J_n where J_n is the normal impulse.
TEST(Collision, ObliqueConservesMomentum) {
  Scene s = undamped_scene(0.5, true);
  s.dt_safety = 0.01;
  const double r1 = 1e-3, r2 = 0.6e-3;
  Layout l;
  l.width = 0.1;
  l.grains = {GrainSpec{.x = 0.02, .y = 0.01, .r = r1, .vx = 0.8, .vy = 0.1, .omega = 300.0},
              GrainSpec{.x = 0.02 + 2.5e-3, .y = 0.01 + 0.9e-3, .r = r2, .vx = -0.6, .vy = -0.2, .omega = -900.0}};
  System sys = make(s, l);
  const State& st = sys.state();
  auto momenta = [&](double& px, double& py, double& L) {
    px = py = L = 0;
    for (std::size_t i = 0; i < 2; ++i) {
      const double m = 1.0 / st.p.inv_mass[i], I = 1.0 / st.p.inv_inertia[i];
      px += m * st.p.vx[i];
      py += m * st.p.vy[i];
      L += m * (st.p.x[i] * st.p.vy[i] - st.p.y[i] * st.p.vx[i]) + I * st.p.omega[i];
    }
  };
  double px0, py0, L0;
  momenta(px0, py0, L0);
  const double v_n0 = 1.4;  // upper bound of the approach speed
  double xi_max = 0;
  bool touched = false;
  for (int k = 0; k < 200000; ++k) {
    ASSERT_TRUE(sys.run(1).ok());
    if (sys.contacts() > 0) touched = true;
    xi_max = std::max(xi_max, sys.max_overlap_ratio() * (r1 + r2));
    if (touched && sys.contacts() == 0) break;
  }
  ASSERT_TRUE(touched);
  double px, py, L;
  momenta(px, py, L);
  const double m1 = mass(r1, s.rho), m2 = mass(r2, s.rho), m_eff = m1 * m2 / (m1 + m2);
  const double pscale = m1 * 0.8;
  EXPECT_NEAR(px, px0, 1e-12 * pscale);
  EXPECT_NEAR(py, py0, 1e-12 * pscale);
  const double bound = xi_max * s.mu * 2.0 * m_eff * v_n0;
  EXPECT_LE(std::fabs(L - L0), bound) << "L0 = " << L0 << " L = " << L;
}

}  // namespace
}  // namespace granlab
