// Building the study's packing (packing.h): the deposit, the pistons,
// trimming and the clumps' void closing, all before the protocol's first
// state, over System's public interface.
#include <algorithm>
#include <cmath>

#include "dem/deposition.h"
#include "dem/integrate.h"
#include "dem/math_constants.h"
#include "dem/measure.h"
#include "dem/packing.h"
#include "dem/radii.h"
#include "dem/system.h"

namespace granlab {
namespace {

// Quick-min on the sample clumps: a body moving against its force (or
// turning against its torque) is stopped; the others keep going downhill. A
// minimiser that needs no damping model and leaves the contact law alone.
void quench_clumps(State& s) {
  BodyArrays& B = s.b;
  for (std::size_t b = 0; b < s.nb_sample; ++b) {
    if (B.vx[b] * B.fx[b] + B.vy[b] * B.fy[b] < 0.0) B.vx[b] = B.vy[b] = 0.0;
    if (B.omega[b] * B.torque[b] < 0.0) B.omega[b] = 0.0;
  }
  clumps_scatter(s, 0, s.nb_sample, false);
}

}  // namespace

Result<System> System::build(const Scene& scene) {
  if (Status st = scene.validate(); !st.ok()) return st;
  Result<Layout> lay = deposit_layout(scene);
  if (!lay.ok()) return lay.status();
  Result<System> sys = from_layout(scene, *lay);
  if (!sys.ok() || !scene.clumps()) return sys;
  if (Status st = close_clump_voids(*sys); !st.ok()) return st;
  return sys;
}

Result<Layout> deposit_layout(const Scene& scene) {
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
  return lay;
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
Status close_clump_voids(System& sys) {
  // Closing is the rest of the deposit, and frictionless like it: the
  // protocol starts, as for disks, from a packing without tangential
  // history. (With friction the closed packing holds loaded springs out of
  // balance and its first relaxation un-jams it into a gas that Cundall
  // damping, which acts on forces only, cannot stop: seen at beta = 0.9.)
  const ContactLaw law = sys.contact_law();
  ContactLaw frictionless = law;
  frictionless.cp.mu = 0.0;
  sys.set_contact_law(frictionless);
  // The quick-min of quench_clumps() stops bodies; at the end all are at rest.
  struct AtRest {
    System& sys;
    const ContactLaw& law;
    ~AtRest() {
      sys.set_contact_law(law);
      State& s = sys.mutable_state();
      std::fill(s.history.begin(), s.history.end(), 0.0);
      for (std::size_t b = 0; b < s.nb_sample; ++b) s.b.vx[b] = s.b.vy[b] = s.b.omega[b] = 0.0;
      clumps_scatter(s, 0, s.nb_sample, false);
      sys.refresh_forces();
    }
  } at_rest{sys, law};
  const Scene& scene = sys.scene();
  State& s = sys.mutable_state();
  const double target = scene.sigma_unload_mpa * 1e6 * sys.width() * 2.0 * scene.r_av;  // N (stress x W t)
  double closed = 0.0;  // strain applied so far
  while (closed < 0.6) {  // far beyond any void a deposit of circumscribed disks leaves
    for (int q = 0; q < 100; ++q) {
      if (Status st = sys.run(20); !st.ok()) return st;
      quench_clumps(s);
    }
    const double f = std::min(-sys.piston_force(0), sys.piston_force(1));
    if (f >= target) {
      s.time = 0;
      s.steps = 0;
      return Status::Ok();
    }
    const double step = f > 1e-3 * target ? 0.001 : 0.005;
    double fb = 0, ft = 0;
    sample_height(sys, &fb, &ft);
    sys.strain_y(step, 0.5 * (fb + ft));
    closed += step;
  }
  return Status::Numerical("clumps: the deposit carries no load after closing it by 60% of its height (angularity " +
                           std::to_string(scene.angularity) + ")");
}

}  // namespace granlab
