#include "dem/measure.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>

#include "dem/clump_contacts.h"
#include "dem/contact_model.h"
#include "dem/entropy.h"
#include "dem/math_constants.h"

namespace granlab {
namespace {


// Area of a disk (centre yc, radius r) below the line y.
double disk_area_below(double yc, double r, double y) {
  const double u = std::clamp((y - yc) / r, -1.0, 1.0);
  return r * r * (u * std::sqrt(1.0 - u * u) + std::asin(u) + 0.5 * kPi);
}

}  // namespace

ContactForce contact_at(const System& sys, std::size_t k) {
  const State& s = sys.state();
  const Pair& pr = s.pairs[k];
  const ParticleArrays& p = s.p;
  ContactForce c{};
  const auto [dx, dy] = separation(p, pr);
  const double d = std::sqrt(dx * dx + dy * dy);
  c.xi = pr.sumr - d;
  if (d == 0.0) return c;
  c.nx = dx / d;
  c.ny = dy / d;
  c.touching = c.xi > -kTouchTolerance * pr.sumr;
  if (c.xi <= 0.0) {
    c.xi = 0.0;
    return c;
  }
  Features f = sys.features();
  f.weighted = false;  // the contact's own force; a clump's weight is the caller's to apply
  const ContactKinematics kin{c.nx,
                              c.ny,
                              c.xi,
                              std::sqrt(c.xi) * pr.sqrt_reff,
                              p.vx[pr.j] - p.vx[pr.i],
                              p.vy[pr.j] - p.vy[pr.i],
                              f.rotation ? p.omega[pr.i] * p.r[pr.i] + p.omega[pr.j] * p.r[pr.j] : 0.0};
  double xs = f.tangential ? s.history[k] : 0.0;  // a copy: dt = 0 leaves it, but it is not ours to write
  const double eta = f.tsuji ? s.eta[k] : 0.0;
  const PairForce pf = visit_features(f, [&]<Features F>() {
    return ModelFor<F>::evaluate(sys.contact_law(), 0.0, kin, xs, eta, 1.0);
  });
  c.fn = pf.fn;
  c.f = pf.f;
  return c;
}

double clump_union_area(double beta) {
  static std::mutex mu;
  static std::map<double, double> cache;
  std::lock_guard<std::mutex> lock(mu);
  if (auto it = cache.find(beta); it != cache.end()) return it->second;
  // Chord length of the union at height y, integrated by Simpson's rule.
  const double dd = 2.0 * beta / std::sqrt(3.0);
  double cx[3], cy[3];
  for (int m = 0; m < 3; ++m) {
    const double a = kPi / 2 + 2 * kPi / 3 * m;
    cx[m] = dd * std::cos(a);
    cy[m] = dd * std::sin(a);
  }
  const double y0 = -dd - 1.0, y1 = dd + 1.0;
  const int n = 20000;
  auto chord = [&](double y) {
    std::pair<double, double> iv[3];
    int k = 0;
    for (int m = 0; m < 3; ++m) {
      const double h = 1.0 - (y - cy[m]) * (y - cy[m]);
      if (h > 0) iv[k++] = {cx[m] - std::sqrt(h), cx[m] + std::sqrt(h)};
    }
    for (int a = 1; a < k; ++a)  // insertion sort of at most 3 intervals
      for (int b = a; b > 0 && iv[b].first < iv[b - 1].first; --b) std::swap(iv[b], iv[b - 1]);
    double len = 0, lo = -1e300, hi = -1e300;
    for (int q = 0; q < k; ++q) {
      if (iv[q].first > hi) {
        if (hi > lo) len += hi - lo;
        lo = iv[q].first;
        hi = iv[q].second;
      } else {
        hi = std::max(hi, iv[q].second);
      }
    }
    if (hi > lo) len += hi - lo;
    return len;
  };
  const double h = (y1 - y0) / n;
  double sum = chord(y0) + chord(y1);
  for (int q = 1; q < n; ++q) sum += chord(y0 + q * h) * (q % 2 ? 4 : 2);
  const double area = sum * h / 3.0;
  cache[beta] = area;
  return area;
}

double sample_height(const System& sys, double* face_bottom, double* face_top) {
  const State& s = sys.state();
  const ParticleArrays& p = s.p;
  double fb = -1e300, ft = 1e300;
  for (std::size_t i = s.n_sample; i < s.n_bottom; ++i) fb = std::max(fb, p.y[i] + p.r[i]);
  for (std::size_t i = s.n_bottom; i < p.size(); ++i) ft = std::min(ft, p.y[i] - p.r[i]);
  if (s.n_bottom == s.n_sample || p.size() == s.n_bottom) {
    // No pistons (hand-made layouts): the extent of the sample.
    fb = 1e300;
    ft = -1e300;
    for (std::size_t i = 0; i < s.n_sample; ++i) {
      fb = std::min(fb, p.y[i] - p.r[i]);
      ft = std::max(ft, p.y[i] + p.r[i]);
    }
  }
  if (face_bottom) *face_bottom = fb;
  if (face_top) *face_top = ft;
  return ft - fb;
}

namespace {

// The study's line estimate of sigma_xx: the mean over the cuts of the x
// force across them, and its standard error.
void set_line_stress(StateMeasure& m, const std::vector<double>& cut_force, double t) {
  const auto cuts = static_cast<std::int64_t>(cut_force.size());
  double mean = 0, var = 0;
  for (double f : cut_force) mean += f;
  mean /= static_cast<double>(cuts);
  for (double f : cut_force) var += (f - mean) * (f - mean);
  m.line_cuts = cuts;
  m.sigma_xx_line = mean / (m.height * t);
  m.sigma_xx_line_err =
      cuts > 1 ? std::sqrt(var / static_cast<double>(cuts - 1) / static_cast<double>(cuts)) / (m.height * t) : 0.0;
}

// Adds Fx, the x force on the grain right of it, to each cut x_m = (m + 1/2) W / M
// between grains centred at xa and xb (xb + shift: its image next to xa).
void add_cut_force(std::vector<double>& cut_force, double W, double xa, double xb, double shift, double Fx) {
  const auto cuts = static_cast<std::int64_t>(cut_force.size());
  const double xi_w = xa - std::floor(xa / W) * W;
  const double dxp = xb - xa + shift;
  const double lo = dxp > 0 ? xi_w : xi_w + dxp, hi = dxp > 0 ? xi_w + dxp : xi_w;
  const double per = static_cast<double>(cuts) / W;
  const auto k0 = static_cast<std::int64_t>(std::floor(lo * per - 0.5)) + 1;
  const auto k1 = static_cast<std::int64_t>(std::floor(hi * per - 0.5));
  for (std::int64_t q = k0; q <= k1; ++q) cut_force[static_cast<std::size_t>(((q % cuts) + cuts) % cuts)] += dxp > 0 ? Fx : -Fx;
}

// A contact's overlap ratio xi / (R_i + R_j) into the maximum and the histogram.
void count_overlap(StateMeasure& m, const MeasureParams& prm, double ratio) {
  m.overlap_max = std::max(m.overlap_max, ratio);
  const int ob = static_cast<int>(ratio / prm.overlap_hist_max * prm.overlap_bins);
  if (ob < prm.overlap_bins) ++m.overlap_counts[ob];
  else ++m.overlap_overflow;
}

// Love–Weber from the sample grains' own contacts: sum over sample grains
// of -f (x_c - x_g), x_c at the middle of the overlap.
struct LoveWeber {
  double xx = 0, yy = 0, xy = 0;

