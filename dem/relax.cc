#include "dem/relax.h"

#include <algorithm>
#include <cmath>

#include "dem/contact_kernel.h"

namespace granlab {

namespace {
// The no-load scale of the force-ratio criterion: the Hertz force and energy
// of a contact between two grains of radius R_av at an overlap of
// relax_floor_overlap R_av (docs/physics.md, Relaxation criteria). Below it,
// contact forces are round-off: the deposit's touching contacts, or a sample
// below jamming, where a strain step is taken up by rearrangement and the
// ratio of net to contact force is one of two numbers of order 1e-15 N.
struct NoLoad {
  double force = 0, energy = 0;  // energy: for every sample grain
};
NoLoad no_load(const System& sys) {
  const Scene& sc = sys.scene();
  const State& st = sys.state();
  const double xi = sc.relax_floor_overlap * sc.r_av, sqrt_reff = std::sqrt(0.5 * sc.r_av);
  const auto grains = static_cast<double>(sc.clumps() ? st.nb_sample : st.n_sample);
  return {hertz_force(sqrt_reff * std::sqrt(xi), xi, sc.kn), grains * hertz_energy(sqrt_reff, xi, sc.kn)};
}
}  // namespace

double relax_criterion(const System& sys) {
  if (sys.scene().relax_criterion == RelaxCriterion::kForceRatio) {
    const auto fb = sys.force_balance();
    // FIRE balances torques too (its degrees of freedom include the turns);
    // the damped criterion stays as the study's, on forces alone.
    const double net = sys.scene().relaxation == Relaxation::kFire ? fb.mean_net + fb.mean_torque : fb.mean_net;
    const NoLoad floor = no_load(sys);
    if (fb.mean_contact > floor.force && fb.mean_contact > 0) return net / fb.mean_contact;
    // No load: no force is out of balance that matters, but grains moving
    // fast enough to load a contact past the floor are a gas, not a static
    // state.
    if (sys.kinetic_energy() > floor.energy) return INFINITY;
    if (floor.force == 0) return net > 0 ? INFINITY : 0.0;
    return net / floor.force;
  }
  const double ke = sys.kinetic_energy(), el = sys.elastic_energy();
  if (ke == 0.0) return 0.0;
  return el > 0 ? ke / el : INFINITY;
}

Result<Relaxed> relax(System& sys) {
  const Scene& sc = sys.scene();
  // Contacts are softer at small overlap (Hertz stiffness ~ sqrt(xi)), so the
  // unloaded end of a cycle, where the steps go, runs at a larger fixed dt.
  if (sc.dt_adapt) sys.resize_dt(std::min(0.5, std::max(sc.dt_overlap_min, 2.0 * sys.max_overlap_ratio())));
  VerletStepper verlet(sys);
  FireStepper fire(sys);
  Stepper* stepper = &verlet;
  if (sc.relaxation == Relaxation::kFire) {
    fire.begin();
    stepper = &fire;
  }
  Relaxed r;
  while (r.steps < sc.relax_max_steps) {
    const std::int64_t n = std::min(sc.relax_check_every, sc.relax_max_steps - r.steps);
    if (Status st = stepper->run(n); !st.ok()) return st;
    r.steps += n;
    r.criterion = relax_criterion(sys);
    if (r.criterion < sc.relax_tol) {
      r.converged = true;
      break;
    }
  }
  return r;
}

// P is floored at sigma_unload so the speed stays finite near zero stress;
// I = eps_dot d sqrt(rho / P) with d = 2 R_av.
Result<Relaxed> advance_continuous(System& sys, double d_eps, double h0, double sigma_yy) {
  const Scene& sc = sys.scene();
  const double p = std::max(sigma_yy, sc.sigma_unload_mpa * 1e6);
  const double rate = sc.inertial_number * std::sqrt(p / sc.rho) / (2.0 * sc.r_av);
  const double v = 0.5 * rate * h0 * (d_eps > 0 ? 1.0 : -1.0);  // each piston
  sys.set_piston_velocity(v, -v);
  const double travel = 0.5 * std::fabs(d_eps) * h0;
  const auto n = static_cast<std::int64_t>(std::ceil(travel / (std::fabs(v) * sys.dt())));
  Relaxed r;
  if (Status st = sys.run(n); !st.ok()) return st;
  r.steps = n;
  r.criterion = relax_criterion(sys);
  r.converged = r.criterion < sc.relax_tol;
  return r;
}

}  // namespace granlab
