#include "core/relax.h"

#include <algorithm>
#include <cmath>

namespace granlab {

double relax_criterion(const System& sys) {
  if (sys.scene().relax_criterion == RelaxCriterion::kForceRatio) {
    const auto fb = sys.force_balance();
    // No contacts: no force is out of balance, but a sample of free-flying
    // grains is a gas, not a static state.
    // FIRE balances torques too (its degrees of freedom include the turns);
    // the damped criterion stays as the study's, on forces alone.
    const double net = sys.scene().relaxation == Relaxation::kFire ? fb.mean_net + fb.mean_torque : fb.mean_net;
    if (fb.mean_contact <= 0) return net > 0 || sys.kinetic_energy() > 0 ? INFINITY : 0.0;
    return net / fb.mean_contact;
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
  const bool fire = sc.relaxation == Relaxation::kFire;
  if (fire) sys.fire_begin();
  Relaxed r;
  while (r.steps < sc.relax_max_steps) {
    const std::int64_t n = std::min(sc.relax_check_every, sc.relax_max_steps - r.steps);
    if (Status st = fire ? sys.run_fire(n) : sys.run(n); !st.ok()) return st;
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
