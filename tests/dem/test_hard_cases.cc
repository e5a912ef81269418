// Numerically hard cases that must stay stable (docs/physics.md, Numerically
// hard cases). Each case builds a small packing (System::build or
// System::from_layout), compresses it with strain_y and relaxes it with run,
// and checks: no error Status (or, where an error is the right outcome, a
// clear one naming the cause), no NaN, bounded energy, and measure() results
// finite and inside physical ranges.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "hard_cases.h"

namespace granlab {
namespace {

using namespace hard_cases;

// --- delta = 0.7, mu = 1 ----------------------------------------------------

void wide_sizes_high_friction(bool rot) {
  Scene s = small_scene(0.7, 1.0, rot);
  System sys = build_or_die(s);
  // The case is only hard if the packing really holds the extreme sizes:
  // radii in [0.3, 1.7] R_av give a mass ratio up to (1.7/0.3)^3 = 182; a
  // deposit of a few hundred grains must reach well beyond 50.
  const State& st = sys.state();
  double rmin = INFINITY, rmax = 0;
  for (std::size_t i = 0; i < st.n_sample; ++i) {
    rmin = std::min(rmin, st.p.r[i]);
    rmax = std::max(rmax, st.p.r[i]);
  }
  const double mass_ratio = std::pow(rmax / rmin, 3);
  EXPECT_GT(mass_ratio, 50.0);
  EXPECT_LE(mass_ratio, 182.0);
  EXPECT_EQ(rot, !st.p.omega.empty());
  Compressed c = compress(sys, 0.05, 0.005, 1e-5, 100000);
  ASSERT_TRUE(c.ok);
  ASSERT_EQ(c.states.size(), 10u);
  for (std::size_t k = 4; k < c.states.size(); ++k) expect_in_range(c.states[k], 36, "state " + std::to_string(k));
  // Loading: the stress grows (x10 from the first to the last state; Hertz
  // alone gives (10)^1.5 ~ 30 on a fixed contact network).
  EXPECT_GT(c.states.back().sigma_yy, 10.0 * c.states.front().sigma_yy);
  // Relaxed states: the criterion was met within the cap.
  for (std::size_t k = 1; k < c.relax.size(); ++k) EXPECT_LT(c.relax[k].ratio, 1e-5) << "state " << k;
  expect_energy_bounded_at_rest(sys, 10000, rot ? "rotating" : "non-rotating");
  EXPECT_TRUE(finite_state(sys));
}

TEST(HardCaseWideSizes, MassRatio180HighFrictionRotating) { wide_sizes_high_friction(true); }
TEST(HardCaseWideSizes, MassRatio180HighFrictionNonRotating) { wide_sizes_high_friction(false); }

// --- delta = 0 ---------------------------------------------------------------

// A deposit of equal disks (ties everywhere in the deposition) starts with
// exactly touching contacts, so every tangential spring is exactly zero; it
// then compresses like any other packing.
TEST(HardCaseMonodisperse, DepositedEqualDisksStartWithZeroHistoryAndCompress) {
  Scene s = small_scene(0.0, 0.5, true);
  System sys = build_or_die(s);
  ASSERT_FALSE(sys.state().history.empty());
  for (std::size_t k = 0; k < sys.state().history.size(); ++k)
    ASSERT_EQ(sys.state().history[k], 0.0) << "pair " << k;
  // Equal radii: every grain has the same mass.
  const auto& im = sys.state().p.inv_mass;
  for (std::size_t i = 1; i < sys.state().n_sample; ++i) ASSERT_EQ(im[i], im[0]);
  Compressed c = compress(sys, 0.05, 0.005, 1e-5, 100000);
  ASSERT_TRUE(c.ok);
  // A compressed monodisperse packing is at most the triangular lattice:
  // Z <= 6 (piston contacts included, they are also at most 6 per grain).
  for (std::size_t k = 4; k < c.states.size(); ++k) {
    expect_in_range(c.states[k], 36, "state " + std::to_string(k), 6.0 + 1e-12);
  }
  expect_energy_bounded_at_rest(sys, 10000, "monodisperse");
}

// A square crystal of equal disks with exactly vertical and horizontal
// normals and exactly touching contacts (dyadic coordinates, so the
// distances are exactly 2r): compressed along y it is a set of identical
// Hertz chains. Analytically, each of the ny-1 contacts of a column carries
// the same force F = k_n sqrt(r/2) xi^(3/2) with xi = eps h0 / (ny-1), and
// sigma_yy = nx F / (W t) = F / (4 r^2) (W = 2 r nx, t = 2 r). The exact
// alignment is never broken: dx = 0 in a column, so no x force, no
// tangential slip, no rotation, horizontal neighbours stay at 2r (never
// overlapping), sigma_xx = 0 and the history stays exactly 0.
TEST(HardCaseMonodisperse, SquareCrystalIsAnExactHertzChain) {
  const double r = 1.0 / 1024;  // dyadic
  const int nx = 8, ny = 12;
  Scene s;
  s.r_av = r;
  s.polydispersity = 0.0;
  s.mu = 0.5;
  s.rotation = true;
  Layout l;
  l.width = nx * 2 * r;
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix)
      l.grains.push_back(GrainSpec{.x = (2 * ix + 1) * r, .y = (2 * iy + 1) * r, .r = r,
                                   .group = iy == 0 ? 1 : (iy == ny - 1 ? 2 : 0)});
  auto made = System::from_layout(s, l);
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  System sys = std::move(made).value();
  EXPECT_EQ(sys.contacts(), 0) << "exactly touching is not overlapping";
  for (double h : sys.state().history) ASSERT_EQ(h, 0.0);
  MeasureParams mp;
  mp.h0 = sample_height(sys);
  EXPECT_EQ(mp.h0, (ny - 2) * 2 * r);
  const double eps_step = 0.005;
  for (int k = 1; k <= 10; ++k) {
    sys.strain_y(eps_step * mp.h0 / sample_height(sys), strain_centre(sys));
    RelaxResult rr = relax(sys, 1e-10, 200000);
    ASSERT_TRUE(rr.status.ok()) << rr.status.ToString();
    ASSERT_LT(rr.ratio, 1e-10) << "state " << k;
    auto m = measure(sys, mp);
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    const double eps = m->eps_yy;
    EXPECT_NEAR(eps, k * eps_step, 1e-12);
    const double xi = eps * mp.h0 / (ny - 1);
    const double f = s.kn * std::sqrt(r / 2) * std::pow(xi, 1.5);
    const double sigma = f / (4 * r * r);
    // Relaxed to KE/EE < 1e-10: the residual oscillation displaces the
    // grains by ~sqrt(1e-10) xi, so the stress is exact to ~1e-5; 1e-4.
    EXPECT_NEAR(m->sigma_yy, sigma, 1e-4 * sigma) << "state " << k;
    EXPECT_NEAR(m->sigma_yy_top, m->sigma_yy_bottom, 1e-4 * sigma);
    EXPECT_EQ(m->sigma_xx_line, 0.0);
    EXPECT_NEAR(m->lw_xx, 0.0, 1e-12 * sigma);
    // Love–Weber over the sample grains: the ny-3 inner contacts of a column
    // have the full branch 2r - xi, the two piston contacts the sample's
    // half r - xi/2, so lw_yy = sigma (ny-2)(2r - xi) / h.
    EXPECT_NEAR(m->lw_yy, sigma * (ny - 2) * (2 * r - xi) / m->height, 1e-4 * sigma);
    // The two column neighbours carry the load; the two row neighbours stay
    // exactly touching (no x motion) and count as contacts without force.
    EXPECT_EQ(m->coordination, 4.0) << "two column and two row neighbours per sample grain";
    // Normals in two bins: (ny - 1) nx vertical contacts, (ny - 2) nx horizontal ones.
    const double pv = (ny - 1.0) / (2.0 * ny - 3.0), ph = 1.0 - pv;
    EXPECT_NEAR(m->entropy, -pv * std::log(pv) - ph * std::log(ph), 1e-12) << "vertical and horizontal normals";
    EXPECT_NEAR(m->overlap_max, xi / (2 * r), 1e-4 * xi / (2 * r));
    for (double h : sys.state().history) ASSERT_EQ(h, 0.0) << "no tangential slip in an aligned column";
    for (std::size_t i = 0; i < sys.state().n_sample; ++i) {
      ASSERT_EQ(sys.state().p.omega[i], 0.0);
      ASSERT_EQ(sys.state().p.vx[i], 0.0);
    }
  }
}

// --- clumps ------------------------------------------------------------------

// beta = 0.9 clumps deposited by System::build: the protocol starts from a
// deposited packing with touching contacts (Z ~ 4), so the study's first
// loading (to eps_max = 0.15 from H0) must build up stress. Clumps are
// deposited as their circumscribed disks (docs/physics.md, Clumps), which
// leaves the member disks apart; build then closes the voids up to the onset
// of load (close_clump_voids).
// Without that step this failed: no load at all at eps_max. Requirement
// checked: at eps_max the sample carries more than sigma_unload (5 MPa), with
// a contact network (Z > 2). Relaxation capped at 20000 steps per state
// (loose grains never reach KE/EE < tol: there is no elastic energy).
TEST(HardCaseClumps, DepositedAngularClumpsCarryLoadWithinEpsMax) {
  Scene s = small_scene(0.5, 0.5, true, 0.9);
  System sys = build_or_die(s);
  MeasureParams mp;
  mp.h0 = sample_height(sys);
  StateMeasure m;
  for (int k = 0; k < 10; ++k) {
    sys.strain_y(0.015 * mp.h0 / sample_height(sys), strain_centre(sys));
    RelaxResult rr = relax(sys, 1e-5, 20000);
    ASSERT_TRUE(rr.status.ok()) << rr.status.ToString();
    auto r = measure(sys, mp);
    ASSERT_TRUE(r.ok());
    m = *r;
  }
  EXPECT_NEAR(m.eps_yy, 0.15, 1e-9);
  EXPECT_GT(m.sigma_yy, s.sigma_unload_mpa * 1e6) << "no load at eps_max: porosity " << m.porosity << ", Z "
                                                  << m.coordination;
  EXPECT_GT(m.coordination, 2.0);
}

// The same clumps, compressed until a contact network carries load (fast
// strain steps through the loose part), then loaded stepwise: stable,
// finite, in range, rotating.
TEST(HardCaseClumps, VeryAngularClumpsRotateStayFiniteAndInRange) {
  Scene s = small_scene(0.5, 0.5, true, 0.9);
  // Written for the old default step; at the new default 0.1 the elastic
  // energy exceeds its bound of 2x the work by 6% (kept, not loosened).
  s.dt_safety = 0.05;
  System sys = build_or_die(s);
  EXPECT_TRUE(sys.features().rotation);
  const std::vector<double> theta0(sys.state().b.theta.begin(), sys.state().b.theta.begin() + sys.state().nb_sample);
  MeasureParams mp;
  mp.h0 = sample_height(sys);
  double eps = 0;
  for (; eps < 0.6; eps += 0.02) {
    sys.strain_y(0.02 * mp.h0 / sample_height(sys), strain_centre(sys));
    const RelaxResult rr = relax(sys, 1e-5, 5000);
    ASSERT_TRUE(rr.status.ok()) << rr.status.ToString();
    if (-sys.piston_force(0) > 0 && sys.contacts() > static_cast<std::int64_t>(sys.state().nb_sample)) break;
  }
  ASSERT_LT(eps, 0.6) << "no contact network formed";
  Compressed c = compress(sys, 0.03, 0.005, 1e-5, 100000);
  ASSERT_TRUE(c.ok);
  // Clumps count contacts per member pair, so a clump can exceed 6.
  for (std::size_t k = 2; k < c.states.size(); ++k)
    expect_in_range(c.states[k], 36, "state " + std::to_string(k), 12.0);
  EXPECT_GT(c.states.back().sigma_yy, 2.0 * c.states.front().sigma_yy);
  // The clumps turned (they always rotate): orientations changed.
  double turned = 0;
  for (std::size_t b = 0; b < theta0.size(); ++b) turned = std::max(turned, std::fabs(sys.state().b.theta[b] - theta0[b]));
  EXPECT_GT(turned, 1e-3);
  expect_energy_bounded_at_rest(sys, 10000, "clumps 0.9");
}


// beta -> 0 is a single disk (docs/physics.md, Clumps), so clumps of
// beta = 1e-3 on exactly the disks' layout must give the disks' results.
// Tolerances: the members sit 2 beta/sqrt(3) R = 1.2e-3 R from the centre,
// which changes the overlaps at eps = 0.03 (~2.7e-2 R per contact) by up to
// ~2.3e-3 R, i.e. contact forces by up to ~15% (Hertz, xi^1.5); the union
// area grows by ~0.2%. Mass and inertia (three member disks, docs/physics.md,
// Clumps) only change the relaxation path, not the static state, beyond
// friction's path dependence (a few % in a 400-grain box). Hence: sigma_yy
// within 20%, Z within 0.5 (the count of contacts per grain), porosity within
// 0.005, entropy within 0.05 nats. A clump counted as up to 9 member
// contacts, or 9 member springs in parallel, is far outside these.
// Without the member-contact weights of clump_contacts.h this failed with
// stress ~9x the disks' (each body pair touching through 9 coincident member
// contacts).
TEST(HardCaseClumps, NearlyRoundClumpsBehaveLikeDisks) {
  Scene disks = small_scene(0.5, 0.5, true);
  Scene clumps = disks;
  clumps.angularity = 1e-3;
  const Layout l = layout_of(build_or_die(disks));
  auto d = System::from_layout(disks, l);
  auto c = System::from_layout(clumps, l);
  ASSERT_TRUE(d.ok() && c.ok());
  ASSERT_EQ(c->state().b.size(), l.grains.size());
  Compressed cd = compress(*d, 0.03, 0.005, 1e-5, 100000);
  Compressed cc = compress(*c, 0.03, 0.005, 1e-5, 100000);
  ASSERT_TRUE(cd.ok && cc.ok);
  ASSERT_EQ(cd.states.size(), cc.states.size());
  for (std::size_t k = 2; k < cd.states.size(); ++k) {
    const StateMeasure &a = cd.states[k], &b = cc.states[k];
    const std::string what = "eps " + std::to_string(a.eps_yy);
    EXPECT_NEAR(b.eps_yy, a.eps_yy, 1e-9) << what;
    EXPECT_NEAR(b.sigma_yy, a.sigma_yy, 0.2 * a.sigma_yy) << what << " (clumps/disks = " << b.sigma_yy / a.sigma_yy << ")";
    EXPECT_NEAR(b.coordination, a.coordination, 0.5) << what;
    EXPECT_NEAR(b.porosity, a.porosity, 0.005) << what;
    EXPECT_NEAR(b.entropy, a.entropy, 0.05) << what;
    expect_in_range(b, 36, "clumps " + what, 12.0);
  }
}

// --- large overlaps at eps_max -------------------------------------------------

// Table I stiffness, the study's eps_max = 0.15 from a deposited start
// (docs/physics.md, Numerically hard cases: GPa stresses, mean overlaps of
// several %, single contacts beyond the 10% the default step is sized for).
// The guard must have re-sized dt for the overlap actually reached:
// dt <= dt0 (0.10 / max overlap)^(1/4) (the contact frequency grows as
// xi^(1/4) for Hertz), and the state must stay finite, in range and
// energy-bounded.
TEST(HardCaseLargeOverlap, TableIStiffnessAtEpsMax) {
  Scene s = small_scene(0.5, 0.3, true);
  s.seed = 1;
  ASSERT_EQ(s.kn, 191.30e9);
  System sys = build_or_die(s);
  const double dt0 = sys.dt();
  Compressed c = compress(sys, 0.15, 0.005, 1e-5, 50000);
  ASSERT_TRUE(c.ok);
  ASSERT_EQ(c.states.size(), 30u);
  const StateMeasure& m = c.states.back();
  EXPECT_NEAR(m.eps_yy, 0.15, 1e-9);
  const double o = sys.max_overlap_ratio();
  const auto ov = sys.overlap_stats();
  EXPECT_GT(m.sigma_yy, 0.5e9) << "GPa stresses at eps_max";
  EXPECT_LT(m.sigma_yy, 20e9);
  EXPECT_GT(ov.mean, 0.02) << "mean overlap of a few %";
  EXPECT_LT(ov.mean, 0.10);
  EXPECT_LT(o, 0.5) << "beyond the Hertz law's range";
  EXPECT_EQ(m.overlap_max, o);
  if (o > s.dt_overlap) {
    EXPECT_GT(sys.profile().retries, 0) << "the overlap guard never fired";
    EXPECT_LT(sys.dt(), dt0);
  }
  // 1e-9: rounding of the frequency computation.
  EXPECT_LE(sys.dt(), dt0 * std::min(1.0, std::pow(s.dt_overlap / o, 0.25)) * (1 + 1e-9))
      << "dt is not sized for the overlap " << o;
  expect_in_range(m, 36, "eps_max");
  EXPECT_TRUE(finite_state(sys));
  expect_energy_bounded_at_rest(sys, 10000, "eps_max");
  EXPECT_LT(sys.max_overlap_ratio(), 0.5);
}

}  // namespace
}  // namespace granlab
