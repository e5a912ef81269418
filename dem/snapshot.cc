#include "dem/snapshot.h"

#include <cmath>

#include "dem/fabric.h"

namespace granlab {

SnapshotRecord take_snapshot(const System& sys, const StateMeasure& m, int cycle, std::int64_t index, bool load,
                             std::string label) {
  const State& s = sys.state();
  const ParticleArrays& p = s.p;
  const Scene& sc = sys.scene();
  SnapshotRecord out;
  out.cycle = cycle;
  out.index = index;
  out.load = load;
  out.label = std::move(label);
  out.width = sys.width();
  out.r_max = sc.r_max();
  sample_height(sys, &out.face_bottom, &out.face_top);
  const bool clumps = sc.clumps();
  out.particles_per_body = clumps ? 3 : 1;
  const std::size_t n = p.size();
  out.x.resize(n);
  out.y.assign(p.y.begin(), p.y.end());
  out.r.assign(p.r.begin(), p.r.end());
  out.vx.assign(p.vx.begin(), p.vx.end());
  out.vy.assign(p.vy.begin(), p.vy.end());
  out.spin.assign(n, 0.0);
  out.group.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    // Positions are wrapped only at neighbour-list rebuilds; a picture wants
    // every centre inside the periodic cell.
    double x = std::fmod(p.x[i], out.width);
    if (x < 0) x += out.width;
    out.x[i] = x;
    out.group[i] = i < s.n_sample ? 0 : (i < s.n_bottom ? 1 : 2);
    // Clumps spin as bodies; pistons do not spin.
    if (i < s.n_sample && clumps && i / 3 < s.b.omega.size()) out.spin[i] = s.b.omega[i / 3];
    else if (i < s.n_sample && !clumps && i < p.omega.size()) out.spin[i] = p.omega[i];
  }
  out.grain_contacts = m.grain_contacts;
  out.grain_rattler = m.grain_rattler;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const ContactForce c = contact_at(sys, k);
    if (!c.touching) continue;  // as measure(): tangencies count, with zero force
    out.ci.push_back(s.pairs[k].i);
    out.cj.push_back(s.pairs[k].j);
    out.fn.push_back(c.fn);
    out.ft.push_back(c.f);
    out.overlap.push_back(c.xi);
    // The sliding fraction's test, on unweighted forces: a clump's member
    // weight scales f_n and f_t alike.
    out.sliding.push_back(at_coulomb_limit(c.fn, c.f, sc.mu));
  }
  return out;
}

}  // namespace granlab
