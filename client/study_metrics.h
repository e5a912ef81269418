// What one study run measured, and how it compares with the reference:
// cost (wall, core-seconds, steps) and the six summary quantities at the last
// cycle (μ_M, K_final, α, Z, porosity, entropy S), read from a worker's
// `run --json` output or from a server job's rows.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace granlab::cli {

inline constexpr int kQuantities = 6;
enum Quantity { kMuM = 0, kKFinal, kAlpha, kZ, kPorosity, kEntropy };
// Column names (CSV, tolerance option) and people's names (table, plots).
inline constexpr std::array<const char*, kQuantities> kQuantityKeys = {"mu_m", "k_final", "alpha",
                                                                       "z", "porosity", "entropy"};
inline constexpr std::array<const char*, kQuantities> kQuantityTitles = {"μ_M", "K_final", "α",
                                                                         "Z", "porosity", "S"};

using Values = std::array<double, kQuantities>;
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct RunMetrics {
  bool ok = false;
  std::string error;                // why not ok (worker message, missing cycle, ...)
  double wall_s = kNaN;             // the run's own wall time
  double core_s = kNaN;             // CPU seconds (user + sys) of the run
  std::int64_t steps = 0, states = 0, unconverged = 0;
  int cycles = 0;                   // cycles run; the quantities are those of the last
  std::int64_t sample_grains = 0;   // grains between the pistons
  Values q{kNaN, kNaN, kNaN, kNaN, kNaN, kNaN};
  // Largest |σ_yy top − σ_yy bottom| / σ_yy over the states above 10 MPa: a
  // relaxed state is in force balance, so this measures how static the
  // "static" states are — which the six quantities can hide (NaN: unknown,
  // e.g. from a server's rows, which do not carry the two piston stresses).
  double max_imbalance = kNaN;
};

// Parses `granlab-worker run --json` output (state, cycle and job lines).
// Not ok when there is no job line or no cycle line, or the last cycle has
// no Mohr or bulk fit; the error says which.
RunMetrics metrics_from_jsonl(std::string_view text);

// |x − x_ref| / |x_ref| per quantity (NaN where either is NaN or x_ref = 0).
Values relative_deviation(const Values& x, const Values& ref);

// Sample standard deviation over runs / |mean| per quantity (NaN with fewer
// than two finite values).
Values relative_spread(const std::vector<Values>& runs);

// Mean per quantity over the finite values.
Values mean_of(const std::vector<Values>& runs);

// Tolerances on the relative deviation; infinity = not judged.
struct Tolerances {
  Values tol{0.02, 0.02, 0.10, 0.01, 0.01, 0.01};
  // On max_imbalance: 2%, the force balance the protocol test demands of a
  // relaxed state (tests/dem/test_protocol.cc).
  double imbalance = 0.02;
};
// "mu_m=0.02,k_final=0.02,alpha=inf,imbalance=0.02": updates the named quantities; throws
// UsageError naming the bad key or value.
Tolerances parse_tolerances(std::string_view text, Tolerances base = {});
std::string describe(const Tolerances& t);  // "μ_M 2%, K_final 2%, α 10%, ..."

// Every judged quantity finite and within its tolerance.
bool within(const Values& deviation, const Tolerances& t);
// The piston imbalance within t.imbalance (an unknown imbalance passes).
bool balanced(double max_imbalance, const Tolerances& t);

}  // namespace granlab::cli
