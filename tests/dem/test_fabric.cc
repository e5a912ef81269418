// Fabric and force anisotropies (dem/fabric.h) against analytic cases, and
// the stress-force-fabric relation on a real relaxed packing.
#include <gtest/gtest.h>

#include <cmath>

#include "dem/fabric.h"
#include "dem/measure.h"
#include "dem/protocol.h"
#include "test_helpers.h"

namespace granlab {
namespace {

constexpr double kDeg = kPi / 180;

// One contact per bin centre of 36 bins over [0, pi), with fn, ft, l given
// as functions of the angle.
template <class Fn, class Ft, class L>
Fabric at_bin_centres(Fn fn, Ft ft, L l, double mu = 1.0) {
  FabricAccumulator acc(36, mu);
  for (int b = 0; b < 36; ++b) {
    const double th = kPi * (b + 0.5) / 36;
    // Half the contacts seen from the other grain: n and -n are one direction.
    const double s = b % 2 ? -1.0 : 1.0;
    acc.add(s * std::cos(th), s * std::sin(th), fn(th), ft(th), l(th));
  }
  return acc.finish();
}

TEST(Fabric, KnownNormalsGiveTheExactContactAnisotropy) {
  FabricAccumulator acc(36, 0.5);
  // Three vertical contacts, one horizontal: <cos 2theta> = -1/2, so a_c = 1 along y.
  for (int i = 0; i < 3; ++i) acc.add(0, i == 1 ? -1 : 1, 1, 0, 1);
  acc.add(1, 0, 1, 0, 1);
  Fabric f = acc.finish();
  EXPECT_NEAR(f.contact.a, 1.0, 1e-14);
  EXPECT_NEAR(f.contact.theta, 90 * kDeg, 1e-14);
  EXPECT_NEAR(f.contact.along_y(), 1.0, 1e-14);
  // Weights count as contacts: weight 3 on one vertical contact is the same.
  FabricAccumulator w(36, 0.5);
  w.add(0, 1, 1, 0, 1, 3.0);
  w.add(-1, 0, 1, 0, 1, 1.0);
  EXPECT_NEAR(w.finish().contact.a, 1.0, 1e-14);
  // An oblique fabric: normals at 30 degrees only: a_c = 2, theta_c = 30 degrees.
  FabricAccumulator o(36, 0.5);
  o.add(std::cos(30 * kDeg), std::sin(30 * kDeg), 1, 0, 1);
  Fabric fo = o.finish();
  EXPECT_NEAR(fo.contact.a, 2.0, 1e-14);
  EXPECT_NEAR(fo.contact.theta, 30 * kDeg, 1e-14);
}

TEST(Fabric, ATriangularLatticeIsIsotropic) {
  FabricAccumulator acc(36, 0.5);
  for (int k = 0; k < 3; ++k) acc.add(std::cos(k * kPi / 3), std::sin(k * kPi / 3), 1, 0, 1);
  Fabric f = acc.finish();
  EXPECT_NEAR(f.contact.a, 0.0, 1e-15);
  EXPECT_NEAR(f.sff_q_over_p, 0.0, 1e-15);
}

TEST(Fabric, HarmonicForceAndBranchFieldsGiveTheirAmplitudesAndDirections) {
  const double f0 = 2.0, an = 0.3, thn = 80 * kDeg, at = 0.2, tht = 100 * kDeg, l0 = 1e-3, al = 0.05, thl = 10 * kDeg;
  Fabric f = at_bin_centres([&](double th) { return f0 * (1 + an * std::cos(2 * (th - thn))); },
                            [&](double th) { return -f0 * at * std::sin(2 * (th - tht)); },
                            [&](double th) { return l0 * (1 + al * std::cos(2 * (th - thl))); });
  EXPECT_NEAR(f.contact.a, 0.0, 1e-14);  // uniform normals
  EXPECT_NEAR(f.normal_force.a, an, 1e-12);
  EXPECT_NEAR(f.normal_force.theta, thn, 1e-12);
  EXPECT_NEAR(f.tangential_force.a, at, 1e-12);
  EXPECT_NEAR(f.tangential_force.theta, tht, 1e-12);
  EXPECT_NEAR(f.branch.a, al, 1e-12);
  EXPECT_NEAR(f.branch.theta, thl, 1e-12);
  const double sff = 0.5 * (an * std::cos(2 * (thn - kPi / 2)) + at * std::cos(2 * (tht - kPi / 2)) +
                            al * std::cos(2 * (thl - kPi / 2)));
  EXPECT_NEAR(f.sff_q_over_p, sff, 1e-12);
  EXPECT_NEAR(f.mean_fn, f0, 1e-12);
}

TEST(Fabric, SlidingStrongNetworkAndForceDistribution) {
  FabricAccumulator acc(36, 0.5);
  acc.add(1, 0, 1.0, 0.5, 1.0);          // |ft| = mu fn: sliding
  acc.add(0, 1, 1.0, -0.5 * (1 - 1e-12), 1.0);  // within the 1e-9 tolerance: sliding
  acc.add(0, 1, 4.0, 1.0, 1.0);          // |ft| = mu fn / 2: sticking
  Fabric f = acc.finish();
  EXPECT_NEAR(f.sliding_fraction, 2.0 / 3.0, 1e-15);
  EXPECT_NEAR(f.mean_fn, 2.0, 1e-15);
  EXPECT_NEAR(f.strong_share, 4.0 / 6.0, 1e-15);  // only fn = 4 is above <fn>
  ASSERT_EQ(f.fn_hist.size(), static_cast<std::size_t>(Fabric::kFnBins));
  EXPECT_EQ(f.fn_hist[2], 2.0);   // fn/<fn> = 0.5
  EXPECT_EQ(f.fn_hist[10], 1.0);  // fn/<fn> = 2
  EXPECT_EQ(f.fn_overflow, 0.0);
  EXPECT_EQ(FabricAccumulator(36, 0.5).finish().contacts, 0.0);  // no contact: zeros, no NaN
}

// The relation is first order in the anisotropies and ignores the pistons'
// contacts and the branch-force correlation: on a loaded packing the
// estimate and the Love-Weber q/p agree to a few hundredths.
TEST(Fabric, TheStressForceFabricEstimateFollowsTheMeasuredStressRatio) {
  for (bool rotation : {false, true}) {
    Scene s = testing::small_box(30, 60, 0.5, rotation, 0.0);
    s.cycles = 1;
    auto pr = Protocol::create(s);
    ASSERT_TRUE(pr.ok()) << pr.status().ToString();
    struct Obs : ProtocolObserver {
      std::vector<StateRecord> loaded;
      void on_state(const StateRecord& r) override {
        if (r.phase == Phase::kLoad && r.m.eps_yy > 0.02) loaded.push_back(r);
      }
      bool should_stop() override { return loaded.size() >= 3; }
    } obs;
    ASSERT_TRUE(pr->run(obs).ok());
    ASSERT_FALSE(obs.loaded.empty());
    for (const StateRecord& r : obs.loaded) {
      const StateMeasure& m = r.m;
      const double qp = (m.lw_yy - m.lw_xx) / (m.lw_yy + m.lw_xx);
      std::printf("rotation %d eps %.4f: q/p %.4f, SFF %.4f (a_c %.3f, a_n %.3f, a_t %.3f, a_l %.3f), sliding %.3f, "
                  "Z_m %.3f\n",
                  rotation, m.eps_yy, qp, m.fabric.sff_q_over_p, m.fabric.contact.a, m.fabric.normal_force.a,
                  m.fabric.tangential_force.a, m.fabric.branch.a, m.fabric.sliding_fraction,
                  m.mechanical_coordination);
      EXPECT_GT(qp, 0.1);  // loaded: the vertical stress is the major one
      EXPECT_NEAR(m.fabric.sff_q_over_p, qp, 0.05);
      EXPECT_NEAR(m.fabric.contact.theta, kPi / 2, 20 * kDeg);  // contacts gather along the load
      EXPECT_GE(m.mechanical_coordination, m.coordination - 1e-12);  // Z_m leaves out rattlers' few contacts
    }
  }
}

}  // namespace
}  // namespace granlab
