#include "dem/stationarity.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace granlab {
namespace {

struct Trend {
  double mean = 0, slope = 0, max_dev = 0;
};

template <class Get>
Trend trend(std::span<const CycleLevels> h, Get get) {
  const double n = static_cast<double>(h.size());
  double mx = (n - 1) / 2, my = 0;
  for (const auto& c : h) my += get(c);
  my /= n;
  double sxy = 0, sxx = 0, dev = 0;
  for (std::size_t k = 0; k < h.size(); ++k) {
    const double dx = static_cast<double>(k) - mx, y = get(h[k]);
    sxy += dx * (y - my);
    sxx += dx * dx;
    dev = std::max(dev, std::fabs(y - my));
  }
  return {my, sxx > 0 ? sxy / sxx : 0.0, dev};
}

std::optional<double> relative_slope(const Trend& t) {
  if (t.mean == 0) return std::nullopt;
  return t.slope / std::fabs(t.mean);
}

// Within tolerance over the window: trend and scatter both.
bool steady(const Trend& t, std::size_t n, double tol) {
  const double scale = std::fabs(t.mean) > 0 ? std::fabs(t.mean) : 1.0;
  return std::fabs(t.slope) * static_cast<double>(n - 1) <= tol * scale && t.max_dev <= tol * scale;
}

}  // namespace

CycleDrift drift_per_cycle(std::span<const CycleLevels> history, int window) {
  CycleDrift d;
  const std::size_t n = std::min<std::size_t>(history.size(), static_cast<std::size_t>(std::max(window, 2)));
  if (n < 2) return d;
  const auto h = history.last(n);
  d.mu_m = relative_slope(trend(h, [](const CycleLevels& c) { return c.mu_m; }));
  d.porosity = relative_slope(trend(h, [](const CycleLevels& c) { return c.porosity; }));
  d.coordination = relative_slope(trend(h, [](const CycleLevels& c) { return c.coordination; }));
  return d;
}

bool stationary(std::span<const CycleLevels> history, const StationarityRule& rule) {
  const auto w = static_cast<std::size_t>(std::max(rule.window, 2));
  if (history.size() < w) return false;
  const auto h = history.last(w);
  return steady(trend(h, [](const CycleLevels& c) { return c.mu_m; }), w, rule.mu_tol) &&
         steady(trend(h, [](const CycleLevels& c) { return c.porosity; }), w, rule.porosity_tol) &&
         steady(trend(h, [](const CycleLevels& c) { return c.coordination; }), w, rule.z_tol);
}

}  // namespace granlab
