// Builders and checks shared by the numerically hard cases
// (test_hard_cases*.cc, docs/physics.md, Numerically hard cases).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "dem/measure.h"
#include "dem/scene.h"
#include "dem/system.h"
#include "test_helpers.h"

namespace granlab::hard_cases {

// A small box with the study's material (Table I) and the default damping.
inline Scene small_scene(double delta, double mu, bool rotation, double angularity = 0.0) {
  Scene s = testing::small_box(20, 40, mu, rotation, angularity);
  s.polydispersity = delta;
  return s;
}

inline bool finite_measure(const StateMeasure& m) {
  for (double v : {m.height, m.eps_yy, m.sigma_yy, m.sigma_yy_top, m.sigma_yy_bottom, m.sigma_xx_line, m.lw_xx,
                   m.lw_yy, m.lw_xy, m.coordination, m.coordination_no_rattlers, m.porosity, m.entropy,
                   m.overlap_mean, m.overlap_max, m.kinetic, m.elastic})
    if (!std::isfinite(v)) return false;
  return true;
}

// Every sample degree of freedom is finite.
inline bool finite_state(const System& sys) {
  const State& s = sys.state();
  for (const auto* v : {&s.p.x, &s.p.y, &s.p.vx, &s.p.vy, &s.p.fx, &s.p.fy, &s.p.omega, &s.p.torque, &s.history,
                        &s.b.x, &s.b.y, &s.b.vx, &s.b.vy, &s.b.omega, &s.b.theta})
    for (double x : *v)
      if (!std::isfinite(x)) return false;
  return std::isfinite(sys.kinetic_energy()) && std::isfinite(sys.elastic_energy());
}

// Relaxes until kinetic/elastic energy < tol (checked every 200 steps) or
// `cap` steps; returns the error of run(), if any.
struct RelaxResult {
  Status status;
  std::int64_t steps = 0;
  double ratio = INFINITY;
};
inline RelaxResult relax(System& sys, double tol, std::int64_t cap) {
  RelaxResult r;
  while (r.steps < cap) {
    r.status = sys.run(200);
    if (!r.status.ok()) return r;
    r.steps += 200;
    const double el = sys.elastic_energy();
    r.ratio = el > 0 ? sys.kinetic_energy() / el : (sys.kinetic_energy() == 0 ? 0.0 : INFINITY);
    if (r.ratio < tol) break;
  }
  return r;
}

inline double strain_centre(const System& sys) {
  double fb = 0, ft = 0;
  sample_height(sys, &fb, &ft);
  return 0.5 * (fb + ft);
}

// Stepwise uniaxial compression by `step` (strain from the initial height
// h0, as the protocol does) until eps_target, relaxing after each step.
// Checks at every state: no error, a finite state and measurement, and the
// elastic energy bounded by the work the pistons did (W = sum sigma_yy
// d_eps H0 W t with the relaxed post-step stress; the affine jump itself
// briefly loads the contacts above the relaxed stress and slip events drop
// it, hence the factor 2 margin; a blow-up exceeds it by decades); returns
// the states' measurements.
struct Compressed {
  std::vector<StateMeasure> states;
  std::vector<RelaxResult> relax;
  double work = 0;  // J, upper estimate of the pistons' work
  bool ok = true;
};
inline Compressed compress(System& sys, double eps_target, double step, double tol, std::int64_t cap) {
  Compressed c;
  MeasureParams mp;
  mp.h0 = sample_height(sys);
  const double t = 2.0 * sys.scene().r_av;
  const int n = static_cast<int>(std::lround(eps_target / step));
  for (int k = 0; k < n; ++k) {
    const double h = sample_height(sys);
    sys.strain_y(step * mp.h0 / h, strain_centre(sys));
    RelaxResult rr = relax(sys, tol, cap);
    c.relax.push_back(rr);
    EXPECT_TRUE(rr.status.ok()) << "state " << k << ": " << rr.status.ToString();
    if (!rr.status.ok()) {
      c.ok = false;
      return c;
    }
    EXPECT_TRUE(finite_state(sys)) << "state " << k;
    auto m = measure(sys, mp);
    EXPECT_TRUE(m.ok()) << m.status().ToString();
    if (!m.ok() || !finite_state(sys)) {
      c.ok = false;
      return c;
    }
    EXPECT_TRUE(finite_measure(*m)) << "state " << k;
    const double vol = sys.width() * m->height * t;
    c.work += std::max(0.0, m->sigma_yy) * step * mp.h0 / m->height * vol;
    EXPECT_LE(m->elastic, 2.0 * c.work) << "state " << k << ": elastic energy beyond the work done";
    c.states.push_back(std::move(m).value());
  }
  return c;
}

// Physical ranges of a relaxed, compressed 2D packing (docs/physics.md,
// Measurements), with a tolerance per quantity:
// - sigma_yy > 0, top and bottom pistons within 5% of their mean (a relaxed
//   sample is in force balance; 5% leaves room for the residual kinetic
//   energy of the relaxation tolerance),
// - 2 < Z < z_hi (default 6: isostatic frictional disks ~3, frictionless
//   ~4, a compressed disk packing at most the triangular lattice's 6;
//   clumps count member-pair contacts and get a larger bound),
// - 0 < porosity < 0.3, entropy in [0, ln bins], overlaps in [0, 0.5).
inline void expect_in_range(const StateMeasure& m, int bins, const std::string& what, double z_hi = 6.0) {
  EXPECT_GT(m.sigma_yy, 0.0) << what;
  EXPECT_NEAR(m.sigma_yy_top, m.sigma_yy_bottom, 0.05 * m.sigma_yy) << what;
  EXPECT_GT(m.coordination, 2.0) << what;
  EXPECT_LT(m.coordination, z_hi) << what;
  EXPECT_GT(m.porosity, 0.0) << what;
  EXPECT_LT(m.porosity, 0.3) << what;
  EXPECT_GE(m.entropy, 0.0) << what;
  EXPECT_LE(m.entropy, std::log(static_cast<double>(bins)) + 1e-12) << what;
  EXPECT_GE(m.overlap_mean, 0.0) << what;
  EXPECT_LT(m.overlap_max, 0.5) << what;
  EXPECT_GT(m.lw_yy, 0.0) << what;
  EXPECT_GT(m.lw_xx, 0.0) << what;
}

inline System build_or_die(const Scene& s) {
  auto r = System::build(s);
  if (!r.ok()) ADD_FAILURE() << r.status().ToString();
  return std::move(r).value();
}

// Energy held with the pistons at rest: a damped, relaxed packing must not
// gain energy. 1% covers the velocity-Verlet fluctuation of the sampled
// kinetic + elastic energy about the (conserved or decaying) shadow energy.
inline void expect_energy_bounded_at_rest(System& sys, std::int64_t steps, const std::string& what) {
  const double e0 = sys.kinetic_energy() + sys.elastic_energy();
  ASSERT_TRUE(std::isfinite(e0)) << what;
  for (std::int64_t k = 0; k < steps; k += 1000) {
    const Status st = sys.run(1000);
    ASSERT_TRUE(st.ok()) << what << ": " << st.ToString();
    const double e = sys.kinetic_energy() + sys.elastic_energy();
    ASSERT_TRUE(std::isfinite(e)) << what;
    EXPECT_LE(e, 1.01 * e0) << what << " after " << k + 1000 << " steps at rest";
  }
}

// The layout (positions, radii, groups) of a disk system, for re-composing
// the same geometry with another scene.
inline Layout layout_of(const System& sys) {
  const State& st = sys.state();
  Layout l;
  l.width = sys.width();
  for (std::size_t i = 0; i < st.p.size(); ++i)
    l.grains.push_back(GrainSpec{.x = st.p.x[i], .y = st.p.y[i], .r = st.p.r[i],
                                 .group = i < st.n_sample ? 0 : (i < st.n_bottom ? 1 : 2)});
  return l;
}

}  // namespace granlab::hard_cases
