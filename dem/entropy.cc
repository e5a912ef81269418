#include "dem/entropy.h"

#include <cmath>
#include <string>

#include "dem/math_constants.h"

namespace granlab {

namespace {

constexpr double kHalfPi = kPi / 2.0;

// How close below a bin edge (in bin widths) an angle is taken to be on it.
// Far above atan2's rounding (~1e-16 rad) and far below any physical
// resolution of a contact direction.
constexpr double kEdgeSnap = 1e-9;

}  // namespace

double fold_angle_half_open(double phi) {
  // fmod keeps large inputs exact-ish; the two corrections cover the sign of
  // fmod's result and the rounding of phi + pi back onto +pi/2.
  double f = std::fmod(phi, kPi);           // (-pi, pi)
  if (f >= kHalfPi) f -= kPi;
  if (f < -kHalfPi) f += kPi;
  if (f >= kHalfPi) f = -kHalfPi;           // rounding of f + pi
  return f;
}

Result<double> contact_angle_from_vertical(double nx, double ny) {
  if (!std::isfinite(nx) || !std::isfinite(ny)) {
    return Status::InvalidArgument("contact normal is not finite: (" + std::to_string(nx) + ", " +
                                   std::to_string(ny) + ")");
  }
  if (nx == 0.0 && ny == 0.0) {
    return Status::InvalidArgument("contact normal is the zero vector: no direction");
  }
  // atan2(x, y), not atan2(y, x): the angle is measured from +y towards +x.
  return fold_angle_half_open(std::atan2(nx, ny));
}

Result<AngleHistogram> AngleHistogram::make(int n_bins) {
  if (n_bins < 1) {
    return Status::InvalidArgument("angle histogram n_bins must be >= 1, got " + std::to_string(n_bins));
  }
  return AngleHistogram(std::vector<std::uint64_t>(static_cast<std::size_t>(n_bins), 0));
}

Result<AngleHistogram> AngleHistogram::from_counts(std::vector<std::uint64_t> counts) {
  if (counts.empty()) return Status::InvalidArgument("angle histogram counts: need at least one bin");
  return AngleHistogram(std::move(counts));
}

double AngleHistogram::bin_width() const { return kPi / n_bins(); }

double AngleHistogram::bin_lower(int k) const { return -kHalfPi + k * bin_width(); }

double AngleHistogram::bin_center(int k) const { return -kHalfPi + (k + 0.5) * bin_width(); }

Result<int> AngleHistogram::bin_of(double phi) const {
  if (!std::isfinite(phi)) return Status::InvalidArgument("contact angle is not finite");
  const double f = fold_angle_half_open(phi);
  const int n = n_bins();
  const double x = (f + kHalfPi) / kPi * n;  // in [0, n] after rounding
  double k = std::floor(x);
  if (k + 1.0 - x < kEdgeSnap) k += 1.0;
  int kb = static_cast<int>(k);
  if (kb >= n) kb = 0;  // +pi/2 is the same line as -pi/2
  if (kb < 0) kb = 0;   // cannot happen after folding; guards rounding only
  return kb;
}

Status AngleHistogram::add_angle(double phi, std::uint64_t count) {
  auto k = bin_of(phi);
  if (!k.ok()) return k.status();
  counts_[static_cast<std::size_t>(*k)] += count;
  return Status::Ok();
}

Status AngleHistogram::add_normal(double nx, double ny, std::uint64_t count) {
  auto phi = contact_angle_from_vertical(nx, ny);
  if (!phi.ok()) return phi.status();
  return add_angle(*phi, count);
}

std::uint64_t AngleHistogram::total() const {
  std::uint64_t t = 0;
  for (auto c : counts_) t += c;
  return t;
}

Result<std::vector<double>> AngleHistogram::probabilities() const {
  const std::uint64_t t = total();
  if (t == 0) return Status::FailedPrecondition("angle histogram is empty: probabilities undefined");
  std::vector<double> p(counts_.size());
  const double inv = 1.0 / static_cast<double>(t);
  for (std::size_t k = 0; k < counts_.size(); ++k) p[k] = static_cast<double>(counts_[k]) * inv;
  return p;
}

Result<double> shannon_entropy(std::span<const double> probabilities) {
  if (probabilities.empty()) return Status::InvalidArgument("entropy: empty probability vector");
  double sum = 0.0;
  for (std::size_t k = 0; k < probabilities.size(); ++k) {
    const double p = probabilities[k];
    if (!std::isfinite(p) || p < 0.0) {
      return Status::InvalidArgument("entropy: probability " + std::to_string(k) + " is " +
                                     std::to_string(p) + " (must be finite and >= 0)");
    }
    sum += p;
  }
  if (std::abs(sum - 1.0) > 1e-9) {
    return Status::InvalidArgument("entropy: probabilities sum to " + std::to_string(sum) +
                                   ", not 1 (counts must be normalised first)");
  }
  // Neumaier summation: with many equal terms (a uniform histogram) plain
  // summation drifts by several ulps from ln N.
  double s = 0.0, comp = 0.0;
  for (double p : probabilities) {
    if (p == 0.0) continue;  // 0 ln 0 = 0
    const double term = -p * std::log(p);
    const double t = s + term;
    comp += (std::abs(s) >= std::abs(term)) ? (s - t) + term : (term - t) + s;
    s = t;
  }
  const double out = s + comp;
  return out > 0.0 ? out : 0.0;  // a single bin gives -1 ln 1 = -0
}

Result<double> shannon_entropy(const AngleHistogram& histogram) {
  auto p = histogram.probabilities();
  if (!p.ok()) return p.status();
  return shannon_entropy(std::span<const double>(*p));
}

}  // namespace granlab
