// Building a packing: the deposit, the pistons, trimming and the clumps'
// void closing (System::build, System::from_layout), all before the protocol's
// first state. The rest of System is in system.cc, its checkpoint in
// checkpoint.cc.
#include <algorithm>
#include <cmath>

#include "dem/deposition.h"
#include "dem/integrate.h"
#include "dem/math_constants.h"
#include "dem/measure.h"
#include "dem/radii.h"
#include "dem/system.h"

namespace granlab {
namespace {

double sphere_mass(double r, double rho) { return 4.0 / 3.0 * kPi * r * r * r * rho; }

}  // namespace

Result<System> System::build(const Scene& scene) {
  if (Status st = scene.validate(); !st.ok()) return st;
  Rng rng(static_cast<std::uint64_t>(scene.seed));
  const double rmax = scene.r_max();
  // Clumps are deposited as their circumscribed disks (geometric deposition
  // of non-convex bodies is out of scope) and then closed up to the onset of
  // load (close_clump_voids). bf = circumscribed radius / member-disk radius.
  const double bf = scene.clumps() ? 1.0 + 2.0 * scene.angularity / std::sqrt(3.0) : 1.0;
  DepositionInput in;
  in.width = scene.width_rmax * rmax;
  // Deposit past H, then trim at H (below): the rough surface of a
  // ballistic pile must be covered everywhere by the top piston.
  in.height = (scene.height_rmax + 3.0 * scene.piston_rmax) * rmax;
  in.max_grains = scene.max_grains;
  const double r_av = scene.r_av, delta = scene.polydispersity;
  in.next_radius = [r_av, delta, bf](Rng& g) { return sample_radius(r_av, delta, g) * bf; };
  Result<Deposit> dep = deposit(in, rng);
  if (!dep.ok()) return dep.status();
  const Deposit& d = dep.value();

  Layout lay;
  lay.width = in.width;
  // A ballistic pile's surface is rough, by more than a piston's thickness
  // in places: a top piston cut at max(y + r) - slab would have holes over the
  // valleys, through which sample grains are squeezed out under load. So the
  // pile is trimmed at the lowest point of its surface (the minimum over
  // columns 2 Rmax wide of the highest grain top), which makes the top
  // piston a complete layer; grains above that level (or above H, whichever
  // is lower) are discarded.
  const double col_w = 2.0 * rmax;
  const int ncol = std::max(1, static_cast<int>(in.width / col_w));
  std::vector<double> col_top(ncol, 0.0);
  for (std::size_t k = 0; k < d.x.size(); ++k) {
    const int c = std::min(ncol - 1, static_cast<int>(d.x[k] / in.width * ncol));
    col_top[c] = std::max(col_top[c], d.y[k] + d.r[k]);
  }
  const double top = std::min(scene.height_rmax * rmax, *std::min_element(col_top.begin(), col_top.end()));
  const double slab = scene.piston_rmax * rmax;
  lay.grains.reserve(d.x.size());
  for (std::size_t k = 0; k < d.x.size(); ++k) {
    if (d.y[k] > top) continue;
    GrainSpec g;
    g.x = d.x[k];
    g.y = d.y[k];
    g.r = d.r[k] / bf;
    g.group = d.y[k] < slab ? 1 : (d.y[k] >= top - slab ? 2 : 0);
    if (scene.clumps()) g.theta = rng.uniform(0.0, 2.0 * kPi);
    lay.grains.push_back(g);
  }
  Result<System> sys = from_layout(scene, lay);
  if (!sys.ok() || !scene.clumps()) return sys;
  if (Status st = sys->close_clump_voids(); !st.ok()) return st;
  return sys;
}

// Circumscribed disks leave space the clumps' real shapes do not fill (at
// beta = 0.9 the clumps' porosity is near 0.5, and eps_max = 0.15 of the
// protocol would end before any load). The sample is closed before the
// protocol starts: affine strain steps (0.5% of the height while the pistons
// carry nothing, 0.1% once they do), each followed by a quick-min relaxation
// (quench_clumps(); no damping model needed), until both pistons carry sigma_unload,
// the stress every later cycle starts from. A packing at the mere onset of
// load is not enough: it is fragile, and the first relaxation of the protocol
// un-jams it into a gas (seen at beta = 0.9). The protocol's eps = 0 is that
// state, as for disks it is the deposited one; the clock and step count
// restart at zero.
Status System::close_clump_voids() {
  // Closing is the rest of the deposit, and frictionless like it: the
  // protocol starts, as for disks, from a packing without tangential
  // history. (With friction the closed packing holds loaded springs out of
  // balance and its first relaxation un-jams it into a gas that Cundall
  // damping, which acts on forces only, cannot stop: seen at beta = 0.9.)
  law_.cp.mu = 0.0;
  // The quick-min of quench_clumps() stops bodies; at the end all are at rest.
  struct AtRest {
    System& s;
    ~AtRest() {
      s.law_.cp.mu = s.scene_.mu;
      std::fill(s.s_.history.begin(), s.s_.history.end(), 0.0);
      for (std::size_t b = 0; b < s.s_.nb_sample; ++b) s.s_.b.vx[b] = s.s_.b.vy[b] = s.s_.b.omega[b] = 0.0;
      clumps_scatter(s.s_, 0, s.s_.nb_sample, false);
      s.refresh_forces();
    }
  } at_rest{*this};
  const double target = scene_.sigma_unload_mpa * 1e6 * width_ * 2.0 * scene_.r_av;  // N (stress x W t)
  double closed = 0.0;  // strain applied so far
  while (closed < 0.6) {  // far beyond any void a deposit of circumscribed disks leaves
    for (int q = 0; q < 100; ++q) {
      if (Status st = run(20); !st.ok()) return st;
      quench_clumps();
    }
    const double f = std::min(-piston_force(0), piston_force(1));
    if (f >= target) {
      s_.time = 0;
      s_.steps = 0;
      return Status::Ok();
    }
    const double step = f > 1e-3 * target ? 0.001 : 0.005;
    double fb = 0, ft = 0;
    sample_height(*this, &fb, &ft);
    strain_y(step, 0.5 * (fb + ft));
    closed += step;
  }
  return Status::Numerical("clumps: the deposit carries no load after closing it by 60% of its height (angularity " +
                           std::to_string(scene_.angularity) + ")");
}

// Quick-min on the sample clumps: a body moving against its force (or
// turning against its torque) is stopped; the others keep going downhill. A
// minimiser that needs no damping model and leaves the contact law alone.
void System::quench_clumps() {
  BodyArrays& B = s_.b;
  for (std::size_t b = 0; b < s_.nb_sample; ++b) {
    if (B.vx[b] * B.fx[b] + B.vy[b] * B.fy[b] < 0.0) B.vx[b] = B.vy[b] = 0.0;
    if (B.omega[b] * B.torque[b] < 0.0) B.omega[b] = 0.0;
  }
  clumps_scatter(s_, 0, s_.nb_sample, false);
}

namespace {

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
