#include "dem/restitution.h"

#include <cmath>

namespace granlab {

double tsuji_restitution(double c) {
  if (c <= 0.0) return 1.0;
  // Impact at unit speed into s >= 0; the contact ends when s returns to 0
  // or when the (clamped, never attractive) force vanishes with s' < 0... the
  // latter means the grains separate with the speed they have then.
  auto acc = [c](double s, double v) {
    const double sp = s > 0.0 ? s : 0.0;
    double f = -std::pow(sp, 1.5) - c * std::pow(sp, 0.25) * v;
    return f < 0.0 ? f : 0.0;  // never attractive
  };
  double s = 0.0, v = 1.0;
  // Undamped contact lasts ~3.2 time units at unit speed; 2e5 RK4 steps over
  // the contact resolve e to ~1e-9.
  const double h = 2e-5;
  for (int k = 0; k < 2000000; ++k) {
    const double k1s = v, k1v = acc(s, v);
    const double k2s = v + 0.5 * h * k1v, k2v = acc(s + 0.5 * h * k1s, v + 0.5 * h * k1v);
    const double k3s = v + 0.5 * h * k2v, k3v = acc(s + 0.5 * h * k2s, v + 0.5 * h * k2v);
    const double k4s = v + h * k3v, k4v = acc(s + h * k3s, v + h * k3v);
    const double s1 = s + h / 6.0 * (k1s + 2 * k2s + 2 * k3s + k4s);
    const double v1 = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    if (v1 < 0.0 && acc(s1, v1) >= 0.0) return -v1;  // force vanished: separation
    if (s1 <= 0.0) {
      // Linear interpolation of v at the crossing.
      const double frac = s / (s - s1);
      return -(v + frac * (v1 - v));
    }
    s = s1;
    v = v1;
  }
  return 0.0;  // overdamped: never comes back
}

double tsuji_coefficient(double e) {
  if (e >= 1.0) return 0.0;
  double lo = 0.0, hi = 1.0;
  while (tsuji_restitution(hi) > e) hi *= 2.0;
  for (int it = 0; it < 60 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (tsuji_restitution(mid) > e ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace granlab
