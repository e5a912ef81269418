#include "dem/mohr_fit.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "dem/rng.h"

namespace granlab {
namespace {

// Circles tangent to |tau| = c + mu sigma, built from the geometry (distance
// from the centre (C, 0) to the line mu sigma - tau + c = 0 equals R), not
// from the fit's own parametrisation.
std::vector<MohrState> tangent_states(double mu, double c, const std::vector<double>& centres,
                                      const std::vector<double>& radius_noise = {}) {
  std::vector<MohrState> out;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    double r = std::abs(mu * centres[i] + c) / std::sqrt(1.0 + mu * mu);
    if (!radius_noise.empty()) r += radius_noise[i];
    out.push_back({centres[i] + r, centres[i] - r});
  }
  return out;
}

std::vector<double> linspace(double a, double b, int n) {
  std::vector<double> v;
  for (int i = 0; i < n; ++i) v.push_back(a + (b - a) * i / (n - 1));
  return v;
}

TEST(MohrCircle, CentreAndRadius) {
  const MohrCircle m = mohr_circle({10.0, 4.0});
  EXPECT_EQ(m.center, 7.0);
  EXPECT_EQ(m.radius, 3.0);
  const MohrCircle s = mohr_circle({4.0, 10.0});  // sxx > syy: same circle
  EXPECT_EQ(s.center, 7.0);
  EXPECT_EQ(s.radius, 3.0);
}

TEST(MohrFit, ExactTangentCirclesRecoverTheLine) {
  struct Case { double mu, c; };
  for (const Case k : {Case{0.6, 2e6}, Case{0.25, 5e5}, Case{1.5, 1e7}, Case{0.9, 0.0}}) {
    const auto st = tangent_states(k.mu, k.c, linspace(10e6, 200e6, 12));
    auto f = fit_mohr_coulomb(st);
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    EXPECT_FALSE(f->cohesion_fixed_zero);
    EXPECT_NEAR(f->mu, k.mu, 1e-10 * k.mu);
    EXPECT_NEAR(f->cohesion, k.c, 1e-10 * 200e6);  // relative to the stress scale when c = 0
    if (k.c != 0.0) {
      EXPECT_NEAR(f->cohesion, k.c, 1e-10 * k.c);
    }
    EXPECT_NEAR(f->phi, std::atan(k.mu), 1e-12);
    EXPECT_NEAR(*f->r_squared, 1.0, 1e-12);
    EXPECT_LT(f->residual_rms, 1e-9 * 200e6);
    EXPECT_EQ(f->n_points, 12);
    EXPECT_EQ(f->dof, 10);
    ASSERT_TRUE(f->mu_stderr.has_value());
    EXPECT_LT(*f->mu_stderr, 1e-10);
    // The fitted line is tangent to every circle.
    for (const auto& s : st) {
      const MohrCircle m = mohr_circle(s);
      const double dist = (f->mu * m.center + f->cohesion) / std::sqrt(1 + f->mu * f->mu);
      EXPECT_NEAR(dist, m.radius, 1e-9 * m.radius);
    }
  }
}

TEST(MohrFit, UnitsOnlyScaleTheCohesion) {
  const auto mpa = tangent_states(0.7, 1.5, linspace(5, 80, 9));
  std::vector<MohrState> pa;
  for (const auto& s : mpa) pa.push_back({s.sigma_yy * 1e6, s.sigma_xx * 1e6});
  auto a = fit_mohr_coulomb(mpa);
  auto b = fit_mohr_coulomb(pa);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_NEAR(a->mu, b->mu, 1e-12);
  EXPECT_NEAR(a->cohesion * 1e6, b->cohesion, 1e-8 * b->cohesion);
}

TEST(MohrFit, TwoPointsAreExactWithoutStandardErrors) {
  const auto st = tangent_states(0.5, 3.0, {10.0, 50.0});
  auto f = fit_mohr_coulomb(st);
  ASSERT_TRUE(f.ok());
  EXPECT_NEAR(f->mu, 0.5, 1e-12);
  EXPECT_NEAR(f->cohesion, 3.0, 1e-10);
  EXPECT_EQ(f->dof, 0);
  EXPECT_FALSE(f->mu_stderr.has_value());
  EXPECT_FALSE(f->cohesion_stderr.has_value());
}

// Noise on the radii only, equal variance: the OLS assumptions hold, so the
// stated standard errors must describe the actual scatter. With n = 25
// points the standardised error is ~t with 23 dof: P(|t| < 2) = 0.943,
// P(|t| < 3) = 0.994. Over 2000 trials the binomial sd of a fraction near
// 0.95 is 0.005, so the windows below are +-4 sd wide.
TEST(MohrFit, NoisyEstimatesAgreeWithStatedStandardErrors) {
  const double mu = 0.45, c = 2e6, sigma_r = 0.5e6;
  const int trials = 2000, n = 25;
  Rng rng(12345);
  int mu_in2 = 0, mu_in3 = 0, c_in2 = 0;
  double sum_mu = 0, sum_mu2 = 0, sum_se = 0;
  for (int t = 0; t < trials; ++t) {
    std::vector<double> centres, noise;
    for (int i = 0; i < n; ++i) {
      centres.push_back(rng.uniform(10e6, 100e6));
      noise.push_back(sigma_r * rng.normal());
    }
    auto f = fit_mohr_coulomb(tangent_states(mu, c, centres, noise));
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    ASSERT_TRUE(f->mu_stderr && f->cohesion_stderr);
    const double zmu = (f->mu - mu) / *f->mu_stderr;
    const double zc = (f->cohesion - c) / *f->cohesion_stderr;
    mu_in2 += std::abs(zmu) < 2;
    mu_in3 += std::abs(zmu) < 3;
    c_in2 += std::abs(zc) < 2;
    sum_mu += f->mu;
    sum_mu2 += f->mu * f->mu;
    sum_se += *f->mu_stderr;
  }
  const double frac2 = static_cast<double>(mu_in2) / trials;
  const double frac3 = static_cast<double>(mu_in3) / trials;
  const double fracc = static_cast<double>(c_in2) / trials;
  EXPECT_GT(frac2, 0.92);
  EXPECT_LT(frac2, 0.965);
  EXPECT_GT(frac3, 0.985);
  EXPECT_GT(fracc, 0.92);
  EXPECT_LT(fracc, 0.965);
  // The mean standard error matches the empirical spread of mu_M.
  const double mean = sum_mu / trials;
  const double sd = std::sqrt(sum_mu2 / trials - mean * mean);
  const double mean_se = sum_se / trials;
  EXPECT_NEAR(sd / mean_se, 1.0, 0.08);
  // Unbiased to within the standard error of the mean.
  EXPECT_NEAR(mean, mu, 4 * sd / std::sqrt(trials));
}

TEST(MohrFit, NoCohesionVariant) {
  const auto st = tangent_states(0.8, 0.0, linspace(1e6, 50e6, 7));
  auto f = fit_mohr_coulomb_no_cohesion(st);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_TRUE(f->cohesion_fixed_zero);
  EXPECT_EQ(f->cohesion, 0.0);
  EXPECT_EQ(f->intercept, 0.0);
  EXPECT_NEAR(f->mu, 0.8, 1e-10 * 0.8);
  EXPECT_EQ(f->dof, 6);
  EXPECT_FALSE(f->cohesion_stderr.has_value());
  ASSERT_TRUE(f->mu_stderr.has_value());

  // A single circle fixes the line through the origin exactly.
  auto one = fit_mohr_coulomb_no_cohesion(std::vector<MohrState>{st[3]});
  ASSERT_TRUE(one.ok());
  EXPECT_NEAR(one->mu, 0.8, 1e-12);
  EXPECT_FALSE(one->mu_stderr.has_value());

  // Cohesive data: forcing c = 0 steepens the line and fits worse.
  const auto coh = tangent_states(0.5, 10e6, linspace(20e6, 100e6, 9));
  auto free = fit_mohr_coulomb(coh);
  auto zero = fit_mohr_coulomb_no_cohesion(coh);
  ASSERT_TRUE(free.ok() && zero.ok());
  EXPECT_NEAR(free->mu, 0.5, 1e-10);
  EXPECT_GT(zero->mu, free->mu + 0.05);
  EXPECT_GT(zero->residual_rms, 1e5);
  EXPECT_LT(*zero->r_squared, *free->r_squared);
}

TEST(MohrFit, NoCohesionStandardErrorIsCalibrated) {
  const double mu = 0.6, sigma_r = 1e6;
  Rng rng(777);
  const int trials = 1000, n = 15;
  int in2 = 0;
  for (int t = 0; t < trials; ++t) {
    std::vector<double> centres, noise;
    for (int i = 0; i < n; ++i) {
      centres.push_back(rng.uniform(5e6, 60e6));
      noise.push_back(sigma_r * rng.normal());
    }
    auto f = fit_mohr_coulomb_no_cohesion(tangent_states(mu, 0.0, centres, noise));
    ASSERT_TRUE(f.ok());
    in2 += std::abs(f->mu - mu) < 2 * *f->mu_stderr;
  }
  const double frac = static_cast<double>(in2) / trials;  // t_14: 0.935
  EXPECT_GT(frac, 0.90);
  EXPECT_LT(frac, 0.965);
}

TEST(MohrFit, Failures) {
  const std::vector<MohrState> one = {{10.0, 4.0}};
  EXPECT_EQ(fit_mohr_coulomb(one).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(fit_mohr_coulomb_no_cohesion(std::vector<MohrState>{}).status().code(),
            StatusCode::kInvalidArgument);

  const std::vector<MohrState> nan = {{10.0, 4.0}, {NAN, 5.0}, {30.0, 10.0}};
  EXPECT_EQ(fit_mohr_coulomb(nan).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(fit_mohr_coulomb_no_cohesion(nan).status().code(), StatusCode::kInvalidArgument);
  const std::vector<MohrState> inf = {{10.0, 4.0}, {20.0, INFINITY}};
  EXPECT_FALSE(fit_mohr_coulomb(inf).ok());

  // Equal centres (C = 2.1, up to the rounding of the sums) with different radii.
  const std::vector<MohrState> same_c = {{3.1, 1.1}, {2.6, 1.6}, {2.1, 2.1}, {3.1, 1.1}};
  auto d = fit_mohr_coulomb(same_c);
  EXPECT_EQ(d.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(d.status().message().find("centres"), std::string::npos);
  const std::vector<MohrState> zero_c = {{1.0, -1.0}, {2.0, -2.0}};
  EXPECT_EQ(fit_mohr_coulomb_no_cohesion(zero_c).status().code(), StatusCode::kFailedPrecondition);

  // R = 1.5 C: slope sin(phi) = 1.5, no real friction angle.
  std::vector<MohrState> steep;
  for (double cc : {1.0, 2.0, 3.0, 4.0}) steep.push_back({2.5 * cc, -0.5 * cc});
  auto s = fit_mohr_coulomb(steep);
  EXPECT_EQ(s.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.status().message().find("friction angle"), std::string::npos);
  EXPECT_EQ(fit_mohr_coulomb_no_cohesion(steep).status().code(), StatusCode::kFailedPrecondition);
  // R = C exactly (sxx = 0, B = 1): phi_M would be 90 deg, mu_M infinite.
  const std::vector<MohrState> vertical = {{2.0, 0.0}, {4.0, 0.0}, {8.0, 0.0}};
  EXPECT_FALSE(fit_mohr_coulomb(vertical).ok());
  EXPECT_FALSE(fit_mohr_coulomb_no_cohesion(vertical).ok());
}

}  // namespace
}  // namespace granlab