  // The contact of pair pr with force F on j from i; i_s, j_s: which of the
  // two are sample grains.
  void add_contact(const State& s, bool clumps, const Pair& pr, const ContactForce& c, double Fx, double Fy, bool i_s,
                   bool j_s) {
    const ParticleArrays& p = s.p;
    const double xcx = p.x[pr.i] + (p.r[pr.i] - 0.5 * c.xi) * c.nx, xcy = p.y[pr.i] + (p.r[pr.i] - 0.5 * c.xi) * c.ny;
    auto centre = [&](std::int32_t q, double& gx, double& gy) {
      if (clumps) {  // disks and their body share one image (wrapped together)
        gx = s.b.x[q / 3];
        gy = s.b.y[q / 3];
      } else {
        gx = p.x[q];
        gy = p.y[q];
      }
    };
    if (i_s) {  // force on i is -F
      double gx, gy;
      centre(pr.i, gx, gy);
      const double ax = xcx - gx, ay = xcy - gy;
      xx += Fx * ax;
      yy += Fy * ay;
      xy += 0.5 * (Fx * ay + Fy * ax);
    }
    if (j_s) {  // force on j is +F; its image of the contact point is shifted by -shift
      double gx, gy;
      centre(pr.j, gx, gy);
      const double ax = xcx - pr.shift - gx, ay = xcy - gy;
      xx -= Fx * ax;
      yy -= Fy * ay;
      xy -= 0.5 * (Fx * ay + Fy * ax);
    }
  }
};

// The contact-angle counts and their entropy (none without contacts).
Status set_angles(StateMeasure& m, const AngleHistogram& hist) {
  m.angle_counts = hist.counts();
  if (hist.total() > 0) {
    auto e = shannon_entropy(hist);
    if (!e.ok()) return e.status();
    m.entropy = e.value();
  }
  return Status::Ok();
}

// Porosity between the faces; union_ratio: a grain's area over the sum of
// its member disks' (1 for disks).
double porosity(const State& s, const StateMeasure& m, double union_ratio, double area) {
  const ParticleArrays& p = s.p;
  double solid = 0;
  for (std::size_t i = 0; i < s.n_sample; ++i)
    solid += disk_area_below(p.y[i], p.r[i], m.face_top) - disk_area_below(p.y[i], p.r[i], m.face_bottom);
  return 1.0 - solid * union_ratio / area;
}

// Z from the contacts per sample grain, and Z without rattlers from the
// links (sample grain, other grain or -1 for a piston).
void set_coordination(StateMeasure& m, const std::vector<std::int32_t>& count,
                      const std::vector<std::pair<std::int32_t, std::int32_t>>& links) {
  // Z with piston contacts, pistons not counted as grains.
  const std::size_t n_grains = count.size();
  std::int64_t zsum = 0;
  for (auto c : count) zsum += c;
  m.coordination = n_grains ? static_cast<double>(zsum) / static_cast<double>(n_grains) : 0.0;
  // Rattlers: fewer than 2 contacts, removed iteratively.
  {
    std::vector<std::vector<std::int32_t>> adj(n_grains);
    for (auto [a, b] : links) {
      adj[a].push_back(b);
      if (b >= 0) adj[b].push_back(a);
    }
    std::vector<std::int32_t> deg = count;
    std::vector<char> gone(n_grains, 0);
    std::vector<std::int32_t> queue;
    for (std::size_t g = 0; g < n_grains; ++g)
      if (deg[g] < 2) {
        gone[g] = 1;
        queue.push_back(static_cast<std::int32_t>(g));
      }
    while (!queue.empty()) {
      const std::int32_t g = queue.back();
      queue.pop_back();
      for (std::int32_t o : adj[g])
        if (o >= 0 && !gone[o] && --deg[o] < 2) {
          gone[o] = 1;
          queue.push_back(o);
        }
    }
    std::int64_t kept = 0, ksum = 0;
    for (std::size_t g = 0; g < n_grains; ++g)
      if (!gone[g]) {
        ++kept;
        ksum += deg[g];
      }
    m.grain_rattler.assign(gone.begin(), gone.end());
    m.rattlers = static_cast<std::int64_t>(n_grains) - kept;
    m.coordination_no_rattlers = kept ? static_cast<double>(ksum) / static_cast<double>(kept) : 0.0;
    m.rattler_fraction = n_grains ? static_cast<double>(m.rattlers) / static_cast<double>(n_grains) : 0.0;
  }
  std::int64_t n0 = 0, n1 = 0;
  for (auto c : count) n0 += c == 0, n1 += c == 1;
  const std::int64_t nm = static_cast<std::int64_t>(n_grains) - n0 - n1;
  m.mechanical_coordination = nm > 0 ? static_cast<double>(zsum - n1) / static_cast<double>(nm) : 0.0;
  m.grain_contacts = count;
}

// Strain and sigma_yy from the pistons.
Status set_piston_stress(const System& sys, const MeasureParams& prm, StateMeasure& m) {
  const double W = sys.width(), t = 2.0 * sys.scene().r_av;
  m.height = sample_height(sys, &m.face_bottom, &m.face_top);
  if (!(m.height > 0)) return Status::Numerical("sample height is not positive: the pistons crossed");
  m.eps_yy = prm.h0 > 0 ? (prm.h0 - m.height) / prm.h0 : 0.0;
  // The sample above the bottom piston pushes it down, the top one up.
  m.sigma_yy_bottom = -sys.piston_force(0) / (W * t);
  m.sigma_yy_top = sys.piston_force(1) / (W * t);
  m.sigma_yy = 0.5 * (m.sigma_yy_bottom + m.sigma_yy_top);
  return Status::Ok();
}

// What one pass over the contacts gathers for the state's measures.
struct ContactPass {
  std::vector<std::int32_t> count;                            // contacts per sample grain
  std::vector<std::pair<std::int32_t, std::int32_t>> links;  // sample grain, other grain (or -1 for a piston)
  std::vector<double> cut_force;                              // x force across each cut
  LoveWeber lw;
  FabricAccumulator fabric;
  double ov_sum = 0;
};

Status pass_over_contacts(const System& sys, const MeasureParams& prm, StateMeasure& m, AngleHistogram& hist,
                          ContactPass& cp) {
  const State& s = sys.state();
  const ParticleArrays& p = s.p;
  const bool clumps = sys.scene().clumps();
  const double W = sys.width();
  auto grain_of = [clumps](std::int32_t particle) { return clumps ? particle / 3 : particle; };
  // Clumps: member contacts carry their weights (forces, stresses) and are
  // counted once per physical contact (Z, angles, overlaps); see clump_contacts.h.
  std::vector<double> weight;
  std::vector<char> counted;
  if (clumps) clump_contact_weights(s, W, weight, &counted);

  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const Pair& pr = s.pairs[k];
    const bool i_s = static_cast<std::size_t>(pr.i) < s.n_sample, j_s = static_cast<std::size_t>(pr.j) < s.n_sample;
    if (!i_s && !j_s) continue;
    ContactForce c = contact_at(sys, k);
    if (!c.touching) continue;
    if (i_s && j_s && c.xi > 0.0) {
      // Branch: centre to centre (a clump's: body to body, j's image beside i).
      double branch = pr.sumr - c.xi;
      if (clumps) {
        const double bx = s.b.x[pr.j / 3] + pr.shift - s.b.x[pr.i / 3], by = s.b.y[pr.j / 3] - s.b.y[pr.i / 3];
        branch = std::hypot(bx, by);
      }
      // -f: the component along t = (-ny, nx) of the force on j (fabric.h).
      cp.fabric.add(c.nx, c.ny, c.fn, -c.f, branch, clumps ? weight[k] : 1.0);
    }
    if (clumps) {
      c.fn *= weight[k];
      c.f *= weight[k];
    }
    if (!clumps || counted[k]) {
      ++m.contacts;
      const double ratio = c.xi / pr.sumr;
      cp.ov_sum += ratio;
      count_overlap(m, prm, ratio);
      GL_TRY(hist.add_normal(c.nx, c.ny));
      const std::int32_t gi = grain_of(pr.i), gj = grain_of(pr.j);
      if (i_s) ++cp.count[gi];
      if (j_s) ++cp.count[gj];
      cp.links.emplace_back(i_s ? gi : gj, i_s && j_s ? gj : -1);
    }

    if (c.xi <= 0.0) continue;  // touching only: no force
    // Force on j from i: F = fn n - f t, t = (-ny, nx).
    const double Fx = c.fn * c.nx + c.f * c.ny, Fy = c.fn * c.ny - c.f * c.nx;
    // Study's line at each cut x_m = (m + 1/2) W / M: x components that grains
    // left of it exert on grains right of it (on j if i is left, else on i).
    // A grain is on the side of its centre: for a clump, its body's centre,
    // so a clump across a cut is wholly on one side. (Sided by member disks,
    // the force a rigid clump carries across the cut inside itself is lost:
    // 20-35% of sigma_xx at beta 0.25-0.9.) Body and members share one image.
    const double xa = clumps ? s.b.x[pr.i / 3] : p.x[pr.i], xb = clumps ? s.b.x[pr.j / 3] : p.x[pr.j];
    add_cut_force(cp.cut_force, W, xa, xb, pr.shift, Fx);
    cp.lw.add_contact(s, clumps, pr, c, Fx, Fy, i_s, j_s);
  }
  return Status::Ok();
}

}  // namespace

