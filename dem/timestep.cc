#include "dem/timestep.h"

#include <algorithm>
#include <cmath>

namespace granlab {

double max_contact_frequency(const BodyStiffnessInput& in, double kn, double ks, double overlap_ratio) {
  const std::size_t n = in.radius.size();
  if (n == 0) return 0.0;
  // The lightest body dominates (omega^2 ~ 1/R^2 for disks); pair it with
  // every body, rigid pistons included, since larger partners are stiffer.
  std::size_t a = 0;
  for (std::size_t k = 1; k < n; ++k)
    if (in.w_tangent[k] > in.w_tangent[a]) a = k;
  double w2 = 0.0;
  for (std::size_t b = 0; b < n; ++b) {
    const double ra = in.radius[a], rb = in.radius[b];
    const double reff = ra * rb / (ra + rb);
    const double sq = std::sqrt(reff * overlap_ratio * (ra + rb));
    const double wn = 1.5 * kn * sq * (in.w_normal[a] + in.w_normal[b]);
    const double wt = ks * sq * (in.w_tangent[a] + in.w_tangent[b]);
    w2 = std::max({w2, wn, wt});
  }
  return std::sqrt(w2);
}

}  // namespace granlab
