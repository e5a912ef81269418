#include "dem/bulk_modulus.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include <Eigen/Dense>

namespace granlab {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr int kAlphaGrid = 301;

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// x = sigma/sigma0 - 1 enters only through x^alpha; carrying ln x (and
// -inf for x = 0) lets every power be formed as exp(alpha (ln x - ln x_max)),
// normalised to <= 1, which neither overflows nor loses the scale of a.
struct Data {
  std::vector<double> lx;  // ln x_i, -inf where x_i = 0
  std::vector<double> k;
  double lx_max = 0;       // max ln x_i (finite: some x_i > 0)
};

double unit_power(const Data& d, std::size_t i, double alpha) {
  if (std::isinf(d.lx[i])) return 0.0;  // 0^alpha = 0 for alpha > 0
  return std::exp(alpha * (d.lx[i] - d.lx_max));
}

struct Profile {
  double ssr = 0;
  double k0 = 0;
  double an = 0;  // amplitude of the normalised power u = (x/x_max)^alpha
};

// Exact linear least squares of k on [1, u(alpha)].
Profile profile(const Data& d, double alpha) {
  const std::size_t n = d.k.size();
  std::vector<double> u(n);
  double um = 0.0, km = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    u[i] = unit_power(d, i, alpha);
    um += u[i];
    km += d.k[i];
  }
  um /= static_cast<double>(n);
  km /= static_cast<double>(n);
  double suu = 0.0, suk = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    suu += (u[i] - um) * (u[i] - um);
    suk += (u[i] - um) * (d.k[i] - km);
  }
  Profile p;
  // u in [0, 1]: suu below this is rounding (alpha -> 0 makes u ~ constant).
  if (suu > static_cast<double>(n) * 1e-28) {
    p.an = suk / suu;
  }
  p.k0 = km - p.an * um;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = d.k[i] - (p.k0 + p.an * u[i]);
    p.ssr += e * e;
  }
  return p;
}

struct Minimum {
  double x = 0, fx = 0;
  int iterations = 0;
  bool converged = false;
};

// Brent's minimiser (golden section + parabolic interpolation) on [a, b]
// with a < x0 < b and f(x0) below both ends.
template <class F>
Minimum brent_minimize(const F& f, double a, double x0, double b, double tol, int max_iter) {
  constexpr double kGold = 0.3819660112501051;
  double x = x0, w = x0, v = x0;
  double fx = f(x), fw = fx, fv = fx;
  double d = 0.0, e = 0.0;
  Minimum m;
  for (int it = 0; it < max_iter; ++it) {
    m.iterations = it + 1;
    const double xm = 0.5 * (a + b);
    const double tol1 = tol * std::abs(x) + 1e-300;
    const double tol2 = 2.0 * tol1;
    if (std::abs(x - xm) <= tol2 - 0.5 * (b - a)) {
      m.converged = true;
      break;
    }
    bool golden = true;
    if (std::abs(e) > tol1) {
      double r = (x - w) * (fx - fv);
      double q = (x - v) * (fx - fw);
      double p = (x - v) * q - (x - w) * r;
      q = 2.0 * (q - r);
      if (q > 0.0) p = -p;
      q = std::abs(q);
      const double etemp = e;
      e = d;
      if (!(std::abs(p) >= std::abs(0.5 * q * etemp) || p <= q * (a - x) || p >= q * (b - x))) {
        d = p / q;
        const double u = x + d;
        if (u - a < tol2 || b - u < tol2) d = (xm - x >= 0.0) ? tol1 : -tol1;
        golden = false;
      }
    }
    if (golden) {
      e = (x >= xm) ? a - x : b - x;
      d = kGold * e;
    }
    const double u = (std::abs(d) >= tol1) ? x + d : x + (d >= 0.0 ? tol1 : -tol1);
    const double fu = f(u);
    if (fu <= fx) {
      if (u >= x) a = x; else b = x;
      v = w; fv = fw;
      w = x; fw = fx;
      x = u; fx = fu;
    } else {
      if (u < x) a = u; else b = u;
      if (fu <= fw || w == x) {
        v = w; fv = fw;
        w = u; fw = fu;
      } else if (fu <= fv || v == x || v == w) {
        v = u; fv = fu;
      }
    }
  }
  m.x = x;
  m.fx = fx;
  return m;
}

double ssr_of(const Data& d, double k0, double an, double alpha) {
  double s = 0.0;
  for (std::size_t i = 0; i < d.k.size(); ++i) {
    const double e = d.k[i] - (k0 + an * unit_power(d, i, alpha));
    s += e * e;
  }
  return s;
}

