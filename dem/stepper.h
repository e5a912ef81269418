// How a System advances: a stepper takes steps, the guarded run makes them
// safe (docs/physics.md, Guards). Two steppers:
//
//   VerletStepper  velocity Verlet at the System's dt with the scene's body
//                  damping (damped relaxation, continuous loading, the deposit
//                  and the clumps' closing);
//   FireStepper    FIRE 2.0 (fire.cc; docs/physics.md, FIRE), whose state is
//                  part of the System's so that a checkpoint resumes it.
//
// run_guarded (guarded_run.cc) drives either in chunks: it keeps the state
// before each chunk, checks the chunk (overlap, coincident centres, NaN,
// escaped grains, energy growth without work) and on a failure restores the
// state, re-sizes dt for a deeper overlap than it was sized for, and asks the
// stepper for its own retry policy (Verlet halves dt, FIRE its ceiling).
// relax.cc picks the stepper a relaxation uses.
#pragma once

#include <cstdint>

#include "common/status.h"

namespace granlab {

class System;

class Stepper {
 public:
  explicit Stepper(System& sys) : sys_(sys) {}
  virtual ~Stepper() = default;
  Stepper(const Stepper&) = delete;
  Stepper& operator=(const Stepper&) = delete;

  // Up to n steps without guards; `done` counts those taken. Returns the
  // ForceFlags (forces_args.h) of the step that raised any, which is the
  // last taken, else 0.
  virtual unsigned advance(std::int64_t n, std::int64_t& done) = 0;
  // The retry policy, after a failed chunk was undone. `observed` is the
  // overlap ratio that tripped the overlap guard (dt is already re-sized for
  // it), or 0 when another guard failed.
  virtual void after_failure(double observed) = 0;

  // `steps` guarded steps (run_guarded).
  Status run(std::int64_t steps);

 protected:
  System& sys_;
};

class VerletStepper final : public Stepper {
 public:
  using Stepper::Stepper;
  unsigned advance(std::int64_t n, std::int64_t& done) override;
  void after_failure(double observed) override;
};

// FIRE: begin() starts a relaxation (its step at dt, its ceiling at
// fire_dt_max t_c at the largest overlap present, never below dt; mixing at
// its start value); advance() continues the one in the System's state. Body
// damping is not applied: FIRE's velocity zeroing is the dissipation. A
// failed chunk is retried with half the ceiling.
class FireStepper final : public Stepper {
 public:
  using Stepper::Stepper;
  void begin();
  unsigned advance(std::int64_t n, std::int64_t& done) override;
  void after_failure(double observed) override;
};

Status run_guarded(System& sys, Stepper& stepper, std::int64_t steps);

}  // namespace granlab