Result<StateMeasure> measure(const System& sys, const MeasureParams& prm) {
  const State& s = sys.state();
  const Scene& sc = sys.scene();
  const bool clumps = sc.clumps();
  const double W = sys.width();
  const double t = 2.0 * sc.r_av;
  StateMeasure m;
  GL_TRY(set_piston_stress(sys, prm, m));

  const std::size_t n_grains = clumps ? s.nb_sample : s.n_sample;
  m.n_grains = static_cast<std::int64_t>(n_grains);
  GL_ASSIGN(AngleHistogram hist, AngleHistogram::make(prm.angle_bins));
  m.overlap_counts.assign(prm.overlap_bins, 0);
  ContactPass cp;
  cp.fabric = FabricAccumulator(prm.angle_bins, sc.mu);
  cp.count.assign(n_grains, 0);
  // Cuts one Rmax-diameter apart (at least one, the study's x = W/2): their
  // mean is the study's estimator with the noise of a single force-chain
  // crossing averaged out, their scatter its error.
  const std::int64_t cuts = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::floor(W / (2.0 * sc.r_max()))));
  cp.cut_force.assign(static_cast<std::size_t>(cuts), 0.0);
  GL_TRY(pass_over_contacts(sys, prm, m, hist, cp));

  const double area = W * m.height;
  set_line_stress(m, cp.cut_force, t);
  m.lw_xx = cp.lw.xx / (area * t);
  m.lw_yy = cp.lw.yy / (area * t);
  m.lw_xy = cp.lw.xy / (area * t);
  m.overlap_mean = m.contacts ? cp.ov_sum / static_cast<double>(m.contacts) : 0.0;
  GL_TRY(set_angles(m, hist));
  set_coordination(m, cp.count, cp.links);
  m.fabric = cp.fabric.finish();
  m.porosity = porosity(s, m, clumps ? clump_union_area(sc.angularity) / (3.0 * kPi) : 1.0, area);
  m.kinetic = sys.kinetic_energy();
  m.elastic = sys.elastic_energy();
  return m;
}

}  // namespace granlab
