#include "client/pareto.h"

#include <algorithm>
#include <cmath>

namespace granlab::cli {

namespace {
bool finite(const CostError& p) { return std::isfinite(p.cost) && std::isfinite(p.error); }
}  // namespace

std::vector<bool> pareto_front(const std::vector<CostError>& points) {
  // O(n²): a study has tens of settings, and this form is obviously right.
  std::vector<bool> on(points.size(), false);
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!finite(points[i])) continue;
    bool dominated = false;
    for (std::size_t j = 0; j < points.size() && !dominated; ++j) {
      if (j == i || !finite(points[j])) continue;
      const CostError& a = points[j];
      const CostError& b = points[i];
      dominated = a.cost <= b.cost && a.error <= b.error && (a.cost < b.cost || a.error < b.error);
    }
    on[i] = !dominated;
  }
  return on;
}

std::vector<std::size_t> pareto_indices(const std::vector<CostError>& points) {
  const std::vector<bool> on = pareto_front(points);
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (on[i]) idx.push_back(i);
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) {
    return points[a].cost != points[b].cost ? points[a].cost < points[b].cost : points[a].error > points[b].error;
  });
  return idx;
}

}  // namespace granlab::cli
