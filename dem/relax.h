// Relaxing a state to static, and the criterion that says it is (docs/
// physics.md, "Relaxation criteria"): every relax_check_every steps,
//   kinetic_ratio: kinetic / elastic energy of the sample < relax_tol, or
//   force_ratio:   mean |net force| over sample grains / mean |F_n| over
//                  contacts < relax_tol (under FIRE, mean |torque|/lever
//                  is added to the numerator),
// with a cap of relax_max_steps. Kept apart from the protocol so that another
// relaxation method has one place to go.
#pragma once

#include <cstdint>

#include "common/status.h"
#include "dem/system.h"

namespace granlab {

struct Relaxed {
  std::int64_t steps = 0;  // steps taken for this state
  double criterion = 0;    // its final value
  bool converged = false;  // criterion < relax_tol within the cap
};

// The scene's criterion now; INFINITY for a moving sample without contacts
// (a gas, not a static state).
double relax_criterion(const System& sys);

// Damped dynamics, or FIRE (scene relaxation), until the criterion holds or
// the cap is reached.
Result<Relaxed> relax(System& sys);

// Continuous loading: the pistons move by d_eps of the initial height h0 at
// the speed of the scene's inertial number at the current stress
// sigma_yy (Pa), and the state is sampled where they arrive.
Result<Relaxed> advance_continuous(System& sys, double d_eps, double h0, double sigma_yy);

}  // namespace granlab
