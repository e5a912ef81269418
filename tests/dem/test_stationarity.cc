// The limit-cycle rule (dem/stationarity.h) on synthetic cycle series: a
// steady drift with one quiet cycle in it is not stationary (the old
// previous-cycle test called it so), a converged series is, and the drift
// per cycle of a straight line is its slope over its mean.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "dem/stationarity.h"

namespace granlab {
namespace {

// mu_M drifting +0.8% per cycle, porosity and Z flat, with one quiet cycle
// (cycle 9 repeats 99.8% of the step, as in the study's mu 0.3 job).
std::vector<CycleLevels> drifting_with_a_quiet_cycle() {
  std::vector<CycleLevels> h;
  double mu = 0.55;
  for (int c = 1; c <= 15; ++c) {
    mu *= (c == 9) ? 1.002 : 1.008;
    h.push_back({mu, 0.05, 4.7});
  }
  return h;
}

TEST(Stationarity, OneQuietCycleInASteadyDriftIsNotStationary) {
  const auto h = drifting_with_a_quiet_cycle();
  const StationarityRule rule;
  // The previous-cycle test would have passed at cycle 9: a 0.2% change.
  EXPECT_LT(std::fabs(h[8].mu_m / h[7].mu_m - 1), rule.mu_tol);
  for (std::size_t n = 1; n <= h.size(); ++n)
    EXPECT_FALSE(stationary(std::span(h).first(n), rule)) << "after cycle " << n;
  const CycleDrift d = drift_per_cycle(h, rule.window);
  ASSERT_TRUE(d.mu_m.has_value());
  EXPECT_NEAR(*d.mu_m, 0.008, 0.0005);
  EXPECT_NEAR(*d.porosity, 0.0, 1e-15);
}

TEST(Stationarity, AConvergedSeriesIsStationaryOnceTheWindowIsFull) {
  // Settling exponentially, then scatter of +-0.1% around the level.
  std::vector<CycleLevels> h;
  const double wiggle[] = {0.001, -0.001, 0.0005, -0.0005, 0.0};
  for (int c = 1; c <= 15; ++c) {
    const double settle = std::exp(-c);
    h.push_back({0.6 * (1 - 0.3 * settle + 0.1 * wiggle[c % 5]), 0.05 * (1 + settle), 4.7 * (1 - 0.05 * settle)});
  }
  const StationarityRule rule;
  int first = 0;
  for (std::size_t n = 1; n <= h.size() && !first; ++n)
    if (stationary(std::span(h).first(n), rule)) first = static_cast<int>(n);
  ASSERT_GT(first, 0);
  EXPECT_GE(first, rule.window);  // never before the window is full
  EXPECT_LE(first, 12);
  for (std::size_t n = first; n <= h.size(); ++n) EXPECT_TRUE(stationary(std::span(h).first(n), rule));
}

TEST(Stationarity, DriftOfAStraightLineIsItsSlopeOverItsMean) {
  std::vector<CycleLevels> h;
  for (int c = 0; c < 8; ++c) h.push_back({1.0 + 0.01 * c, 0.1 - 0.001 * c, 5.0});
  const CycleDrift d = drift_per_cycle(h, 5);  // the last 5: mu 1.03..1.07, mean 1.05
  EXPECT_NEAR(*d.mu_m, 0.01 / 1.05, 1e-14);
  EXPECT_NEAR(*d.porosity, -0.001 / 0.095, 1e-14);
  EXPECT_NEAR(*d.coordination, 0.0, 1e-15);
  EXPECT_FALSE(drift_per_cycle(std::span(h).first(1), 5).mu_m.has_value());
  EXPECT_NEAR(*drift_per_cycle(std::span(h).first(2), 5).mu_m, 0.01 / 1.005, 1e-14);
}

TEST(Stationarity, ScatterBeyondTheToleranceIsNotStationaryEvenWithoutTrend) {
  // No trend at all, but Z alternates by +-0.3% (tolerance 0.2%).
  std::vector<CycleLevels> h;
  for (int c = 0; c < 10; ++c) h.push_back({0.6, 0.05, 4.7 * (c % 2 ? 1.003 : 0.997)});
  EXPECT_FALSE(stationary(h, StationarityRule{}));
  StationarityRule loose;
  loose.z_tol = 0.01;
  EXPECT_TRUE(stationary(h, loose));
}

}  // namespace
}  // namespace granlab
