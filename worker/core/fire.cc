// FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584, 2020, Algorithm 2:
// semi-implicit Euler, initial delay, half step back on P <= 0) for frictional
// grains (docs/physics.md, FIRE). What makes it correct for friction:
//
// - The degrees of freedom are (v_x, v_y, l omega) with forces (F_x, F_y,
//   tau / l), l the unit's lever (disk radius, clump circumscribed radius),
//   so P = F.v + tau omega and the mixing treats a turn like a slide.
// - The Mindlin springs are loaded by the force kernel with the relative
//   velocity the drift just used times the step the drift just used (fctx_.dt
//   is set to FIRE's dt around the force call), which is the relative move
//   itself, whatever dt FIRE has chosen.
// - The step back moves the grains through System::displace, which loads
//   (here: unloads) every spring by the relative move, as for any move made
//   outside the integrator; the Coulomb limit holds after it.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/system.h"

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
  double lever(std::size_t i) const { return r[i * r_stride] + r_add; }
};

struct Sums {
  double power = 0, ff = 0;
};

Sums sums(const Dofs& d) {
  Sums s;
  for (std::size_t i = 0; i < d.n; ++i) {
    s.power += d.fx[i] * d.vx[i] + d.fy[i] * d.vy[i];
    s.ff += d.fx[i] * d.fx[i] + d.fy[i] * d.fy[i];
    if (d.om) {
      const double t = d.tq[i] / d.lever(i);
      s.power += d.tq[i] * d.om[i];
      s.ff += t * t;
    }
  }
  return s;
}

// v += dt F/m; returns |v|^2 after it.
double kick(const Dofs& d, double dt) {
  double vv = 0;
  for (std::size_t i = 0; i < d.n; ++i) {
    d.vx[i] += dt * d.fx[i] * d.im[i];
    d.vy[i] += dt * d.fy[i] * d.im[i];
    vv += d.vx[i] * d.vx[i] + d.vy[i] * d.vy[i];
    if (d.om) {
      d.om[i] += dt * d.tq[i] * d.ii[i];
      const double w = d.om[i] * d.lever(i);
      vv += w * w;
    }
  }
  return vv;
}

// v = (1 - alpha) v + alpha |v| F / |F| in the scaled coordinates.
void mix(const Dofs& d, double alpha, double vnorm, double fnorm) {
  if (!(fnorm > 0.0)) return;
  const double keep = 1.0 - alpha, c = alpha * vnorm / fnorm;
  for (std::size_t i = 0; i < d.n; ++i) {
    d.vx[i] = keep * d.vx[i] + c * d.fx[i];
    d.vy[i] = keep * d.vy[i] + c * d.fy[i];
    if (d.om) {
      const double l = d.lever(i);
      d.om[i] = keep * d.om[i] + c * d.tq[i] / (l * l);
    }
  }
}

}  // namespace

void System::fire_begin() {
  FireState& f = s_.fire;
  f.dt = dt_;
  f.dt_max = scene_.fire_dt_max * dt_;
  f.alpha = kAlphaStart;
  f.n_pos = 0;
  f.steps = 0;
}

Status System::run_fire(std::int64_t steps) { return run_guarded(steps, true); }

unsigned System::fire_steps_unguarded(std::int64_t n, std::int64_t& done) {
  const bool clumps = scene_.clumps();
  ParticleArrays& p = s_.p;
  BodyArrays& B = s_.b;
  const bool rot = feat_.rotation;
  const Dofs d = clumps ? Dofs{B.vx.data(), B.vy.data(), B.omega.data(), B.fx.data(), B.fy.data(),
                               B.torque.data(), B.inv_mass.data(), B.inv_inertia.data(), p.r.data(),
                               s_.nb_sample, 3, lever_}
                        : Dofs{p.vx.data(), p.vy.data(), rot ? p.omega.data() : nullptr, p.fx.data(), p.fy.data(),
                               rot ? p.torque.data() : nullptr, p.inv_mass.data(),
                               rot ? p.inv_inertia.data() : nullptr, p.r.data(), s_.n_sample, 1, 0.0};
  const double half_skin = 0.5 * skin_, dt_min = kDtMinRatio * dt_;
  FireState& f = s_.fire;
  for (std::int64_t k = 0; k < n; ++k) {
    const auto t0 = Clock::now();
    Sums sm = sums(d);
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
      step_back(0.5 * f.dt);  // the forces are now those at the corrected positions
      sm = sums(d);
    }
    const double vv = kick(d, f.dt);
    mix(d, f.alpha, std::sqrt(vv), std::sqrt(sm.ff));
    const double h = f.dt;
    if (clumps) {
      for (std::size_t b = 0; b < s_.nb_sample; ++b) {
        B.x[b] += h * B.vx[b];
        B.y[b] += h * B.vy[b];
        B.theta[b] += h * B.omega[b];
      }
      clumps_scatter(s_, 0, s_.nb_sample, true);
      s_.disp_since_build = clumps_displacement(s_, lever_);
    } else {
      for (std::size_t i = 0; i < s_.n_sample; ++i) {
        p.x[i] += h * p.vx[i];
        p.y[i] += h * p.vy[i];
      }
      s_.disp_since_build = disks_displacement(s_);
    }
    const auto t1 = Clock::now();
    if (s_.disp_since_build > half_skin) {
      rebuild();
      ++profile_.rebuilds;
    }
    const auto t2 = Clock::now();
    fctx_.dt = h;  // the springs take the relative move of this step
    const unsigned flags = compute_forces();
    fctx_.dt = dt_;
    const auto t3 = Clock::now();
    profile_.integrate_s += seconds(t0, t1);
    profile_.neighbour_s += seconds(t1, t2);
    profile_.forces_s += seconds(t2, t3);
    s_.time += h;
    ++s_.steps;
    ++f.steps;
    ++profile_.steps;
    ++done;
    if (flags) return flags;
  }
  return 0;
}

}  // namespace granlab