// Jacobian of the model in the normalised parameters (k0, an, alpha).
Eigen::MatrixXd jacobian(const Data& d, double an, double alpha) {
  const Eigen::Index n = static_cast<Eigen::Index>(d.k.size());
  Eigen::MatrixXd j(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const std::size_t s = static_cast<std::size_t>(i);
    const double u = unit_power(d, s, alpha);
    j(i, 0) = 1.0;
    j(i, 1) = u;
    j(i, 2) = (u == 0.0) ? 0.0 : an * u * (d.lx[s] - d.lx_max);  // x^a ln x -> 0 at x = 0
  }
  return j;
}

Eigen::VectorXd residual(const Data& d, double k0, double an, double alpha) {
  const Eigen::Index n = static_cast<Eigen::Index>(d.k.size());
  Eigen::VectorXd r(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const std::size_t s = static_cast<std::size_t>(i);
    r(i) = d.k[s] - (k0 + an * unit_power(d, s, alpha));
  }
  return r;
}

// First-order optimality, scale free: the residual is orthogonal to every
// Jacobian column (cosine < 1e-6), or it is rounding-level.
bool first_order_ok(const Eigen::MatrixXd& j, const Eigen::VectorXd& r, double k_norm) {
  const double rn = r.norm();
  if (rn <= 1e-12 * k_norm) return true;
  for (Eigen::Index c = 0; c < j.cols(); ++c) {
    const double cn = j.col(c).norm();
    if (cn == 0.0) continue;
    if (std::abs(j.col(c).dot(r)) > 1e-6 * cn * rn) return false;
  }
  return true;
}

}  // namespace

Result<std::vector<BulkModulusPoint>> bulk_modulus_curve(std::span<const BulkLoadingState> states) {
  if (states.size() < 2) {
    return Status::InvalidArgument("bulk modulus: need at least 2 loading states, got " +
                                   std::to_string(states.size()));
  }
  for (std::size_t i = 0; i < states.size(); ++i) {
    const auto& s = states[i];
    if (!std::isfinite(s.eps_yy) || !std::isfinite(s.sigma_yy) || !std::isfinite(s.sigma_xx)) {
      return Status::InvalidArgument("bulk modulus: loading state " + std::to_string(i) +
                                     " has a non-finite strain or stress");
    }
  }
  std::vector<BulkModulusPoint> out;
  out.reserve(states.size() - 1);
  for (std::size_t i = 0; i + 1 < states.size(); ++i) {
    const auto& s0 = states[i];
    const auto& s1 = states[i + 1];
    const double de = s1.eps_yy - s0.eps_yy;
    // A strain difference at rounding level of the strains is no increment.
    const double floor = 4.0 * kEps * std::max(std::abs(s0.eps_yy), std::abs(s1.eps_yy));
    if (de == 0.0 || std::abs(de) <= floor) {
      return Status::InvalidArgument("bulk modulus: zero strain increment between loading states " +
                                     std::to_string(i) + " and " + std::to_string(i + 1) +
                                     " (eps_yy = " + num(s0.eps_yy) + ")");
    }
    BulkModulusPoint p;
    p.k = ((s1.sigma_yy - s0.sigma_yy) + 2.0 * (s1.sigma_xx - s0.sigma_xx)) / (3.0 * de);
    p.sigma_yy = 0.5 * (s0.sigma_yy + s1.sigma_yy);
    p.sigma_yy_end = s1.sigma_yy;
    if (!std::isfinite(p.k)) {
      return Status::InvalidArgument("bulk modulus: K between states " + std::to_string(i) + " and " +
                                     std::to_string(i + 1) + " overflows");
    }
    out.push_back(p);
  }
  return out;
}

namespace {

// The data of the fit: ln x = ln(sigma/sigma0 - 1) and K per point, ln x_max;
// every point finite and at or above sigma0, at least 3 distinct stresses.
Result<Data> fit_data(std::span<const double> sigma, std::span<const double> k, double sigma0, const char* what) {
  const std::size_t n = k.size();
  Data d;
  d.lx.resize(n);
  d.k.assign(k.begin(), k.end());
  std::vector<double> xs(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(sigma[i]) || !std::isfinite(k[i])) {
      return Status::InvalidArgument(std::string(what) + ": point " + std::to_string(i) + " is not finite");
    }
    if (sigma[i] < sigma0) {
      return Status::InvalidArgument(std::string(what) + ": sigma " + num(sigma[i]) + " at point " +
                                     std::to_string(i) + " is below sigma0 " + num(sigma0) +
                                     " ((sigma/sigma0 - 1)^alpha is not real)");
    }
    xs[i] = sigma[i] / sigma0 - 1.0;
    d.lx[i] = xs[i] > 0.0 ? std::log(xs[i]) : -std::numeric_limits<double>::infinity();
  }
  std::vector<double> sorted = xs;
  std::sort(sorted.begin(), sorted.end());
  const auto distinct = std::unique(sorted.begin(), sorted.end()) - sorted.begin();
  if (distinct < 3) {
    return Status::FailedPrecondition(std::string(what) + ": only " + std::to_string(distinct) +
                                      " distinct stresses; 3 parameters need at least 3");
  }
  d.lx_max = std::log(sorted.back());  // > 0 since distinct >= 3 and x >= 0
  return d;
}

