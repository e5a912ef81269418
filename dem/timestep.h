// Time step (docs/physics.md, Time step): dt = dt_safety * t_c with
// t_c = 2 pi / omega_max the period of the stiffest contact that can occur,
// i.e. the lightest body against every possible partner at the largest
// overlap the step is sized for (xi = dt_overlap (R_i + R_j)), using the
// tangent Hertz stiffness 1.5 k_n sqrt(R_eff xi) for the normal mode and
// k_s sqrt(R_eff xi) for the tangential mode, whose effective inverse mass
// includes rotation (1/m + rho^2/I for a contact at lever arm rho). Velocity
// Verlet is stable for omega dt < 2, i.e. dt_safety < 1/pi.
#pragma once

#include <vector>

namespace granlab {

struct BodyStiffnessInput {
  std::vector<double> radius;     // contact radius of each body's disks (m)
  std::vector<double> w_normal;   // inverse effective mass for normal motion (1/kg), 0 = rigid
  std::vector<double> w_tangent;  // same for tangential motion at the contact
};

// omega_max (rad/s) over the lightest body paired with every body.
double max_contact_frequency(const BodyStiffnessInput& in, double kn, double ks, double overlap_ratio);

}  // namespace granlab
