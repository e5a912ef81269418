#include "dem/pair_list.h"

#include <algorithm>
#include <cmath>

namespace granlab {
namespace {

template <class T>
void permute(std::vector<T>& v, std::vector<T>& tmp, const std::vector<std::int32_t>& order, std::size_t count,
             std::size_t stride) {
  if (v.empty()) return;
  tmp.assign(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(count * stride));
  for (std::size_t k = 0; k < count; ++k)
    for (std::size_t m = 0; m < stride; ++m) v[k * stride + m] = tmp[order[k] * stride + m];
}

void permute_particles(ParticleArrays& p, PairListScratch& w, std::size_t count, std::size_t stride) {
  for (auto* v : {&p.x, &p.y, &p.vx, &p.vy, &p.fx, &p.fy, &p.r, &p.omega, &p.torque, &p.inv_mass, &p.inv_inertia,
                  &p.lx, &p.ly})
    permute(*v, w.tmp, w.order, count, stride);
  permute(p.id, w.tmp_id, w.order, count, stride);
}

void permute_bodies(BodyArrays& b, PairListScratch& w, std::size_t count) {
  for (auto* v : {&b.x, &b.y, &b.theta, &b.vx, &b.vy, &b.omega, &b.fx, &b.fy, &b.torque, &b.inv_mass,
                  &b.inv_inertia})
    permute(*v, w.tmp, w.order, count, 1);
  permute(b.id, w.tmp_id, w.order, count, 1);
}

// Stable counting sort of [0, key.size()) by key in [0, nkeys): the order of
// std::stable_sort by key, in O(N).
void counting_order(const std::vector<int>& key, int nkeys, std::vector<int>& start, std::vector<std::int32_t>& order) {
  start.assign(static_cast<std::size_t>(nkeys) + 1, 0);
  for (int k : key) ++start[k + 1];
  for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  order.resize(key.size());
  for (std::size_t u = 0; u < key.size(); ++u) order[start[key[u]]++] = static_cast<std::int32_t>(u);
}

}  // namespace

void index_rows(State& s) {
  const std::size_t n = s.p.size();
  s.row_start.assign(n + 1, 0);
  for (const Pair& pr : s.pairs) ++s.row_start[pr.i + 1];
  for (std::size_t i = 0; i < n; ++i) s.row_start[i + 1] += s.row_start[i];
}

namespace {

// 1. Contacts whose history must survive, by current index (mapped through
// the re-sorting below).
void keep_history(const State& s, const PairListParams& prm, PairListScratch& w) {
  w.old.clear();
  if (prm.tangential) {
    for (std::size_t k = 0; k < s.pairs.size(); ++k) {
      if (s.history[k] == 0.0) continue;
      w.old.push_back({s.pairs[k].i, s.pairs[k].j, s.history[k]});
    }
  }
}

// 2. Wrap x into [0, W). Clumps wrap the body and shift its disks with it.
void wrap_x(State& s, const PairListParams& prm) {
  ParticleArrays& p = s.p;
  const std::size_t n = p.size();
  const double W = prm.width;
  if (prm.clumps) {
    for (std::size_t b = 0; b < s.b.size(); ++b) {
      const double k = std::floor(s.b.x[b] / W);
      if (k == 0.0) continue;
      s.b.x[b] -= k * W;
      for (std::size_t m = 0; m < 3; ++m) p.x[3 * b + m] -= k * W;
    }
  } else {
    for (std::size_t i = 0; i < n; ++i) p.x[i] -= std::floor(p.x[i] / W) * W;
  }
}

// 3. Cell grid: cells at least one cutoff wide, so a 3x3 stencil suffices.
struct CellGrid {
  double W, cs, cw, ymin;
  int nx, ny;
  int cells() const { return nx * ny; }
  int cell_of(double x, double y) const {
    int cx = static_cast<int>((x - std::floor(x / W) * W) / cw);
    cx = std::clamp(cx, 0, nx - 1);
    const int cy = std::clamp(static_cast<int>((y - ymin) / cs), 0, ny - 1);
    return cy * nx + cx;
  }
};

CellGrid cell_grid(const ParticleArrays& p, const PairListParams& prm) {
  CellGrid g;
  g.W = prm.width;
  g.cs = 2.0 * prm.max_radius + prm.skin;
  g.nx = std::max(1, static_cast<int>(std::floor(g.W / g.cs)));
  g.cw = g.W / g.nx;
  double ymin = p.y.empty() ? 0.0 : p.y[0], ymax = ymin;
  for (double y : p.y) {
    ymin = std::min(ymin, y);
    ymax = std::max(ymax, y);
  }
  g.ymin = ymin;
  g.ny = std::max(1, static_cast<int>(std::floor((ymax - ymin) / g.cs)) + 1);
  return g;
}

// 4. Re-sort the sample range along the cell order: neighbours end up
// close in memory, which is what the force loop's gathers need. Whether
// anything moved.
bool reorder_sample(State& s, const PairListParams& prm, PairListScratch& w, const CellGrid& g, std::size_t units,
                    std::size_t stride) {
  ParticleArrays& p = s.p;
  bool moved = false;
  if (prm.reorder) {
    w.key.resize(units);
    for (std::size_t u = 0; u < units; ++u)
      w.key[u] = prm.clumps ? g.cell_of(s.b.x[u], s.b.y[u]) : g.cell_of(p.x[u], p.y[u]);
    counting_order(w.key, g.cells(), w.start, w.order);
    for (std::size_t u = 0; u < units && !moved; ++u) moved = w.order[u] != static_cast<std::int32_t>(u);
    if (moved) {
      if (prm.clumps) {
        permute_bodies(s.b, w, units);
        // The integrator's cached cos/sin of the angles follow their bodies.
        permute(s.body_cos, w.tmp, w.order, units, 1);
        permute(s.body_sin, w.tmp, w.order, units, 1);
      }
      permute_particles(p, w, units, stride);
      w.inverse.resize(units);
      for (std::size_t u = 0; u < units; ++u) w.inverse[w.order[u]] = static_cast<std::int32_t>(u);
    }
  }
  return moved;
}

// 5. Bin particles into cells (counting sort; items ascend within a cell).
void bin_particles(const ParticleArrays& p, const CellGrid& g, PairListScratch& w) {
  const std::size_t n = p.size();
  w.cell.resize(n);
  w.start.assign(static_cast<std::size_t>(g.cells()) + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    w.cell[i] = g.cell_of(p.x[i], p.y[i]);
    ++w.start[w.cell[i] + 1];
  }
  for (std::size_t c = 1; c < w.start.size(); ++c) w.start[c] += w.start[c - 1];
  w.items.resize(n);
  w.fill.assign(w.start.begin(), w.start.end() - 1);
  for (std::size_t i = 0; i < n; ++i) w.items[w.fill[w.cell[i]]++] = static_cast<std::int32_t>(i);
}

// 6. Half list: each pair once with i < j, rows sorted by j.
void half_list(State& s, const PairListParams& prm, PairListScratch& w, const CellGrid& g) {
  const ParticleArrays& p = s.p;
  const std::size_t n = p.size();
  const int* start = w.start.data();
  const std::int32_t* items = w.items.data();
  // Unique x-neighbour columns (a box only 1 or 2 cells wide must not visit a
  // column twice, or pairs would be duplicated).
  int xcols[3];
  const double half_w = 0.5 * g.W;
  s.pairs.clear();
  s.row_start.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const int cx = w.cell[i] % g.nx, cy = w.cell[i] / g.nx;
    int ncols = 0;
    for (int d = -1; d <= 1; ++d) {
      const int c = ((cx + d) % g.nx + g.nx) % g.nx;
      if (std::find(xcols, xcols + ncols, c) == xcols + ncols) xcols[ncols++] = c;
    }
    const bool i_fixed = i >= s.n_sample;
    const auto ii = static_cast<std::int32_t>(i);
    const double xi = p.x[i], yi = p.y[i], ri = p.r[i];
    w.row.clear();
    for (int yy = std::max(0, cy - 1); yy <= std::min(g.ny - 1, cy + 1); ++yy) {
      for (int q = 0; q < ncols; ++q) {
        const int cc = yy * g.nx + xcols[q];
        const int e = start[cc + 1];
        if (e == start[cc] || items[e - 1] <= ii) continue;  // every item of the cell is <= i
        for (int k = start[cc]; k < e; ++k) {
          const std::int32_t j = items[k];
          if (j <= ii) continue;
          if (i_fixed && static_cast<std::size_t>(j) >= s.n_sample) continue;  // rigid pistons: not with themselves
          if (prm.clumps && ii / 3 == j / 3) continue;  // members of one clump never interact
          double dx = p.x[j] - xi;
          // The nearest image: -W round(dx/W), without a division in the
          // common case |dx| <= 1.5 W (only clump members in the narrowest
          // boxes reach further).
          double shift = dx > half_w ? -g.W : (dx < -half_w ? g.W : 0.0);
          if (dx > 3.0 * half_w || dx < -3.0 * half_w) shift = -g.W * std::nearbyint(dx / g.W);
          dx += shift;
          const double dy = p.y[j] - yi;
          const double cut = ri + p.r[j] + prm.skin;
          if (dx * dx + dy * dy >= cut * cut) continue;
          const double sumr = ri + p.r[j];
          w.row.push_back(Pair{ii, j, shift, sumr, std::sqrt(ri * p.r[j] / sumr)});
        }
      }
    }
    std::sort(w.row.begin(), w.row.end(), [](const Pair& a, const Pair& b) { return a.j < b.j; });
    for (const Pair& pr : w.row) s.pairs.push_back(pr);
    s.row_start[i + 1] = static_cast<std::int32_t>(s.pairs.size());
  }
}

// 7. Carry history: each old contact, at its new indices, found in its row.
void carry_history(State& s, const PairListParams& prm, const PairListScratch& w, bool moved, std::size_t units,
                   std::size_t stride) {
  if (prm.tangential) {
    s.history.assign(s.pairs.size(), 0.0);
    auto now = [&](std::int32_t q) -> std::int32_t {
      if (!moved) return q;
      const auto u = static_cast<std::size_t>(q) / stride;
      if (u >= units) return q;  // pistons are never re-sorted
      return static_cast<std::int32_t>(static_cast<std::size_t>(w.inverse[u]) * stride + static_cast<std::size_t>(q) % stride);
    };
    for (const PairListScratch::OldContact& c : w.old) {
      std::int32_t a = now(c.i), b = now(c.j);
      // Swapping i and j flips n and t but leaves the slip rate
      // (v_j - v_i).t - (w_i R_i + w_j R_j) and so the spring unchanged.
      if (a > b) std::swap(a, b);
      for (std::int32_t k = s.row_start[a]; k < s.row_start[a + 1]; ++k)
        if (s.pairs[k].j == b) {
          s.history[k] = c.xs;
          break;
        }
    }
  } else {
    s.history.clear();
  }
}

// Reference positions (and the piston positions) for the displacement test
// of the next rebuild.
void set_references(State& s, bool clumps) {
  const ParticleArrays& p = s.p;
  if (clumps) {
    s.x_ref.assign(s.b.x.begin(), s.b.x.begin() + s.nb_sample);
    s.y_ref.assign(s.b.y.begin(), s.b.y.begin() + s.nb_sample);
    s.theta_ref.assign(s.b.theta.begin(), s.b.theta.begin() + s.nb_sample);
  } else {
    s.x_ref.assign(p.x.begin(), p.x.begin() + s.n_sample);
    s.y_ref.assign(p.y.begin(), p.y.begin() + s.n_sample);
  }
  s.piston_ref[0] = s.piston_y[0];
  s.piston_ref[1] = s.piston_y[1];
  s.disp_since_build = 0.0;
}

}  // namespace

void rebuild_pairs(State& s, const PairListParams& prm, PairListScratch& w) {
  keep_history(s, prm, w);
  wrap_x(s, prm);
  const CellGrid g = cell_grid(s.p, prm);
  const std::size_t stride = prm.clumps ? 3 : 1;
  const std::size_t units = prm.clumps ? s.nb_sample : s.n_sample;
  const bool moved = reorder_sample(s, prm, w, g, units, stride);
  bin_particles(s.p, g, w);
  half_list(s, prm, w, g);
  carry_history(s, prm, w, moved, units, stride);
  set_references(s, prm.clumps);
  ++s.rebuilds;
}

}  // namespace granlab
