#include "dem/sliding_theory.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "dem/math_constants.h"

namespace granlab {
namespace {

constexpr double kDeg = kPi / 180.0;

std::vector<double> uniform(int n) { return std::vector<double>(static_cast<std::size_t>(n), 1.0 / n); }

double edge(int k, int n) { return -kPi / 2 + k * kPi / n; }

// Uniform P = 1/pi on [-pi/2, pi/2), by hand:
//   <mu_M> = (1/pi) int_{phi_min}^{U} tan(2/3 (phi_max - phi)) dphi.
// Substituting u = 2/3 (phi_max - phi), dphi = -(3/2) du:
//   = (3/(2 pi)) int_{u(U)}^{u(phi_min)} tan u du
//   = (3/(2 pi)) [-ln cos u]_{u(U)}^{u(phi_min)}
//   = (3/(2 pi)) (ln cos(2/3 (phi_max - U)) - ln cos(2/3 (phi_max - phi_min))),
// with U = min(phi_max, pi/2); for mu <= 1, U = phi_max and the first log is 0.
// (The implementation integrates with the sin form of the antiderivative, so
// this is an independent check of it as well as of the bin bookkeeping.)
double uniform_closed_form(double mu, double phi_min) {
  const double phi_max = std::atan(mu) + kPi / 4;
  const double u_top = std::min(phi_max, kPi / 2);
  return 1.5 / kPi * (std::log(std::cos(2.0 / 3.0 * (phi_max - u_top))) -
                      std::log(std::cos(2.0 / 3.0 * (phi_max - phi_min))));
}

// Composite Simpson over each bin of the piecewise-constant density,
// directly on the study's integrand; independent of the antiderivative.
double simpson_theory(double mu, const std::vector<double>& p, double phi_min) {
  const double phi_m = std::atan(mu), phi_max = phi_m + kPi / 4;
  const int n = static_cast<int>(p.size());
  const double w = kPi / n;
  auto g = [&](double phi) { return std::tan(2.0 / 3.0 * (phi_m - phi + kPi / 4)); };
  double total = 0.0;
  for (int k = 0; k < n; ++k) {
    const double a = std::max(edge(k, n), phi_min), b = std::min(edge(k + 1, n), std::min(phi_max, kPi / 2));
    if (!(a < b) || p[static_cast<std::size_t>(k)] == 0.0) continue;
    const int m = 2000;  // even
    const double h = (b - a) / m;
    double s = g(a) + g(b);
    for (int i = 1; i < m; ++i) s += (i % 2 ? 4.0 : 2.0) * g(a + i * h);
    total += p[static_cast<std::size_t>(k)] / w * s * h / 3.0;
  }
  return total;
}

// A lumpy, asymmetric distribution with every bin populated.
std::vector<double> lumpy(int n) {
  std::vector<double> p;
  double sum = 0.0;
  for (int k = 0; k < n; ++k) {
    const double c = edge(k, n) + 0.5 * kPi / n;
    p.push_back(1.0 + 0.8 * std::cos(2 * c) + 0.3 * std::sin(3 * c) + 0.05 * (k % 3));
    sum += p.back();
  }
  for (double& v : p) v /= sum;
  return p;
}

TEST(SlidingTheory, Limits) {
  auto l = sliding_theory_limits(0.5);
  ASSERT_TRUE(l.ok());
  EXPECT_DOUBLE_EQ(l->phi_m, std::atan(0.5));
  EXPECT_DOUBLE_EQ(l->phi_max, std::atan(0.5) + kPi / 4);
  EXPECT_DOUBLE_EQ(l->phi_singular, std::atan(0.5) - kPi / 2);
  EXPECT_DOUBLE_EQ(l->upper, l->phi_max);
  auto big = sliding_theory_limits(2.0);  // phi_max > 90 deg: clipped
  ASSERT_TRUE(big.ok());
  EXPECT_GT(big->phi_max, kPi / 2);
  EXPECT_EQ(big->upper, kPi / 2);
  EXPECT_FALSE(sliding_theory_limits(-0.1).ok());
  EXPECT_FALSE(sliding_theory_limits(NAN).ok());
}

TEST(SlidingTheory, UniformDensityMatchesClosedForm) {
  for (int n : {1, 4, 36, 90}) {
    for (double mu : {0.0, 0.1, 0.5, 1.0, 2.0}) {
      const double phi_s = std::atan(mu) - kPi / 2;
      const double top = std::min(std::atan(mu) + kPi / 4, kPi / 2);
      for (double t : {1e-6, 0.01, 0.3, 0.5, 0.77, 0.99, 1.0}) {
        const double phi_min = phi_s + t * (top - phi_s);
        auto v = sliding_theory(mu, uniform(n), phi_min);
        ASSERT_TRUE(v.ok()) << v.status().ToString();
        const double ref = uniform_closed_form(mu, phi_min);
        // The cos form is the ill-conditioned one next to the pole: its
        // argument, near pi/2, carries an absolute rounding ~2e-16, i.e. a
        // relative error 2e-16 / cos in cos and (3/(2 pi)) of that in ref.
        const double cos_ref = std::cos(2.0 / 3.0 * (std::atan(mu) + kPi / 4 - phi_min));
        const double tol = 1e-12 * std::max(1.0, std::abs(ref)) + 1e-15 / cos_ref;
        EXPECT_NEAR(*v, ref, tol) << "n=" << n << " mu=" << mu << " t=" << t;
      }
    }
  }
  // A hand value: mu = 1 (phi_m = 45 deg, phi_max = 90 deg), phi_min = 0:
  // (3/(2 pi)) (-ln cos 60 deg) = (3/(2 pi)) ln 2.
  EXPECT_NEAR(*sliding_theory(1.0, uniform(36), 0.0), 1.5 / kPi * std::log(2.0), 1e-14);
  // phi_min = upper: empty interval.
  EXPECT_EQ(*sliding_theory(0.5, uniform(36), std::atan(0.5) + kPi / 4), 0.0);
}

TEST(SlidingTheory, NonUniformDensityMatchesQuadrature) {
  const auto p = lumpy(36);
  for (double mu : {0.1, 0.4, 1.0, 1.5}) {
    const double phi_s = std::atan(mu) - kPi / 2;
    for (double phi_min : {phi_s + 0.05, -0.3, 0.0, 0.2 + 1e-3, 0.6}) {
      if (phi_min <= phi_s) continue;
      auto v = sliding_theory(mu, p, phi_min);
      ASSERT_TRUE(v.ok());
      const double ref = simpson_theory(mu, p, phi_min);
      EXPECT_NEAR(*v, ref, 1e-10 * std::max(1.0, ref)) << "mu=" << mu << " phi_min=" << phi_min;
    }
  }
}

TEST(SlidingTheory, MonotoneAndDivergentAtThePole) {
  const auto p = lumpy(36);
  const double mu = 0.5, phi_s = std::atan(mu) - kPi / 2, top = std::atan(mu) + kPi / 4;
  double prev = 1e300;
  for (int i = 1; i <= 200; ++i) {
    const double phi_min = phi_s + (top - phi_s) * i / 200.0;
    const double v = *sliding_theory(mu, p, phi_min);
    EXPECT_LE(v, prev);
    EXPECT_GE(v, 0.0);
    prev = v;
  }
  // Logarithmic growth next to the pole: each factor 10 closer adds
  // (3/2) ln 10 * density.
  const double d = p[static_cast<std::size_t>(std::floor((phi_s + kPi / 2) / (kPi / 36)))] / (kPi / 36);
  const double v1 = *sliding_theory(mu, p, phi_s + 1e-8);
  const double v2 = *sliding_theory(mu, p, phi_s + 1e-9);
  EXPECT_NEAR(v2 - v1, 1.5 * std::log(10.0) * d, 1e-6);
}

TEST(SlidingTheory, RoundTrip) {
  const auto p = lumpy(36);
  for (double mu : {0.1, 0.5, 1.0, 1.3}) {
    const double phi_s = std::atan(mu) - kPi / 2;
    const double top = std::min(std::atan(mu) + kPi / 4, kPi / 2);
    for (double t : {0.001, 0.1, 0.37, 0.5, 0.8}) {
      const double phi_min = phi_s + t * (top - phi_s);
      const double target = *sliding_theory(mu, p, phi_min);
      auto sol = solve_phi_min(mu, p, target);
      ASSERT_TRUE(sol.ok());
      ASSERT_TRUE(sol->found) << sol->reason;
      EXPECT_NEAR(sol->phi_min, phi_min, 1e-9) << "mu=" << mu << " t=" << t;
      EXPECT_NEAR(*sliding_theory(mu, p, sol->phi_min), target, 1e-12 * std::max(1.0, target));
      EXPECT_TRUE(std::isinf(sol->attainable_max));  // the pole's bin is populated
    }
  }
}

TEST(SlidingTheory, LargeTargetNeedsPhiMinNearThePole) {
  const double mu = 0.5, phi_s = std::atan(mu) - kPi / 2;
  auto sol = solve_phi_min(mu, uniform(36), 5.0);
  ASSERT_TRUE(sol.ok());
  ASSERT_TRUE(sol->found) << sol->reason;
  EXPECT_GT(sol->phi_min, phi_s);
  EXPECT_LT(sol->phi_min - phi_s, 1e-3);
  EXPECT_NEAR(*sliding_theory(mu, uniform(36), sol->phi_min), 5.0, 1e-9);
}

TEST(SlidingTheory, NoSolution) {
  // Contacts only at phi >= 10 deg (bins 20..35): the pole at -63.4 deg sits
  // in an empty bin, so the theory is bounded.
  std::vector<double> p(36, 0.0);
  for (int k = 20; k < 36; ++k) p[static_cast<std::size_t>(k)] = 1.0 / 16;
  const double mu = 0.5;
  const double sup = *sliding_theory(mu, p, edge(20, 36));  // flat below 10 deg
  auto sol = solve_phi_min(mu, p, 1.1 * sup);
  ASSERT_TRUE(sol.ok());
  EXPECT_FALSE(sol->found);
  EXPECT_NE(sol->reason.find("exceeds"), std::string::npos);
  EXPECT_NEAR(sol->attainable_max, sup, 1e-14);

  auto neg = solve_phi_min(mu, p, -0.1);
  ASSERT_TRUE(neg.ok());
  EXPECT_FALSE(neg->found);
  EXPECT_NE(neg->reason.find("negative"), std::string::npos);

  // Exactly the supremum is attained (on the flat part): largest phi_min.
  auto at = solve_phi_min(mu, p, sup);
  ASSERT_TRUE(at.ok());
  ASSERT_TRUE(at->found);
  EXPECT_NEAR(at->phi_min, edge(20, 36), 1e-12);

  auto zero = solve_phi_min(mu, p, 0.0);
  ASSERT_TRUE(zero.ok() && zero->found);
  EXPECT_EQ(zero->phi_min, std::atan(mu) + kPi / 4);
}

TEST(SlidingTheory, FlatRegionGivesItsUpperEnd) {
  // Mass in bins 10 ([-40, -35) deg) and 26 ([40, 45) deg) only: the theory
  // is constant for phi_min in [-35, 40] deg.
  std::vector<double> p(36, 0.0);
  p[10] = 0.5;
  p[26] = 0.5;
  const double mu = 0.5;
  const double target = *sliding_theory(mu, p, edge(26, 36));
  EXPECT_EQ(*sliding_theory(mu, p, 0.0), target);
  auto sol = solve_phi_min(mu, p, target);
  ASSERT_TRUE(sol.ok() && sol->found);
  EXPECT_NEAR(sol->phi_min, edge(26, 36), 1e-12);
}

TEST(SlidingTheory, BadInputsAreErrors) {
  const double mu = 0.5, phi_s = std::atan(mu) - kPi / 2;
  EXPECT_EQ(sliding_theory(mu, uniform(36), phi_s).status().code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(sliding_theory(mu, uniform(36), phi_s - 0.1).ok());
  EXPECT_FALSE(sliding_theory(mu, uniform(36), 80 * kDeg).ok());  // above phi_max = 71.6 deg
  EXPECT_FALSE(sliding_theory(mu, uniform(36), NAN).ok());
  EXPECT_FALSE(sliding_theory(-1.0, uniform(36), 0.0).ok());
  EXPECT_FALSE(sliding_theory(mu, std::vector<double>{}, 0.0).ok());
  const std::vector<double> counts = {10, 20, 30};
  EXPECT_FALSE(sliding_theory(mu, counts, 0.0).ok());
  const std::vector<double> neg = {0.5, 0.7, -0.2};
  EXPECT_FALSE(sliding_theory(mu, neg, 0.0).ok());
  EXPECT_EQ(solve_phi_min(mu, uniform(36), NAN).status().code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(solve_phi_min(mu, counts, 0.3).ok());
}

}  // namespace
}  // namespace granlab
