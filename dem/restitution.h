// Restitution-based contact damping for the Hertz law (docs/physics.md,
// Dissipation).
//
// The study's form sqrt(xi R)(gamma xidot) gives a restitution coefficient
// that depends on impact speed, so "damping from e" uses the Tsuji et al.
// (1992) form F_d = eta xi^(1/4) xidot. With m xi'' = -K xi^(3/2) - eta xi^(1/4) xi'
// and K = k_n sqrt(R_eff), scaling xi = X s, t = T tau with K X^(1/2) T^2 / m = 1
// leaves s'' = -s^(3/2) - c s^(1/4) s' with c = eta / sqrt(m K): e depends on
// c alone, for any speed, mass and radius. c(e) is found once per scene by
// bisection on a high-accuracy integration of that dimensionless equation.
#pragma once

namespace granlab {

// Coefficient of restitution of the dimensionless Tsuji-Hertz impact with
// damping constant c >= 0 (c = 0 gives 1).
double tsuji_restitution(double c);

// Inverse: the c giving restitution e in (0, 1]; e = 1 gives 0.
double tsuji_coefficient(double e);

}  // namespace granlab
