#include "dem/entropy.h"
#include "dem/math_constants.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace granlab {
namespace {

constexpr double kDeg = kPi / 180.0;

// Adds every nearest-neighbour bond of a lattice patch, both orientations
// (i->j and j->i), as a contact normal computed from positions, so the
// normals carry the rounding a simulation's normals would.
void add_lattice_bonds(AngleHistogram& h, const std::vector<double>& x, const std::vector<double>& y,
                       double bond) {
  for (std::size_t i = 0; i < x.size(); ++i) {
    for (std::size_t j = 0; j < x.size(); ++j) {
      if (i == j) continue;
      const double dx = x[j] - x[i], dy = y[j] - y[i];
      const double d = std::hypot(dx, dy);
      if (std::abs(d - bond) < 1e-9 * bond) {
        ASSERT_TRUE(h.add_normal(dx / d, dy / d).ok());
      }
    }
  }
}

TEST(EntropyAngle, SignConventionAndFolding) {
  // Vertical normals, up or down, are phi = 0.
  EXPECT_EQ(*contact_angle_from_vertical(0.0, 1.0), 0.0);
  EXPECT_EQ(*contact_angle_from_vertical(0.0, -1.0), 0.0);
  // Upper end leaning towards +x: phi > 0; the same line pointing down too.
  EXPECT_NEAR(*contact_angle_from_vertical(std::sin(20 * kDeg), std::cos(20 * kDeg)), 20 * kDeg, 1e-15);
  EXPECT_NEAR(*contact_angle_from_vertical(-std::sin(20 * kDeg), -std::cos(20 * kDeg)), 20 * kDeg, 1e-15);
  EXPECT_NEAR(*contact_angle_from_vertical(-std::sin(20 * kDeg), std::cos(20 * kDeg)), -20 * kDeg, 1e-15);
  // Horizontal, either way: -pi/2, never +pi/2.
  EXPECT_EQ(*contact_angle_from_vertical(1.0, 0.0), -kPi / 2);
  EXPECT_EQ(*contact_angle_from_vertical(-1.0, 0.0), -kPi / 2);
  EXPECT_EQ(*contact_angle_from_vertical(-1.0, -0.0), -kPi / 2);
  // Just either side of horizontal: the two ends of the range.
  EXPECT_GT(*contact_angle_from_vertical(1.0, 1e-9), kPi / 2 - 2e-9);
  EXPECT_LT(*contact_angle_from_vertical(1.0, 1e-9), kPi / 2);
  EXPECT_LT(*contact_angle_from_vertical(1.0, -1e-9), -kPi / 2 + 2e-9);
  EXPECT_GE(*contact_angle_from_vertical(1.0, -1e-9), -kPi / 2);
  // Length does not matter.
  EXPECT_DOUBLE_EQ(*contact_angle_from_vertical(3.0, 4.0), *contact_angle_from_vertical(0.6, 0.8));
  // Range over many directions.
  for (int i = 0; i < 3600; ++i) {
    const double t = i * 0.1 * kDeg;
    const double phi = *contact_angle_from_vertical(std::cos(t), std::sin(t));
    EXPECT_GE(phi, -kPi / 2);
    EXPECT_LT(phi, kPi / 2);
  }
}

TEST(EntropyAngle, BadNormalsAreErrors) {
  EXPECT_EQ(contact_angle_from_vertical(0.0, 0.0).status().code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(contact_angle_from_vertical(NAN, 1.0).ok());
  EXPECT_FALSE(contact_angle_from_vertical(1.0, INFINITY).ok());
  auto h = AngleHistogram::make(36);
  ASSERT_TRUE(h.ok());
  EXPECT_FALSE(h->add_normal(0.0, 0.0).ok());
  EXPECT_FALSE(h->add_angle(NAN).ok());
  EXPECT_EQ(h->total(), 0u);
}

TEST(EntropyHistogram, BinEdges) {
  auto h = AngleHistogram::make(36);
  ASSERT_TRUE(h.ok());
  EXPECT_DOUBLE_EQ(h->bin_width(), 5 * kDeg);
  EXPECT_EQ(*h->bin_of(-kPi / 2), 0);
  EXPECT_EQ(*h->bin_of(kPi / 2), 0);  // same line as -pi/2
  EXPECT_EQ(*h->bin_of(0.0), 18);     // [0, 5 deg)
  EXPECT_EQ(*h->bin_of(-1e-6), 17);
  EXPECT_EQ(*h->bin_of(-1e-12), 18);  // within the 1e-9 bin-width snap of the edge
  EXPECT_EQ(*h->bin_of(4.9 * kDeg), 18);
  EXPECT_EQ(*h->bin_of(89.9 * kDeg), 35);
  EXPECT_EQ(*h->bin_of(30 * kDeg), 24);
  // An ulp below an edge counts in the bin above the edge.
  EXPECT_EQ(*h->bin_of(std::nextafter(30 * kDeg, 0.0)), 24);
  EXPECT_EQ(*h->bin_of(std::nextafter(-30 * kDeg, -1.0)), 12);
  EXPECT_EQ(*h->bin_of(std::nextafter(kPi / 2, 0.0)), 0);
  // Angles outside the range are folded modulo pi.
  EXPECT_EQ(*h->bin_of(kPi), 18);
  EXPECT_EQ(*h->bin_of(-kPi / 2 - 1 * kDeg), 35);
  EXPECT_EQ(AngleHistogram::make(0).status().code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(AngleHistogram::from_counts({}).ok());
}

TEST(EntropyShannon, UniformIsLnN) {
  for (int n : {1, 2, 3, 7, 36, 100, 1000}) {
    std::vector<std::uint64_t> c(static_cast<std::size_t>(n), 17);
    auto h = AngleHistogram::from_counts(c);
    ASSERT_TRUE(h.ok());
    auto s = shannon_entropy(*h);
    ASSERT_TRUE(s.ok());
    EXPECT_DOUBLE_EQ(*s, std::log(static_cast<double>(n))) << "n=" << n;
  }
}

TEST(EntropyShannon, SingleBinAndSinglePopulatedBinAreZero) {
  auto one = AngleHistogram::make(1);
  ASSERT_TRUE(one.ok());
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(one->add_angle(-1.5 + 0.03 * i).ok());
  EXPECT_EQ(one->counts()[0], 100u);
  EXPECT_EQ(*shannon_entropy(*one), 0.0);

  auto h = AngleHistogram::make(36);
  ASSERT_TRUE(h.ok());
  ASSERT_TRUE(h->add_angle(0.1, 42).ok());
  EXPECT_EQ(*shannon_entropy(*h), 0.0);
}

TEST(EntropyShannon, EmptyHistogramIsAnErrorNotNaN) {
  auto h = AngleHistogram::make(36);
  ASSERT_TRUE(h.ok());
  auto s = shannon_entropy(*h);
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kFailedPrecondition);
}

TEST(EntropyShannon, HandValueOfUnequalBins) {
  // P = (1/2, 1/4, 1/4): S = 1/2 ln 2 + 2 * 1/4 ln 4 = 1.5 ln 2.
  auto h = AngleHistogram::from_counts({2, 1, 0, 1});
  ASSERT_TRUE(h.ok());
  EXPECT_NEAR(*shannon_entropy(*h), 1.5 * std::log(2.0), 1e-15);
}

TEST(EntropyShannon, RejectsUnnormalisedOrNegative) {
  const std::vector<double> counts = {3.0, 1.0};
  EXPECT_EQ(shannon_entropy(counts).status().code(), StatusCode::kInvalidArgument);
  const std::vector<double> neg = {1.5, -0.5};
  EXPECT_FALSE(shannon_entropy(neg).ok());
  const std::vector<double> nan = {NAN, 1.0};
  EXPECT_FALSE(shannon_entropy(nan).ok());
  EXPECT_FALSE(shannon_entropy(std::vector<double>{}).ok());
}

TEST(EntropyLattice, TriangularLatticeWith36Bins) {
  // Bonds at 0, 60, 120 deg from x. As lines from the vertical:
  //   0 deg bond (horizontal) -> phi = +90 deg, folded to -90 -> bin 0 [-90, -85)
  //   60 deg bond             -> phi = +30 deg              -> bin 24 [30, 35)
  //   120 deg bond            -> phi = -30 deg              -> bin 12 [-30, -25)
  // Every bond of the patch has one of the three directions, each equally
  // often only in an infinite lattice; a hexagonal patch (a centre and its
  // rings) is symmetric under 60 deg rotation, so the three counts are equal
  // and S = ln 3 by hand.
  std::vector<double> x, y;
  const int rings = 4;
  for (int i = -rings; i <= rings; ++i) {
    for (int j = -rings; j <= rings; ++j) {
      const int k = -i - j;
      if (std::abs(k) > rings) continue;
      // Axial coordinates (i, j) -> Cartesian with unit spacing.
      x.push_back(i + 0.5 * j);
      y.push_back(j * std::sqrt(3.0) / 2.0);
    }
  }
  auto h = AngleHistogram::make(36);
  ASSERT_TRUE(h.ok());
  add_lattice_bonds(*h, x, y, 1.0);
  const auto& c = h->counts();
  ASSERT_GT(c[0], 0u);
  EXPECT_EQ(c[0], c[12]);
  EXPECT_EQ(c[0], c[24]);
  EXPECT_EQ(h->total(), c[0] + c[12] + c[24]);
  EXPECT_NEAR(*shannon_entropy(*h), std::log(3.0), 1e-15);
}

TEST(EntropyLattice, SquareLatticeAxisAlignedAndRotated) {
  // Axis-aligned: horizontal bonds -> bin 0 (-90), vertical -> bin 18 [0, 5).
  std::vector<double> x, y;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) {
      x.push_back(i);
      y.push_back(j);
    }
  auto h = AngleHistogram::make(36);
  ASSERT_TRUE(h.ok());
  add_lattice_bonds(*h, x, y, 1.0);
  EXPECT_EQ(h->counts()[0], h->counts()[18]);
  EXPECT_EQ(h->total(), 2 * h->counts()[0]);
  EXPECT_NEAR(*shannon_entropy(*h), std::log(2.0), 1e-15);

  // Rotated by 45 deg: bonds at 45 and 135 deg from x -> phi = +45 (bin 27)
  // and -45 (bin 9).
  std::vector<double> xr, yr;
  const double c45 = std::sqrt(0.5);
  for (std::size_t i = 0; i < x.size(); ++i) {
    xr.push_back(c45 * (x[i] - y[i]));
    yr.push_back(c45 * (x[i] + y[i]));
  }
  auto hr = AngleHistogram::make(36);
  ASSERT_TRUE(hr.ok());
  add_lattice_bonds(*hr, xr, yr, 1.0);
  EXPECT_GT(hr->counts()[27], 0u);
  EXPECT_EQ(hr->counts()[27], hr->counts()[9]);
  EXPECT_EQ(hr->total(), 2 * hr->counts()[9]);
  EXPECT_NEAR(*shannon_entropy(*hr), std::log(2.0), 1e-15);

  // With 4 bins of 45 deg the axis-aligned lattice fills bins 0 and 2.
  auto h4 = AngleHistogram::make(4);
  ASSERT_TRUE(h4.ok());
  add_lattice_bonds(*h4, x, y, 1.0);
  EXPECT_EQ(h4->counts()[1], 0u);
  EXPECT_EQ(h4->counts()[3], 0u);
  EXPECT_EQ(h4->counts()[0], h4->counts()[2]);
}

TEST(EntropyShannon, IsotropicSamplesApproachLnN) {
  // Evenly spaced directions fill the bins to within a count or two, so S is
  // ln N up to O((count difference / count)^2) and never above it.
  auto h = AngleHistogram::make(36);
  ASSERT_TRUE(h.ok());
  const int m = 200000;
  for (int i = 0; i < m; ++i) {
    const double t = 2 * kPi * (i + 0.5) / m;
    ASSERT_TRUE(h->add_normal(std::cos(t), std::sin(t)).ok());
  }
  const double s = *shannon_entropy(*h);
  EXPECT_LE(s, std::log(36.0) + 1e-15);
  EXPECT_GT(s, std::log(36.0) - 1e-6);
}

}  // namespace
}  // namespace granlab
