// When the loading cycles have reached their limit cycle (docs/physics.md,
// "Cycles"). Comparing a cycle with the one before alone is fooled by one
// quiet cycle inside a steady drift (seen: +0.8% of mu_M per cycle, and one
// cycle of 0.2%). So the test looks at the last `window` cycles together: a
// quantity is stationary there when its least-squares trend over the window
// moves it by at most `tol` of its mean, and no cycle of the window lies
// further than `tol` from that mean. The trend per cycle is also reported
// with every cycle (from the last min(window, cycles so far) cycles), so a
// table can say "still drifting +0.8% per cycle".
#pragma once

#include <optional>
#include <span>

namespace granlab {

struct CycleLevels {
  double mu_m = 0, porosity = 0, coordination = 0;  // at the cycle's end of loading (mu_M: its Mohr fit)
};

// Cycles the test compares. Not a scene key: a key would change every
// scene's hash (and so every stored job's identity) for a rule of analysis.
inline constexpr int kStationaryWindow = 5;

struct StationarityRule {
  int window = kStationaryWindow;  // cycles compared
  double mu_tol = 0.005, porosity_tol = 0.043, z_tol = 0.002;  // relative
};

struct CycleDrift {
  // Least-squares slope per cycle over the last min(window, n) cycles,
  // divided by their mean; empty with fewer than two cycles.
  std::optional<double> mu_m, porosity, coordination;
};

// `history`: consecutive cycles, oldest first, each with a Mohr fit.
CycleDrift drift_per_cycle(std::span<const CycleLevels> history, int window);
// True when the last `rule.window` cycles of `history` meet the rule for all
// three quantities; false with fewer cycles.
bool stationary(std::span<const CycleLevels> history, const StationarityRule& rule);

}  // namespace granlab