// sum K^2; an error when K is constant within rounding.
Result<double> k_sum_of_squares(const Data& d, const char* what) {
  const std::size_t n = d.k.size();
  double k_mean = 0.0, k_sq = 0.0;
  for (double v : d.k) {
    k_mean += v;
    k_sq += v * v;
  }
  k_mean /= static_cast<double>(n);
  double ss_const = 0.0;
  for (double v : d.k) ss_const += (v - k_mean) * (v - k_mean);
  if (ss_const <= 1e-24 * k_sq) {
    return Status::FailedPrecondition(std::string(what) +
                                      ": K is constant within rounding, so a = 0 and alpha is not identifiable");
  }
  return k_sq;
}

// The minimum of the profile in alpha: a log grid brackets it, Brent finds it.
Result<Minimum> alpha_minimum(const Data& d, const char* what) {
  // Log grid: the profile in alpha is smooth, and a grid this fine (ratio
  // ~1.02 between nodes) brackets the global minimum of any realistic curve.
  std::vector<double> grid(kAlphaGrid), fgrid(kAlphaGrid);
  const double lr = std::log(kBulkAlphaMax / kBulkAlphaMin);
  int best = 0;
  for (int j = 0; j < kAlphaGrid; ++j) {
    grid[static_cast<std::size_t>(j)] = kBulkAlphaMin * std::exp(lr * j / (kAlphaGrid - 1));
    fgrid[static_cast<std::size_t>(j)] = profile(d, grid[static_cast<std::size_t>(j)]).ssr;
    if (fgrid[static_cast<std::size_t>(j)] < fgrid[static_cast<std::size_t>(best)]) best = j;
  }
  if (best == 0 || best == kAlphaGrid - 1) {
    return Status::Numerical(std::string(what) + ": the best alpha lies on the edge of the search range [" +
                             num(kBulkAlphaMin) + ", " + num(kBulkAlphaMax) +
                             "]; the data do not determine an exponent inside it");
  }
  const auto bi = static_cast<std::size_t>(best);
  const Minimum m = brent_minimize([&](double al) { return profile(d, al).ssr; }, grid[bi - 1], grid[bi],
                                   grid[bi + 1], 2.0 * std::sqrt(kEps), 200);
  if (!m.converged) {
    return Status::Numerical(std::string(what) + ": Brent search in alpha did not converge in " +
                             std::to_string(m.iterations) + " iterations");
  }
  return m;
}

// (k0, an, alpha) and the sum of squared residuals after the Gauss–Newton
// polish from alpha = m.x; iterations counts Brent's and these.
struct Polished {
  double k0, an, alpha, ssr;
  int iterations;
};

Polished gauss_newton_polish(const Data& d, const Minimum& m, double k_norm) {
  // Gauss–Newton polish on (k0, an, alpha): Brent on function values alone
  // locates alpha only to ~sqrt(eps); the derivative information of the full
  // problem takes it to rounding.
  double alpha = m.x;
  Profile p = profile(d, alpha);
  double k0 = p.k0, an = p.an, ssr = p.ssr;
  int iters = m.iterations;
  for (int it = 0; it < 50; ++it) {
    ++iters;
    const Eigen::MatrixXd j = jacobian(d, an, alpha);
    const Eigen::VectorXd r = residual(d, k0, an, alpha);
    if (first_order_ok(j, r, k_norm)) break;
    Eigen::Vector3d scale;
    for (int c = 0; c < 3; ++c) scale(c) = std::max(j.col(c).norm(), 1e-300);
    const Eigen::MatrixXd js = j * scale.cwiseInverse().asDiagonal();
    const Eigen::Vector3d step = scale.cwiseInverse().cwiseProduct(js.colPivHouseholderQr().solve(r));
    if (!step.allFinite()) break;
    bool accepted = false;
    for (double t = 1.0; t > 1e-10; t *= 0.5) {
      const double na = alpha + t * step(2);
      if (!(na >= kBulkAlphaMin && na <= kBulkAlphaMax)) continue;  // stay in the documented range
      const double nk0 = k0 + t * step(0), nan_ = an + t * step(1);
      const double ns = ssr_of(d, nk0, nan_, na);
      if (ns <= ssr) {
        k0 = nk0;
        an = nan_;
        alpha = na;
        accepted = ns < ssr;
        ssr = ns;
        break;
      }
    }
    if (!accepted) break;
  }
  return {k0, an, alpha, ssr, iters};
}

