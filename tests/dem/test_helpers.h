// Small builders shared by the core's physics tests.
#pragma once

#include <gtest/gtest.h>

#include "dem/math_constants.h"
#include "dem/rng.h"
#include "dem/system.h"

namespace granlab::testing {

// Table I material, no dissipation at all (gamma = 0, damping none).
inline Scene undamped_scene(double mu, bool rotation) {
  Scene s;
  s.mu = mu;
  s.rotation = rotation;
  s.damping = Damping::kNone;
  s.gamma_n = 0.0;
  s.gamma_s = 0.0;
  s.polydispersity = 0.0;
  s.r_av = 1e-3;
  return s;
}

// A named composition of bodies for parameterised tests, on the undamped
// material above; the name is the test's.
struct Bodies {
  const char* name;
  double mu;
  bool rotation;
  double angularity;
  Damping damping = Damping::kNone;

  Scene scene() const {
    Scene s = undamped_scene(mu, rotation);
    s.angularity = angularity;
    s.damping = damping;
    return s;
  }
};
inline std::string bodies_name(const ::testing::TestParamInfo<Bodies>& i) { return i.param.name; }

// A small box of the default material and damping, seed 7.
inline Scene small_box(double width_rmax, double height_rmax, double mu, bool rotation, double angularity) {
  Scene s;
  s.width_rmax = width_rmax;
  s.height_rmax = height_rmax;
  s.mu = mu;
  s.rotation = rotation;
  s.angularity = angularity;
  s.seed = 7;
  return s;
}

inline System make(const Scene& s, const Layout& l) {
  auto r = System::from_layout(s, l);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return std::move(r).value();
}

// An nx x ny square arrangement of jittered disks (radius r(1 - delta u)),
// the bottom and top rows as pistons, random velocities and spins.
struct GridLayout {
  double spacing = 0.99;  // centre distance / 2r (< 1: compressed)
  double y_squeeze = 0.98;
  double delta = 0.3;
  double jitter = 0.05;   // of the spacing, in x
  double speed = 0.01;    // m/s, uniform in [-speed/2, speed/2] per component
  double spin = 0.0;      // rad/s, the same for omega (0: no draw)
};
inline Layout grid_layout(int nx, int ny, double r, std::uint64_t seed, const GridLayout& o = {}) {
  Rng rng(seed);
  Layout l;
  const double a = 2.0 * r * o.spacing;
  l.width = nx * a;
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      GrainSpec g;
      g.r = r * (1.0 - o.delta * rng.uniform());
      g.x = (ix + 0.5 + o.jitter * (rng.uniform() - 0.5)) * a;
      g.y = (iy + 0.5) * a * o.y_squeeze;
      g.vx = o.speed * (rng.uniform() - 0.5);
      g.vy = o.speed * (rng.uniform() - 0.5);
      if (o.spin != 0.0) g.omega = o.spin * (rng.uniform() - 0.5);
      g.group = iy == 0 ? 1 : (iy == ny - 1 ? 2 : 0);
      l.grains.push_back(g);
    }
  return l;
}

inline double mass(double r, double rho) { return 4.0 / 3.0 * kPi * r * r * r * rho; }

}  // namespace granlab::testing
