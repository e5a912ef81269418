// FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584, 2020, Algorithm 2:
// semi-implicit Euler, initial delay, half step back on P <= 0) for frictional
// grains (docs/physics.md, FIRE). What makes it correct for friction:
//
// - The degrees of freedom are (v_x, v_y, l omega) with forces (F_x, F_y,
//   tau / l), l the unit's lever (disk radius, clump circumscribed radius),
//   so P = F.v + tau omega and the mixing treats a turn like a slide. The
//   mixing is capped so that it never raises the kinetic energy.
// - The Mindlin springs are loaded by the force kernel with the relative
//   velocity the drift just used times the step the drift just used (the
//   force evaluation is given FIRE's step), which is the relative move itself,
//   whatever dt FIRE has chosen.
// - The step back moves the grains through System::displace, which loads
//   (here: unloads) every spring by the relative move, as for any move made
//   outside the integrator; the Coulomb limit holds after it.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "dem/stepper.h"
#include "dem/system.h"

namespace granlab {
namespace {

constexpr std::int64_t kDelay = 20;  // steps with P > 0 before dt grows; also the initial delay
constexpr double kIncrease = 1.1, kDecrease = 0.5, kAlphaStart = 0.25, kAlphaShrink = 0.99;
constexpr double kDtMinRatio = 0.02;  // dt_min / dt

using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// One integrated range (disks or clump bodies) as FIRE sees it.
struct Dofs {
  double *vx, *vy, *om;  // om: null without rotation
  const double *fx, *fy, *tq, *im, *ii;
  const double* r;  // lever of unit i: r[i * r_stride] + r_add
  std::size_t n, r_stride;
  double r_add;
};

// Per step, in the scaled coordinates v' = (v, l omega), F' = (F, tau/l):
// the power, |F'|^2, and two mass-weighted sums the kinetic-energy cap of
// the mixing needs (mix_scale): with g = (F, tau/l^2) the change the mixing
// makes per unit c, sum m v.g and sum m g^2 (I for the turns).
struct Sums {
  double power = 0, ff = 0, mvg = 0, mgg = 0;
};

// The loops below that write take the arrays as restrict locals, and all
// are instantiated with and without rotation, so that each vectorises (see
// integrate.h). This one only reads, so aliasing cannot stop it.
template <bool kRot>
Sums sums(const Dofs& d) {
  double power = 0, ff = 0, mvg = 0, mgg = 0;
  for (std::size_t i = 0; i < d.n; ++i) {
    const double fx = d.fx[i], fy = d.fy[i], vx = d.vx[i], vy = d.vy[i], im = d.im[i];
    const double f2 = fx * fx + fy * fy;
    power += fx * vx + fy * vy;
    ff += f2;
    mvg += (fx * vx + fy * vy) / im;
    mgg += f2 / im;
    if constexpr (kRot) {
      const double tq = d.tq[i], l = d.r[i * d.r_stride] + d.r_add, g = tq / (l * l);
      power += tq * d.om[i];
      ff += tq * g;
      mvg += d.om[i] * g / d.ii[i];
      mgg += g * g / d.ii[i];
    }
  }
  return {power, ff, mvg, mgg};
}

// v += dt F/m; returns |v'|^2 after it and twice the kinetic energy.
struct Kicked {
  double vv = 0, ke2 = 0;
};
template <bool kRot>
Kicked kick(const Dofs& d, double dt) {
  double* __restrict vx = d.vx;
  double* __restrict vy = d.vy;
  const double* __restrict fx = d.fx;
  const double* __restrict fy = d.fy;
  const double* __restrict im = d.im;
  [[maybe_unused]] double* __restrict om = d.om;
  [[maybe_unused]] const double* __restrict tq = d.tq;
  [[maybe_unused]] const double* __restrict ii = d.ii;
  [[maybe_unused]] const double* __restrict r = d.r;
  double vv = 0, ke2 = 0;
  for (std::size_t i = 0; i < d.n; ++i) {
    vx[i] += dt * fx[i] * im[i];
    vy[i] += dt * fy[i] * im[i];
    const double v2 = vx[i] * vx[i] + vy[i] * vy[i];
    vv += v2;
    ke2 += v2 / im[i];
    if constexpr (kRot) {
      om[i] += dt * tq[i] * ii[i];
      const double w = om[i] * (r[i * d.r_stride] + d.r_add);
      vv += w * w;
      ke2 += om[i] * om[i] / ii[i];
    }
  }
  return {vv, ke2};
}

// The mixing v <- keep v + c g redirects the velocity; with unequal masses
// it could also raise the kinetic energy, which FIRE's dynamics must not
// gain from nowhere (the energy guard would rightly stop it). The kinetic
// energy after it, from the sums (v after the kick is v + dt F/m, so
// sum m v.g grows by dt |F'|^2), is capped at the one before by scaling both
// coefficients.
double mix_scale(const Sums& s, const Kicked& k, double dt, double keep, double c) {
  const double after = keep * keep * k.ke2 + 2.0 * keep * c * (s.mvg + dt * s.ff) + c * c * s.mgg;
  return after > k.ke2 && after > 0.0 ? std::sqrt(k.ke2 / after) : 1.0;
}

// v = keep v + c F in the scaled coordinates (FIRE's mixing with
// keep = 1 - alpha, c = alpha |v| / |F|), then the disks' drift x += h v;
// returns the largest squared displacement from the reference positions.
template <bool kRot>
double mix_drift_disks(const Dofs& d, double keep, double c, double h, double* __restrict x, double* __restrict y,
                       const double* __restrict xr, const double* __restrict yr) {
  double* __restrict vx = d.vx;
  double* __restrict vy = d.vy;
  const double* __restrict fx = d.fx;
  const double* __restrict fy = d.fy;
  [[maybe_unused]] double* __restrict om = d.om;
  [[maybe_unused]] const double* __restrict tq = d.tq;
  [[maybe_unused]] const double* __restrict r = d.r;
  double d2 = 0;
  for (std::size_t i = 0; i < d.n; ++i) {
    vx[i] = keep * vx[i] + c * fx[i];
    vy[i] = keep * vy[i] + c * fy[i];
    if constexpr (kRot) om[i] = keep * om[i] + c * tq[i] / (r[i] * r[i]);
    x[i] += h * vx[i];
    y[i] += h * vy[i];
    const double dx = x[i] - xr[i], dy = y[i] - yr[i];
    d2 = std::max(d2, dx * dx + dy * dy);
  }
  return d2;
}

void mix_bodies(const Dofs& d, double keep, double c) {
  for (std::size_t i = 0; i < d.n; ++i) {
    const double l = d.r[i * d.r_stride] + d.r_add;
    d.vx[i] = keep * d.vx[i] + c * d.fx[i];
    d.vy[i] = keep * d.vy[i] + c * d.fy[i];
    d.om[i] = keep * d.om[i] + c * d.tq[i] / (l * l);
  }
}

}  // namespace

void FireStepper::begin() {
  const System& y = sys_;
  FireState& f = sys_.s_.fire;
  f.dt = y.dt_;
  // The ceiling never passes the leapfrog's stability bound for the stiffest
  // contact now present (omega dt < 2, i.e. dt < t_c / pi, with a margin):
  // a step beyond it makes FIRE restart over and over instead of converging.
  // Contact frequencies go as overlap^(1/4), so t_c at the present overlap
  // follows from the t_c the step was sized for.
  const double xi = std::max(y.max_overlap_ratio(), 1e-12);
  const double stable = y.scene_.fire_dt_max * y.t_c_ * std::pow(y.dt_overlap_ / xi, 0.25);
  f.dt_max = std::max(y.dt_, stable);
  f.alpha = kAlphaStart;
  f.n_pos = 0;
  f.steps = 0;
}

// A deeper overlap re-sizes t_c (run_guarded) and the ceiling with it, by
// begin()'s rule (fire_dt_max t_c, at least dt); any other failure halves the
// ceiling.
void FireStepper::after_failure(double observed) {
  const System& y = sys_;
  FireState& f = sys_.s_.fire;
  f.dt_max = observed > 0.0 ? std::min(f.dt_max, std::max(y.dt_, y.scene_.fire_dt_max * y.t_c_)) : 0.5 * f.dt_max;
  f.dt = std::min(f.dt, f.dt_max);
}

unsigned FireStepper::advance(std::int64_t n, std::int64_t& done) {
  System& y = sys_;
  State& s = y.s_;
  Profile& prof = y.profile_;
  const bool clumps = y.scene_.clumps();
  ParticleArrays& p = s.p;
  BodyArrays& B = s.b;
  const bool rot = y.feat_.rotation;
  const Dofs d = clumps ? Dofs{B.vx.data(), B.vy.data(), B.omega.data(), B.fx.data(), B.fy.data(),
                               B.torque.data(), B.inv_mass.data(), B.inv_inertia.data(), p.r.data(),
                               s.nb_sample, 3, y.lever_}
                        : Dofs{p.vx.data(), p.vy.data(), rot ? p.omega.data() : nullptr, p.fx.data(), p.fy.data(),
                               rot ? p.torque.data() : nullptr, p.inv_mass.data(),
                               rot ? p.inv_inertia.data() : nullptr, p.r.data(), s.n_sample, 1, 0.0};
  const double half_skin = 0.5 * y.skin_, dt_min = kDtMinRatio * y.dt_;
  FireState& f = s.fire;
  for (std::int64_t k = 0; k < n; ++k) {
    const auto t0 = Clock::now();
    double stepped_back = 0.0;
    Sums sm = d.om ? sums<true>(d) : sums<false>(d);
    if (sm.power > 0.0) {
      if (++f.n_pos > kDelay) {
        f.dt = std::min(f.dt * kIncrease, f.dt_max);
        f.alpha *= kAlphaShrink;
      }
    } else {
      f.n_pos = 0;
      if (f.steps >= kDelay) {
        f.dt = std::max(f.dt * kDecrease, dt_min);
        f.alpha = kAlphaStart;
      }
      const auto tb0 = Clock::now();
      y.step_back(0.5 * f.dt);  // the forces are now those at the corrected positions
      stepped_back += seconds(tb0, Clock::now());  // booked as a move (System::displace)
      sm = d.om ? sums<true>(d) : sums<false>(d);
    }
    const double h = f.dt;
    const bool turns = d.om != nullptr;
    const Kicked kk = turns ? kick<true>(d, h) : kick<false>(d, h);
    const double fnorm = std::sqrt(sm.ff);
    double keep = 1.0 - f.alpha, c = fnorm > 0.0 ? f.alpha * std::sqrt(kk.vv) / fnorm : 0.0;
    const double scale = mix_scale(sm, kk, h, keep, c);
    keep *= scale;
    c *= scale;
    if (clumps) {
      mix_bodies(d, keep, c);
      for (std::size_t b = 0; b < s.nb_sample; ++b) {
        B.x[b] += h * B.vx[b];
        B.y[b] += h * B.vy[b];
        B.theta[b] += h * B.omega[b];
      }
      clumps_scatter(s, 0, s.nb_sample, true);
      s.disp_since_build = clumps_displacement(s, y.lever_);
    } else {
      const double d2 = turns ? mix_drift_disks<true>(d, keep, c, h, p.x.data(), p.y.data(), s.x_ref.data(),
                                                      s.y_ref.data())
                              : mix_drift_disks<false>(d, keep, c, h, p.x.data(), p.y.data(), s.x_ref.data(),
                                                       s.y_ref.data());
      s.disp_since_build = std::sqrt(d2) + piston_displacement(s);
    }
    const auto t1 = Clock::now();
    if (s.disp_since_build > half_skin) {
      y.rebuild();
      ++prof.rebuilds;
    }
    const auto t2 = Clock::now();
    const unsigned flags = y.compute_forces(h);  // the springs take the relative move of this step
    const auto t3 = Clock::now();
    prof.integrate_s += seconds(t0, t1) - stepped_back;
    prof.neighbour_s += seconds(t1, t2);
    prof.forces_s += seconds(t2, t3);
    s.time += h;
    ++s.steps;
    ++f.steps;
    ++prof.steps;
    ++done;
    if (flags) return flags;
  }
  return 0;
}

}  // namespace granlab
