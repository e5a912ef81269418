// A System from a given configuration (System::from_layout): the layout's
// checks, the particle and body arrays, the composition. The packing the
// study deposits is packing.cc's.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "dem/integrate.h"
#include "dem/math_constants.h"
#include "dem/system.h"

namespace granlab {

namespace {

double sphere_mass(double r, double rho) { return 4.0 / 3.0 * kPi * r * r * r * rho; }

// The layout's grains: finite, radii > 0, groups 0..2, in a box wide enough
// for the minimum image (4 reaches of the largest grain); its largest radius.
Result<double> check_layout(const Scene& scene, const Layout& layout, double spacing) {
  if (Status st = scene.validate(); !st.ok()) return st;
  if (layout.grains.empty()) return Status::InvalidArgument("layout has no grains");
  if (!(std::isfinite(layout.width) && layout.width > 0))
    return Status::InvalidArgument("layout width = " + std::to_string(layout.width) + ": must be finite and > 0");
  double rmax = 0.0;
  for (std::size_t k = 0; k < layout.grains.size(); ++k) {
    const GrainSpec& g = layout.grains[k];
    if (!(std::isfinite(g.x) && std::isfinite(g.y) && std::isfinite(g.vx) && std::isfinite(g.vy) &&
          std::isfinite(g.omega) && std::isfinite(g.theta)))
      return Status::InvalidArgument("grain " + std::to_string(k) + ": non-finite position or velocity");
    if (!(std::isfinite(g.r) && g.r > 0))
      return Status::InvalidArgument("grain " + std::to_string(k) + ": radius " + std::to_string(g.r) + " must be > 0");
    if (g.group < 0 || g.group > 2)
      return Status::InvalidArgument("grain " + std::to_string(k) + ": group must be 0, 1 or 2");
    rmax = std::max(rmax, g.r);
  }
  const double reach = rmax * (1.0 + spacing);
  if (layout.width < 4.0 * reach) {
    std::ostringstream m;
    m << "box width " << layout.width << " m is narrower than 4 Rmax = " << 4.0 * reach
      << " m: the periodic minimum image would be ambiguous";
    return Status::InvalidArgument(m.str());
  }
  return rmax;
}

// Zeroed arrays for n_units grains of `per` particles each.
void allocate(State& s, std::size_t n_units, std::size_t per, bool rot, bool clumps) {
  const std::size_t np = n_units * per;
  ParticleArrays& p = s.p;
  for (auto* v : {&p.x, &p.y, &p.vx, &p.vy, &p.fx, &p.fy, &p.r}) v->assign(np, 0.0);
  p.id.resize(np);
  if (rot) {
    p.omega.assign(np, 0.0);
    p.torque.assign(np, 0.0);
  }
  if (clumps) {
    p.lx.resize(np);
    p.ly.resize(np);
    BodyArrays& B = s.b;
    for (auto* v : {&B.x, &B.y, &B.theta, &B.vx, &B.vy, &B.omega, &B.fx, &B.fy, &B.torque, &B.inv_mass,
                    &B.inv_inertia})
      v->assign(n_units, 0.0);
    B.id.resize(n_units);
  } else {
    p.inv_mass.assign(np, 0.0);
    if (rot) p.inv_inertia.assign(np, 0.0);
  }
}

// Grain u, layout grain `id`, as a disk (pistons fixed: no velocity, no inverse mass).
void place_disk(ParticleArrays& p, std::size_t u, const GrainSpec& g, std::size_t id, bool rot, double md) {
  const bool fixed = g.group != 0;
  p.x[u] = g.x;
  p.y[u] = g.y;
  p.r[u] = g.r;
  p.vx[u] = fixed ? 0.0 : g.vx;
  p.vy[u] = fixed ? 0.0 : g.vy;
  p.id[u] = static_cast<std::int64_t>(id);
  if (rot) p.omega[u] = fixed ? 0.0 : g.omega;
  p.inv_mass[u] = fixed ? 0.0 : 1.0 / md;
  if (rot) p.inv_inertia[u] = fixed ? 0.0 : 1.0 / (0.4 * md * g.r * g.r);
}

// Grain u, layout grain `id`, as a clump of three member disks spacing * R from its centroid.
void place_clump(State& s, std::size_t u, const GrainSpec& g, std::size_t id, double spacing, double md) {
  ParticleArrays& p = s.p;
  const bool fixed = g.group != 0;
  BodyArrays& B = s.b;
  const double dd = spacing * g.r;  // member centre distance from the centroid
  B.x[u] = g.x;
  B.y[u] = g.y;
  B.theta[u] = g.theta;
  B.vx[u] = fixed ? 0.0 : g.vx;
  B.vy[u] = fixed ? 0.0 : g.vy;
  B.omega[u] = fixed ? 0.0 : g.omega;
  B.id[u] = static_cast<std::int64_t>(id);
  // Mass and inertia of the three member disks (sphere masses), overlap
  // between members counted once per member, parallel-axis theorem
  // (docs/physics.md, Clumps).
  B.inv_mass[u] = fixed ? 0.0 : 1.0 / (3.0 * md);
  B.inv_inertia[u] = fixed ? 0.0 : 1.0 / (3.0 * (0.4 * md * g.r * g.r + md * dd * dd));
  for (std::size_t m = 0; m < 3; ++m) {
    const std::size_t k = 3 * u + m;
    const double a = kPi / 2.0 + 2.0 * kPi / 3.0 * static_cast<double>(m);
    p.lx[k] = dd * std::cos(a);
    p.ly[k] = dd * std::sin(a);
    p.r[k] = g.r;
    p.id[k] = 3 * static_cast<std::int64_t>(id) + static_cast<std::int64_t>(m);
  }
}

}  // namespace

Result<System> System::from_layout(const Scene& scene, const Layout& layout) {
  const bool clumps = scene.clumps();
  const double spacing = clumps ? 2.0 * scene.angularity / std::sqrt(3.0) : 0.0;  // centre offset / R
  GL_ASSIGN(const double rmax, check_layout(scene, layout, spacing));

  System sys;
  sys.scene_ = scene;
  sys.width_ = layout.width;
  sys.max_radius_ = rmax;
  sys.lever_ = rmax * spacing;
  State& s = sys.s_;
  const bool rot = scene.rotating();

  // Order: sample, bottom piston, top piston (stable within each group).
  std::vector<std::size_t> order;
  for (int grp = 0; grp < 3; ++grp)
    for (std::size_t k = 0; k < layout.grains.size(); ++k)
      if (layout.grains[k].group == grp) order.push_back(k);
  std::size_t counts[3] = {0, 0, 0};
  for (const GrainSpec& g : layout.grains) ++counts[g.group];

  const std::size_t per = clumps ? 3 : 1;
  allocate(s, order.size(), per, rot, clumps);
  for (std::size_t u = 0; u < order.size(); ++u) {
    const GrainSpec& g = layout.grains[order[u]];
    const double md = sphere_mass(g.r, scene.rho);
    if (!clumps) place_disk(s.p, u, g, order[u], rot, md);
    else place_clump(s, u, g, order[u], spacing, md);
  }
  s.n_sample = counts[0] * per;
  s.n_bottom = (counts[0] + counts[1]) * per;
  s.nb_sample = clumps ? counts[0] : 0;
  s.nb_bottom = clumps ? counts[0] + counts[1] : 0;
  if (clumps) clumps_scatter(s, 0, s.b.size(), true);
  if (Status st = sys.compose(); !st.ok()) return st;
  return sys;
}

}  // namespace granlab
