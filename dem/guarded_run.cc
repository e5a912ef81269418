// The guarded run and the Verlet stepper (stepper.h; docs/physics.md, Guards).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "dem/stepper.h"
#include "dem/system.h"

namespace granlab {
namespace {

constexpr std::int64_t kGuardEvery = 1000;  // steps between snapshots/guard checks
constexpr int kMaxRetries = 8;

using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// What a failed chunk observed: the guard's status and, for the overlap
// guard, the overlap ratio that tripped it.
struct ChunkCheck {
  Status status;
  double observed = 0.0;
  bool fatal = false;  // not worth a retry
};

// The force loop's flags (forces_args.h), which stop a chunk at once.
ChunkCheck check_flags(const System& sys, unsigned flags) {
  if (flags & kCoincidentCentres)
    return {Status::Numerical("two grains have coincident centres (|r_j - r_i| = 0) at step " +
                              std::to_string(sys.state().steps) + ": the contact normal is undefined"),
            0.0, true};
  if (flags & kOverlapExceeded) {
    const double observed = sys.max_overlap_ratio();
    std::ostringstream m;
    m << "overlap " << observed << " of R_i + R_j exceeds the " << sys.dt_overlap()
      << " the time step was sized for";
    return {Status::Numerical(m.str()), observed, false};
  }
  return {};
}

}  // namespace

Status Stepper::run(std::int64_t steps) { return run_guarded(sys_, *this, steps); }

Status run_guarded(System& sys, Stepper& stepper, std::int64_t steps) {
  State& s = sys.s_;
  Profile& prof = sys.profile_;
  int retries = 0;
  while (steps > 0) {
    const std::int64_t chunk = std::min(steps, kGuardEvery);
    const auto tg0 = Clock::now();
    const bool work_free = s.piston_v[0] == 0.0 && s.piston_v[1] == 0.0;
    const double e0 = work_free ? sys.kinetic_energy() + sys.elastic_energy() : 0.0;
    StateCore saved = s;  // caches and scratch are rebuilt from it
    prof.guards_s += seconds(tg0, Clock::now());
    std::int64_t done = 0;
    const unsigned flags = stepper.advance(chunk, done);
    const auto tg1 = Clock::now();
    const ChunkCheck c = flags ? check_flags(sys, flags) : ChunkCheck{sys.check_state(e0, work_free)};
    prof.guards_s += seconds(tg1, Clock::now());
    if (c.fatal) return c.status;
    if (c.status.ok()) {
      steps -= chunk;
      retries = 0;
      continue;
    }
    if (++retries > kMaxRetries) {
      std::ostringstream m;
      m << c.status.message() << " (still after " << kMaxRetries << " retries from the last good state, dt = "
        << sys.dt_ << " s)";
      return Status::Numerical(m.str());
    }
    ++prof.retries;
    static_cast<StateCore&>(s) = std::move(saved);
    sys.refresh_caches();
    if (c.observed >= 0.5) return Status::Numerical(c.status.message() + ": beyond the Hertz law's range");
    if (c.observed > 0.0) sys.size_dt(std::min(0.5, 1.25 * c.observed));
    stepper.after_failure(c.observed);
  }
  return Status::Ok();
}

unsigned VerletStepper::advance(std::int64_t n, std::int64_t& done) {
  System& y = sys_;
  State& s = y.s_;
  Profile& prof = y.profile_;
  const double half_skin = 0.5 * y.skin_;
  for (std::int64_t k = 0; k < n; ++k) {
    const auto t0 = Clock::now();
    y.kick_drift_fn_(s, y.ictx_, y.lever_);
    const auto t1 = Clock::now();
    if (s.disp_since_build > half_skin) {
      y.rebuild();
      ++prof.rebuilds;
    }
    const auto t2 = Clock::now();
    const unsigned flags = y.compute_forces(y.dt_);
    const auto t3 = Clock::now();
    y.kick_fn_(s, y.ictx_);
    const auto t4 = Clock::now();
    prof.integrate_s += seconds(t0, t1) + seconds(t3, t4);
    prof.neighbour_s += seconds(t1, t2);
    prof.forces_s += seconds(t2, t3);
    s.time += y.dt_;
    ++s.steps;
    ++prof.steps;
    ++done;
    if (flags) return flags;
  }
  return 0;
}

// A failure the overlap guard did not explain (NaN, an escaped grain, energy
// from nowhere) is a step too long for something else: halve it.
void VerletStepper::after_failure(double observed) {
  if (observed != 0.0) return;
  sys_.dt_ *= 0.5;
  sys_.ictx_.dt = sys_.dt_;
}

}  // namespace granlab
