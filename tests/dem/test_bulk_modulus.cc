#include "dem/bulk_modulus.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "dem/rng.h"

namespace granlab {
namespace {

double law(double k0, double a, double alpha, double s0, double s) {
  return k0 + a * std::pow(s / s0 - 1.0, alpha);
}

std::vector<double> geomspace(double a, double b, int n) {
  std::vector<double> v;
  for (int i = 0; i < n; ++i) v.push_back(a * std::pow(b / a, static_cast<double>(i) / (n - 1)));
  return v;
}

TEST(BulkModulusCurve, LinearElasticGivesTheAnalyticK) {
  // sigma_yy = E eps, sigma_xx = k sigma_yy (uniaxial strain with a constant
  // lateral stress ratio): K = (1 + 2k) E / 3 for every increment, whatever
  // the step sizes.
  const double e = 50e9, kr = 0.4;
  const std::vector<double> eps = {0.0, 0.001, 0.0025, 0.004, 0.0041, 0.01, 0.15};
  std::vector<BulkLoadingState> st;
  for (double x : eps) st.push_back({x, e * x, kr * e * x});
  auto c = bulk_modulus_curve(st);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  ASSERT_EQ(c->size(), eps.size() - 1);
  const double k_exact = (1 + 2 * kr) * e / 3;
  for (std::size_t i = 0; i < c->size(); ++i) {
    EXPECT_NEAR((*c)[i].k, k_exact, 1e-12 * k_exact) << i;
    EXPECT_DOUBLE_EQ((*c)[i].sigma_yy, 0.5 * (st[i].sigma_yy + st[i + 1].sigma_yy));
    EXPECT_EQ((*c)[i].sigma_yy_end, st[i + 1].sigma_yy);
  }
}

TEST(BulkModulusCurve, SecantIsTheDerivativeAtTheMidpointStrain) {
  // sigma_yy = A eps^2, sigma_xx = 0: the secant slope over [e0, e1] is
  // A (e0 + e1) = dsigma/deps at the midpoint strain, exactly.
  const double amp = 1e12;
  std::vector<BulkLoadingState> st;
  for (double x : {0.01, 0.02, 0.035, 0.05}) st.push_back({x, amp * x * x, 0.0});
  auto c = bulk_modulus_curve(st);
  ASSERT_TRUE(c.ok());
  for (std::size_t i = 0; i < c->size(); ++i) {
    const double mid = 0.5 * (st[i].eps_yy + st[i + 1].eps_yy);
    EXPECT_NEAR((*c)[i].k, 2 * amp * mid / 3, 1e-11 * amp * mid);
  }
}

TEST(BulkModulusCurve, Failures) {
  EXPECT_EQ(bulk_modulus_curve(std::vector<BulkLoadingState>{{0.0, 1.0, 0.5}}).status().code(),
            StatusCode::kInvalidArgument);
  const std::vector<BulkLoadingState> flat = {{0.0, 1e6, 5e5}, {0.01, 2e6, 1e6}, {0.01, 3e6, 1.5e6}};
  auto f = bulk_modulus_curve(flat);
  EXPECT_EQ(f.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(f.status().message().find("strain"), std::string::npos);
  EXPECT_NE(f.status().message().find("1 and 2"), std::string::npos);
  const std::vector<BulkLoadingState> nan = {{0.0, 1e6, 5e5}, {0.01, NAN, 1e6}};
  EXPECT_EQ(bulk_modulus_curve(nan).status().code(), StatusCode::kInvalidArgument);
}

TEST(BulkModulusFit, NoiselessRecoversParameters) {
  struct Case { double k0, a, alpha, s0; };
  for (const Case c : {Case{1000, 5000, 0.5, 5}, Case{1e9, 3e9, 0.5, 5e6}, Case{2e9, 4e8, 1.7, 5e6},
                       Case{1000, 5000, 0.05, 5}, Case{1000, 5000, 1.0, 5}, Case{1000, 20, 6.0, 5},
                       Case{5e9, -2e8, 0.8, 1e6}}) {
    std::vector<double> s = geomspace(c.s0, 100 * c.s0, 30), k;
    s[0] = c.s0;  // x = 0 exactly: the point where x^alpha has no alpha-slope
    for (double v : s) k.push_back(law(c.k0, c.a, c.alpha, c.s0, v));
    auto f = fit_bulk_power_law(s, k, c.s0);
    ASSERT_TRUE(f.ok()) << f.status().ToString() << " alpha=" << c.alpha;
    EXPECT_TRUE(f->converged);
    EXPECT_NEAR(f->alpha, c.alpha, 1e-6 * c.alpha);
    EXPECT_NEAR(f->k0, c.k0, 1e-6 * std::abs(c.k0));
    EXPECT_NEAR(f->a, c.a, 1e-6 * std::abs(c.a));
    double k_max = 0.0;
    for (double v : k) k_max = std::max(k_max, std::abs(v));
    EXPECT_LT(f->residual_rms, 1e-12 * k_max);
    EXPECT_EQ(f->n_points, 30);
    EXPECT_EQ(f->sigma0, c.s0);
  }
}

TEST(BulkModulusFit, AnalyzeEndToEnd) {
  // States built so that each increment's secant K equals Eq. 7 at the
  // increment's midpoint stress: deps = (dsyy + 2 dsxx) / (3 K(mid)).
  const double k0 = 1e9, a = 5e9, alpha = 0.5, s_first = 5e6;
  std::vector<BulkLoadingState> st;
  double eps = 0.002;
  const auto syy = geomspace(s_first, 900e6, 40);
  for (std::size_t i = 0; i < syy.size(); ++i) {
    const double sxx = 0.3 * syy[i] + 1e6;
    if (i > 0) {
      const double mid = 0.5 * (syy[i - 1] + syy[i]);
      const double d = (syy[i] - syy[i - 1]) + 2 * (sxx - (0.3 * syy[i - 1] + 1e6));
      eps += d / (3 * law(k0, a, alpha, s_first, mid));
    }
    st.push_back({eps, syy[i], sxx});
  }
  auto r = analyze_bulk_modulus(st);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->sigma0, s_first);
  ASSERT_EQ(r->curve.size(), 39u);
  EXPECT_NEAR(r->k_final, law(k0, a, alpha, s_first, r->curve.back().sigma_yy), 1e-9 * r->k_final);
  ASSERT_TRUE(r->fit.has_value()) << r->fit_status.ToString();
  EXPECT_TRUE(r->fit_status.ok());
  EXPECT_NEAR(r->fit->alpha, alpha, 1e-6 * alpha);
  EXPECT_NEAR(r->fit->k0, k0, 1e-6 * k0);
  EXPECT_NEAR(r->fit->a, a, 1e-6 * a);
}

// Noise of sd 2e7 Pa on K values spanning 1e9..3.2e9: the fit's own
// linearised standard errors set the tolerance. A 4-se bound fails by chance
// with probability ~1e-4 per parameter if the errors are right; the
// coverage check over 400 trials tests that they are right (the model is
// nonlinear only in alpha and the noise is 1% of the range, so the linear
// approximation should be good: expect ~94% within 2 se with 26 dof).
TEST(BulkModulusFit, NoisyEstimatesWithinStatedErrors) {
  const double k0 = 1e9, a = 5e8, alpha = 0.5, s0 = 5e6, sd = 2e7;
  const auto s = geomspace(s0, 200 * s0, 30);
  Rng rng(2024);
  int in2 = 0, trials = 400;
  double sum_alpha = 0.0, sum_ss = 0.0;
  for (int t = 0; t < trials; ++t) {
    std::vector<double> k;
    double noise_ss = 0.0;
    for (double v : s) {
      const double e = sd * rng.normal();
      noise_ss += e * e;
      k.push_back(law(k0, a, alpha, s0, v) + e);
    }
    auto f = fit_bulk_power_law(s, k, s0);
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    ASSERT_TRUE(f->alpha_stderr && f->k0_stderr && f->a_stderr);
    EXPECT_TRUE(f->converged);
    EXPECT_LT(std::abs(f->alpha - alpha), 4 * *f->alpha_stderr);
    EXPECT_LT(std::abs(f->k0 - k0), 4 * *f->k0_stderr);
    EXPECT_LT(std::abs(f->a - a), 4 * *f->a_stderr);
    // The true parameters leave exactly the noise as residual; a least-squares
    // optimum can only do better.
    EXPECT_LE(f->residual_rms, std::sqrt(noise_ss / s.size()) * (1 + 1e-12));
    sum_ss += f->residual_rms * f->residual_rms * s.size();
    in2 += std::abs(f->alpha - alpha) < 2 * *f->alpha_stderr;
    sum_alpha += f->alpha;
  }
  const double frac = static_cast<double>(in2) / trials;
  EXPECT_GT(frac, 0.88);
  EXPECT_LT(frac, 0.985);
  EXPECT_NEAR(sum_alpha / trials, alpha, 0.02);
  // E[SSR] = (n - 3) sd^2 for a (locally) linear model; the mean over 400
  // trials has a relative sd of sqrt(2 / (27 * 400)) = 1.4%.
  EXPECT_NEAR(sum_ss / trials / ((s.size() - 3) * sd * sd), 1.0, 0.06);
}

TEST(BulkModulusFit, Failures) {
  const std::vector<double> s3 = {5, 10, 20}, k3 = {1, 2, 3};
  auto few = fit_bulk_power_law(s3, k3, 5);
  EXPECT_EQ(few.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(few.status().message().find("at least 4"), std::string::npos);

  const std::vector<double> s = {5, 10, 20, 40, 80}, k = {1, 2, 3, 4, 5};
  EXPECT_EQ(fit_bulk_power_law(s, k3, 5).status().code(), StatusCode::kInvalidArgument);  // sizes
  EXPECT_EQ(fit_bulk_power_law(s, k, 0.0).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(fit_bulk_power_law(s, k, 6.0).status().code(), StatusCode::kInvalidArgument);  // 5 < s0
  const std::vector<double> kn = {1, 2, NAN, 4, 5};
  EXPECT_EQ(fit_bulk_power_law(s, kn, 5).status().code(), StatusCode::kInvalidArgument);

  const std::vector<double> kc = {7e9, 7e9, 7e9, 7e9, 7e9};
  auto flat = fit_bulk_power_law(s, kc, 5);
  EXPECT_EQ(flat.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(flat.status().message().find("constant"), std::string::npos);

  const std::vector<double> s2 = {5, 10, 10, 5, 10};
  EXPECT_EQ(fit_bulk_power_law(s2, k, 5).status().code(), StatusCode::kFailedPrecondition);

  // Exponent far outside [kBulkAlphaMin, kBulkAlphaMax]: no interior optimum.
  std::vector<double> sg = geomspace(5, 50, 12), kg;
  for (double v : sg) kg.push_back(law(1000, 1e-12, 25.0, 5, v));
  auto edge = fit_bulk_power_law(sg, kg, 5);
  EXPECT_EQ(edge.status().code(), StatusCode::kNumericalFailure);
  EXPECT_NE(edge.status().message().find("edge"), std::string::npos);
}

TEST(BulkModulusFit, AnalyzeKeepsTheCurveWhenTheFitFails) {
  // Four states -> three K points: the curve exists, the fit cannot.
  std::vector<BulkLoadingState> st;
  for (double x : {0.01, 0.02, 0.03, 0.04}) st.push_back({x, 1e10 * x, 4e9 * x});
  auto r = analyze_bulk_modulus(st);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->curve.size(), 3u);
  EXPECT_NEAR(r->k_final, 1e10 * (1 + 0.8) / 3, 1.0);
  EXPECT_FALSE(r->fit.has_value());
  EXPECT_EQ(r->fit_status.code(), StatusCode::kInvalidArgument);
  // A first cycle from the unloaded packing has sigma0 = 0: Eq. 7 is
  // undefined there, and says so.
  std::vector<BulkLoadingState> st0;
  for (double x : {0.0, 0.01, 0.02, 0.03, 0.04, 0.05}) st0.push_back({x, 1e12 * x * x, 0.0});
  auto r0 = analyze_bulk_modulus(st0);
  ASSERT_TRUE(r0.ok());
  EXPECT_FALSE(r0->fit.has_value());
  EXPECT_NE(r0->fit_status.message().find("sigma0"), std::string::npos);
}

}  // namespace
}  // namespace granlab
