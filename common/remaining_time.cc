#include "common/remaining_time.h"

#include <algorithm>
#include <numeric>

namespace granlab {

namespace {
constexpr std::size_t kRecentStates = 10;
}

double remaining_wall_s(const RunWalls& w) {
  if (w.cycles_planned <= 0 || w.cycle <= 0 || w.current.empty()) return -1.0;
  const int later_cycles = std::max(0, w.cycles_planned - w.cycle);
  const std::size_t n = w.current.size();
  if (!w.previous.empty()) {
    const double whole = std::accumulate(w.previous.begin(), w.previous.end(), 0.0);
    double rest = 0.0;
    if (n < w.previous.size()) rest = std::accumulate(w.previous.begin() + static_cast<std::ptrdiff_t>(n),
                                                      w.previous.end(), 0.0);
    return rest + later_cycles * whole;
  }
  const std::size_t k = std::min(n, kRecentStates);
  const double recent = std::accumulate(w.current.end() - static_cast<std::ptrdiff_t>(k), w.current.end(), 0.0) /
                        static_cast<double>(k);
  const double mean = std::accumulate(w.current.begin(), w.current.end(), 0.0) / static_cast<double>(n);
  // The slow end of the U: early in the cycle the recent states are the
  // better guess, in the unloading tail the mean since the start is.
  const double per_state = std::min(recent, mean);
  if (!(per_state > 0.0)) return -1.0;
  const double left_here = std::max(0.0, w.states_per_cycle - static_cast<double>(n));
  return per_state * (left_here + later_cycles * w.states_per_cycle);
}

}  // namespace granlab