// The standard errors of (k0, a, alpha) into f, when the problem is well
// conditioned there.
void set_standard_errors(BulkPowerLawFit& f, const Data& d, double ssr) {
  const std::size_t n = d.k.size();
  const double alpha = f.alpha;
  // Covariance in the reported parameters (k0, a, alpha): Jacobian columns
  // 1, x^alpha, a x^alpha ln x; column-scaled so the 3x3 inverse is well
  // conditioned whatever the units of K.
  const Eigen::Index nn = static_cast<Eigen::Index>(n);
  Eigen::MatrixXd j(nn, 3);
  for (Eigen::Index i = 0; i < nn; ++i) {
    const auto s = static_cast<std::size_t>(i);
    const double xa = std::isinf(d.lx[s]) ? 0.0 : std::exp(alpha * d.lx[s]);
    j(i, 0) = 1.0;
    j(i, 1) = xa;
    j(i, 2) = xa == 0.0 ? 0.0 : f.a * xa * d.lx[s];
  }
  Eigen::Vector3d scale;
  for (int c = 0; c < 3; ++c) scale(c) = j.col(c).norm();
  if (scale.minCoeff() > 0.0) {
    const Eigen::MatrixXd js = j * scale.cwiseInverse().asDiagonal();
    const Eigen::Matrix3d jtj = js.transpose() * js;
    Eigen::FullPivLU<Eigen::Matrix3d> lu(jtj);
    if (lu.isInvertible() && lu.rcond() > 1e-14) {
      const double s2 = ssr / static_cast<double>(n - 3);
      const Eigen::Matrix3d cov = lu.inverse();
      f.k0_stderr = std::sqrt(s2 * cov(0, 0)) / scale(0);
      f.a_stderr = std::sqrt(s2 * cov(1, 1)) / scale(1);
      f.alpha_stderr = std::sqrt(s2 * cov(2, 2)) / scale(2);
    }
  }
}

}  // namespace

Result<BulkPowerLawFit> fit_bulk_power_law(std::span<const double> sigma, std::span<const double> k,
                                           double sigma0) {
  const char* what = "bulk modulus power-law fit";
  if (sigma.size() != k.size()) {
    return Status::InvalidArgument(std::string(what) + ": " + std::to_string(sigma.size()) +
                                   " stresses but " + std::to_string(k.size()) + " K values");
  }
  const std::size_t n = k.size();
  if (n < 4) {
    return Status::InvalidArgument(std::string(what) + ": need at least 4 points for 3 parameters, got " +
                                   std::to_string(n));
  }
  if (!std::isfinite(sigma0) || !(sigma0 > 0.0)) {
    return Status::InvalidArgument(std::string(what) + ": sigma0 must be finite and > 0, got " + num(sigma0));
  }
  GL_ASSIGN(const Data d, fit_data(sigma, k, sigma0, what));
  GL_ASSIGN(const double k_sq, k_sum_of_squares(d, what));
  GL_ASSIGN(const Minimum m, alpha_minimum(d, what));
  const double k_norm = std::sqrt(k_sq);
  const Polished g = gauss_newton_polish(d, m, k_norm);
  const double k0 = g.k0, an = g.an, alpha = g.alpha, ssr = g.ssr;
  const int iters = g.iterations;

  BulkPowerLawFit f;
  f.sigma0 = sigma0;
  f.k0 = k0;
  f.alpha = alpha;
  f.a = an * std::exp(-alpha * d.lx_max);  // an (x/x_max)^alpha = a x^alpha
  f.n_points = static_cast<int>(n);
  f.iterations = iters;
  f.residual_rms = std::sqrt(ssr / static_cast<double>(n));
  const Eigen::MatrixXd jn = jacobian(d, an, alpha);
  f.converged = first_order_ok(jn, residual(d, k0, an, alpha), k_norm);

  set_standard_errors(f, d, ssr);
  return f;
}

Result<BulkModulusAnalysis> analyze_bulk_modulus(std::span<const BulkLoadingState> loading_states) {
  auto curve = bulk_modulus_curve(loading_states);
  if (!curve.ok()) return curve.status();
  BulkModulusAnalysis out;
  out.curve = std::move(curve).value();
  out.k_final = out.curve.back().k;
  out.sigma0 = loading_states.front().sigma_yy;
  for (const auto& s : loading_states) out.sigma0 = std::min(out.sigma0, s.sigma_yy);
  std::vector<double> sig, kk;
  for (const auto& p : out.curve) {
    sig.push_back(p.sigma_yy);
    kk.push_back(p.k);
  }
  auto fit = fit_bulk_power_law(sig, kk, out.sigma0);
  if (fit.ok()) {
    out.fit = *fit;
  } else {
    out.fit_status = fit.status();
  }
  return out;
}

}  // namespace granlab
