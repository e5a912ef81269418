#include "dem/clump_contacts.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace granlab {

void group_clump_pairs(State& s) {
  const std::size_t n = s.pairs.size();
  std::vector<std::int32_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  auto key = [&](std::int32_t k) {
    const Pair& pr = s.pairs[k];
    return std::make_pair(pr.i / 3, pr.j / 3);
  };
  std::stable_sort(order.begin(), order.end(), [&](std::int32_t a, std::int32_t b) { return key(a) < key(b); });
  s.group_start.clear();
  s.group_entry = std::move(order);
  for (std::size_t q = 0; q < n; ++q)
    if (q == 0 || key(s.group_entry[q]) != key(s.group_entry[q - 1])) s.group_start.push_back(static_cast<std::int32_t>(q));
  s.group_start.push_back(static_cast<std::int32_t>(n));
}

void clump_contact_weights(const State& s, double width, std::vector<double>& w, std::vector<char>* representative) {
  const ParticleArrays& p = s.p;
  w.assign(s.pairs.size(), 1.0);
  if (representative) representative->assign(s.pairs.size(), 1);
  struct Closed {
    std::int32_t k;
    double xi, a, cx, cy;
  };
  Closed c[9];
  for (std::size_t g = 0; g + 1 < s.group_start.size(); ++g) {
    const std::int32_t b = s.group_start[g], e = s.group_start[g + 1];
    if (e - b < 2) continue;  // a lone member pair is a plain contact
    int m = 0;
    for (std::int32_t q = b; q < e && m < 9; ++q) {
      const std::int32_t k = s.group_entry[q];
      const Pair& pr = s.pairs[k];
      const auto [dx, dy] = separation(p, pr);
      const double d = std::sqrt(dx * dx + dy * dy);
      const double xi = pr.sumr - d;
      if (xi <= 0.0 || d == 0.0) continue;
      const double arm = (p.r[pr.i] - 0.5 * xi) / d;
      c[m++] = Closed{k, xi, std::sqrt(xi) * pr.sqrt_reff, p.x[pr.i] + arm * dx, p.y[pr.i] + arm * dy};
    }
    for (int u = 0; u < m; ++u) {
      double sum = 0.0;
      bool deepest = true;
      for (int v = 0; v < m; ++v) {
        double kern = 1.0;
        if (v != u) {
          double dx = c[v].cx - c[u].cx;
          dx -= width * std::round(dx / width);
          const double dy = c[v].cy - c[u].cy;
          const double l = c[u].a + c[v].a;
          const double q = (dx * dx + dy * dy) / (l * l);
          kern = q < 1.0 ? (1.0 - q) * (1.0 - q) : 0.0;
          if (kern > 0.0 && (c[v].xi > c[u].xi || (c[v].xi == c[u].xi && c[v].k < c[u].k))) deepest = false;
        }
        sum += kern * c[v].xi;
      }
      w[c[u].k] = c[u].xi / sum;
      if (representative) (*representative)[c[u].k] = deepest ? 1 : 0;
    }
  }
}

}  // namespace granlab
