// Contact-angle histogram and its Shannon entropy (docs/physics.md,
// Measurements; study's Eq. 10):  S = -sum_k P_k ln P_k,  P_k = n_k / sum_j n_j,
// with 0 ln 0 = 0. S is dimensionless (nats); a histogram of N bins has
// 0 <= S <= ln N.
//
// Angle convention (radians). A contact normal n and -n describe the same
// contact line, so the angle is that of the line, folded into [-pi/2, pi/2):
//   phi = atan2(nx, ny), then shifted by +-pi into [-pi/2, pi/2).
// phi is measured from the vertical (+y, the loading axis) towards +x: a line
// whose upward-pointing end (ny > 0) leans towards +x has phi > 0; a vertical
// normal has phi = 0. A horizontal normal, (1, 0) or (-1, 0), is phi = -pi/2
// (never +pi/2: the interval is half open, and -pi/2 and +pi/2 are the same
// line). Normals just below the horizontal on the +x side, e.g. (1, -1e-9),
// fold to just above -pi/2; those just above it, (1, +1e-9), to just below
// +pi/2 — the ends of the range are neighbours.
//
// Bins: N equal bins of width w = pi/N; bin k holds [-pi/2 + k w,
// -pi/2 + (k+1) w). Angles that lie on a bin edge in exact arithmetic (the
// directions of a perfect lattice, e.g. 30 deg with 36 bins) come out of
// atan2 an ulp or so either side of it; an angle within 1e-9 bin widths below
// an edge is therefore counted in the bin above the edge, so exact lattice
// directions land deterministically in the bin that starts at them (and an
// angle that would reach the top edge +pi/2 wraps to bin 0, with -pi/2).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "common/status.h"

namespace granlab {

// Folds any finite angle (radians) into [-pi/2, pi/2) modulo pi.
double fold_angle_half_open(double phi);

// Angle of the contact line with normal (nx, ny) from the vertical, folded as
// above. Any non-zero length is accepted (only the direction matters); a zero
// or non-finite normal is an InvalidArgument error, never an angle.
Result<double> contact_angle_from_vertical(double nx, double ny);

class AngleHistogram {
 public:
  // n_bins >= 1 (scene key angle_bins, default 36).
  static Result<AngleHistogram> make(int n_bins);
  // Restores a stored histogram; counts.size() is the bin count (>= 1).
  static Result<AngleHistogram> from_counts(std::vector<std::uint64_t> counts);

  int n_bins() const { return static_cast<int>(counts_.size()); }
  double bin_width() const;        // pi / N, radians
  double bin_lower(int k) const;   // lower edge of bin k, radians
  double bin_center(int k) const;  // centre of bin k, radians

  // Bin of an angle (any finite value; folded first). Non-finite -> error.
  Result<int> bin_of(double phi) const;

  Status add_angle(double phi, std::uint64_t count = 1);
  Status add_normal(double nx, double ny, std::uint64_t count = 1);

  const std::vector<std::uint64_t>& counts() const { return counts_; }
  std::uint64_t total() const;

  // P_k = n_k / total. An empty histogram is a FailedPrecondition error.
  Result<std::vector<double>> probabilities() const;

 private:
  explicit AngleHistogram(std::vector<std::uint64_t> c) : counts_(std::move(c)) {}
  std::vector<std::uint64_t> counts_;
};

// S = -sum P_k ln P_k of a probability vector: every P_k finite and >= 0 and
// sum P_k = 1 within 1e-9 (a vector of counts is rejected, not normalised, so
// that a caller's mix-up is an error rather than a wrong number).
Result<double> shannon_entropy(std::span<const double> probabilities);

// Entropy of the histogram's probabilities; an empty histogram is an error.
Result<double> shannon_entropy(const AngleHistogram& histogram);

}  // namespace granlab
