// Fabric and force anisotropies of a packing (Rothenburg & Bathurst 1989,
// Geotechnique 39:601; in 2D as Radjai et al. 1998 use them): why the
// macroscopic friction is what it is. Over the contacts between sample
// grains that carry a force, with the contact normal n at angle theta in
// [0, pi) (n and -n are one direction):
//
//   contact normals     E(theta)   = (1/pi) [1 + a_c cos 2(theta - theta_c)]
//   mean normal force   fn(theta)  = f0 [1 + a_n cos 2(theta - theta_n)]
//   mean tangential     ft(theta)  = -f0 a_t sin 2(theta - theta_t)
//   mean branch length  l(theta)   = l0 [1 + a_l cos 2(theta - theta_l)]
//
// a_c and theta_c come from the fabric tensor <n n> (exact, no bins); the
// other three from least-squares harmonic fits of the angle-resolved means
// over `bins` bins of [0, pi) (bins without a contact are left out). ft is
// the component of the force on j from i along t = n rotated by +90 degrees,
// n pointing from i to j. To first order in the anisotropies, for coaxial
// directions, (s1 - s2)/(s1 + s2) = (a_c + a_n + a_t + a_l)/2; projected on
// the loading axis y, the stress-force-fabric estimate of
// q/p = (s_yy - s_xx)/(s_yy + s_xx) is half the sum of a_k cos 2(theta_k - 90 deg).
//
// Contacts may carry weights (a clump's member contacts share one physical
// contact: clump_contacts.h); every sum is weighted.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

namespace granlab {

// A contact at its Coulomb limit, to round-off: what the sliding fraction
// counts and a snapshot's sliding flag marks. A contact without normal force
// (a tangency) never slides; at mu = 0 every loaded contact is at the limit.
inline bool at_coulomb_limit(double fn, double ft, double mu) {
  return fn > 0 && std::fabs(ft) >= (1 - 1e-9) * mu * fn;
}

struct Anisotropy {
  double a = 0;      // amplitude, >= 0
  double theta = 0;  // direction of the maximum, radians in [0, pi)
  // a cos 2(theta - 90 deg): the part along the loading axis y.
  double along_y() const;
};

struct Fabric {
  double contacts = 0;  // weighted count of the force-carrying sample-sample contacts
  Anisotropy contact, normal_force, tangential_force, branch;
  double sff_q_over_p = 0;     // half the sum of the four along_y()
  double sliding_fraction = 0; // contacts at_coulomb_limit()
  double strong_share = 0;     // share of sum fn l (the stress's trace) carried by fn > <fn>
  double mean_fn = 0;          // N
  // P(fn / <fn>) in bins of kFnBinWidth from 0; beyond the last: fn_overflow.
  static constexpr int kFnBins = 25;
  static constexpr double kFnBinWidth = 0.2;
  std::vector<double> fn_hist;  // weighted counts
  double fn_overflow = 0;
};

class FabricAccumulator {
 public:
  explicit FabricAccumulator(int bins = 36, double mu = 0);
  // One contact: unit normal (i -> j), normal force, tangential component
  // along t (as above), branch length, weight.
  void add(double nx, double ny, double fn, double ft, double branch, double weight = 1.0);
  Fabric finish() const;

 private:
  struct Contact {
    double fn, branch, w;
  };
  int bins_;
  double mu_;
  double w_ = 0, cos2_ = 0, sin2_ = 0, sliding_ = 0;
  std::vector<double> bin_w_, bin_fn_, bin_ft_, bin_l_;  // weighted sums per bin
  std::vector<Contact> contacts_;                        // for <fn>-relative measures
};

}  // namespace granlab
