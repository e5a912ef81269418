#include "dem/fabric.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "dem/math_constants.h"

namespace granlab {
namespace {

// Least squares of y(theta_b) = c0 + A cos 2theta_b + B sin 2theta_b over
// the bins that have contacts, each bin one equation (with every bin
// filled, the Fourier projection). `constant`: fit c0, else c0 = 0.
struct Harmonic {
  double c0 = 0, A = 0, B = 0;
  bool ok = false;
};
Harmonic fit(const std::vector<double>& y, const std::vector<double>& w, bool constant) {
  const int n = static_cast<int>(y.size());
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
  Eigen::Vector3d r = Eigen::Vector3d::Zero();
  int used = 0;
  for (int b = 0; b < n; ++b) {
    if (w[b] <= 0) continue;
    ++used;
    const double th = kPi * (b + 0.5) / n;
    const Eigen::Vector3d f(constant ? 1.0 : 0.0, std::cos(2 * th), std::sin(2 * th));
    m += f * f.transpose();
    r += f * (y[b] / w[b]);  // the bin's mean
  }
  Harmonic h;
  if (used < 3) return h;
  if (!constant) m(0, 0) = 1;  // c0 = 0 then
  // Symmetric positive definite when the filled bins span the angles.
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(m);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || ldlt.vectorD().minCoeff() < 1e-12) return h;
  const Eigen::Vector3d x = ldlt.solve(r);
  h.c0 = x(0);
  h.A = x(1);
  h.B = x(2);
  h.ok = true;
  return h;
}

// theta in [0, pi) from 2 theta = atan2(s, c).
double half_angle(double s, double c) {
  double t = 0.5 * std::atan2(s, c);
  if (t < 0) t += kPi;
  return t;
}

}  // namespace

double Anisotropy::along_y() const { return a * std::cos(2 * (theta - 0.5 * kPi)); }

FabricAccumulator::FabricAccumulator(int bins, double mu)
    : bins_(std::max(3, bins)), mu_(mu), bin_w_(bins_), bin_fn_(bins_), bin_ft_(bins_), bin_l_(bins_) {}

void FabricAccumulator::add(double nx, double ny, double fn, double ft, double branch, double weight) {
  // The direction of n modulo pi, so (nx, ny) and (-nx, -ny) fall together.
  double th = std::atan2(ny, nx);
  if (th < 0) th += kPi;
  if (th >= kPi) th -= kPi;
  const int b = std::min(bins_ - 1, static_cast<int>(th / kPi * bins_));
  const double c2 = nx * nx - ny * ny, s2 = 2 * nx * ny;  // cos 2theta, sin 2theta
  w_ += weight;
  cos2_ += weight * c2;
  sin2_ += weight * s2;
  if (at_coulomb_limit(fn, ft, mu_)) sliding_ += weight;
  bin_w_[b] += weight;
  bin_fn_[b] += weight * fn;
  bin_ft_[b] += weight * ft;
  bin_l_[b] += weight * branch;
  contacts_.push_back({fn, branch, weight});
}

Fabric FabricAccumulator::finish() const {
  Fabric f;
  f.fn_hist.assign(Fabric::kFnBins, 0.0);
  f.contacts = w_;
  if (!(w_ > 0)) return f;
  // <cos 2theta> = (a_c / 2) cos 2theta_c, <sin 2theta> = (a_c / 2) sin 2theta_c.
  const double c = cos2_ / w_, s = sin2_ / w_;
  f.contact = {2 * std::hypot(c, s), half_angle(s, c)};
  const Harmonic hn = fit(bin_fn_, bin_w_, true);
  if (hn.ok && hn.c0 > 0) {
    f.normal_force = {std::hypot(hn.A, hn.B) / hn.c0, half_angle(hn.B, hn.A)};
    // ft = -f0 a_t sin 2(theta - theta_t) = f0 a_t (sin 2theta_t cos 2theta - cos 2theta_t sin 2theta).
    const Harmonic ht = fit(bin_ft_, bin_w_, false);
    if (ht.ok) f.tangential_force = {std::hypot(ht.A, ht.B) / hn.c0, half_angle(ht.A, -ht.B)};
  }
  const Harmonic hl = fit(bin_l_, bin_w_, true);
  if (hl.ok && hl.c0 > 0) f.branch = {std::hypot(hl.A, hl.B) / hl.c0, half_angle(hl.B, hl.A)};
  f.sff_q_over_p = 0.5 * (f.contact.along_y() + f.normal_force.along_y() + f.tangential_force.along_y() +
                          f.branch.along_y());
  f.sliding_fraction = sliding_ / w_;
  double fn_sum = 0;
  for (const Contact& k : contacts_) fn_sum += k.w * k.fn;
  f.mean_fn = fn_sum / w_;
  double trace = 0, strong = 0;
  for (const Contact& k : contacts_) {
    const double x = k.w * k.fn * k.branch;
    trace += x;
    if (k.fn > f.mean_fn) strong += x;
    const double r = f.mean_fn > 0 ? k.fn / f.mean_fn : 0;
    const int b = static_cast<int>(r / Fabric::kFnBinWidth);
    if (b < Fabric::kFnBins) f.fn_hist[b] += k.w;
    else f.fn_overflow += k.w;
  }
  f.strong_share = trace > 0 ? strong / trace : 0;
  return f;
}

}  // namespace granlab
