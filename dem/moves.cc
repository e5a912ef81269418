// Every move made outside the integrator: a rigid piston jump, an affine
// strain step, FIRE's step back.
// All go through displace(), which loads the tangential springs with the
// relative move each pair underwent (docs/physics.md, Moves outside the
// integrator), so none of them loses or invents friction.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "dem/contact_kernel.h"
#include "dem/measure.h"
#include "dem/system.h"

namespace granlab {

template <class Move>
void System::displace(double max_disp, Move&& move, std::span<const double> disk_turns) {
  const auto t0 = std::chrono::steady_clock::now();
  const bool clumps = scene_.clumps();
  ParticleArrays& p = s_.p;
  bool wide = false;
  if (feat_.tangential) {
    // Every pair that can touch during the move must be in the list that
    // carries its spring: two grains close by up to 2 max_disp.
    if (s_.disp_since_build + max_disp > 0.5 * skin_) {
      rebuild(skin_ + 2.0 * max_disp);
      wide = true;
    }
    move_x0_.assign(p.x.begin(), p.x.end());
    move_y0_.assign(p.y.begin(), p.y.end());
    if (clumps) move_th0_.assign(s_.b.theta.begin(), s_.b.theta.end());
  }
  move();
  if (feat_.tangential) {
    const double lim = law_.cp.mu * scene_.kn / scene_.ks;  // the law in force now (closing clumps: 0)
    // Disks turn only in a FIRE step-back (disk_turns); clumps by their angle.
    const bool spin = clumps || !disk_turns.empty();
    for (std::size_t k = 0; k < s_.pairs.size(); ++k) {
      const Pair& pr = s_.pairs[k];
      const double d0x = move_x0_[pr.j] - move_x0_[pr.i] + pr.shift, d0y = move_y0_[pr.j] - move_y0_[pr.i];
      const auto [d1x, d1y] = separation(p, pr);
      double turn = 0.0;
      if (spin && !clumps) {
        turn = p.r[pr.i] * disk_turns[pr.i] + p.r[pr.j] * disk_turns[pr.j];
      } else if (spin) {
        const std::size_t bi = static_cast<std::size_t>(pr.i) / 3, bj = static_cast<std::size_t>(pr.j) / 3;
        turn = p.r[pr.i] * (s_.b.theta[bi] - move_th0_[bi]) + p.r[pr.j] * (s_.b.theta[bj] - move_th0_[bj]);
      }
      s_.history[k] = spring_after_move(s_.history[k], d0x, d0y, d1x, d1y, pr.sumr, turn, lim);
    }
  }
  s_.disp_since_build = clumps ? clumps_displacement(s_, lever_) : disks_displacement(s_);
  if (wide || s_.disp_since_build > 0.5 * skin_) rebuild();
  refresh_forces();
  profile_.moves_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void System::step_back(double h) {
  ParticleArrays& p = s_.p;
  BodyArrays& B = s_.b;
  double reach = 0.0;
  std::span<const double> turns;
  if (scene_.clumps()) {
    for (std::size_t b = 0; b < s_.nb_sample; ++b)
      reach = std::max(reach, h * (std::hypot(B.vx[b], B.vy[b]) + std::fabs(B.omega[b]) * lever_));
  } else {
    for (std::size_t i = 0; i < s_.n_sample; ++i) reach = std::max(reach, h * std::hypot(p.vx[i], p.vy[i]));
    if (feat_.rotation && feat_.tangential) {
      step_turns_.assign(p.size(), 0.0);
      for (std::size_t i = 0; i < s_.n_sample; ++i) step_turns_[i] = -h * p.omega[i];
      turns = step_turns_;
    }
  }
  // Stopped inside the move, so the forces displace() evaluates at the end
  // carry no velocity-dependent part, as FIRE's next kick expects.
  displace(reach, [&] {
    if (scene_.clumps()) {
      for (std::size_t b = 0; b < s_.nb_sample; ++b) {
        B.x[b] -= h * B.vx[b];
        B.y[b] -= h * B.vy[b];
        B.theta[b] -= h * B.omega[b];
        B.vx[b] = B.vy[b] = B.omega[b] = 0.0;
      }
      clumps_scatter(s_, 0, s_.nb_sample, true);
    } else {
      for (std::size_t i = 0; i < s_.n_sample; ++i) {
        p.x[i] -= h * p.vx[i];
        p.y[i] -= h * p.vy[i];
        p.vx[i] = p.vy[i] = 0.0;
        if (feat_.rotation) p.omega[i] = 0.0;
      }
    }
  }, turns);
}

void System::move_pistons(double dy_bottom, double dy_top) {
  const double dy[2] = {dy_bottom, dy_top};
  displace(std::max(std::fabs(dy_bottom), std::fabs(dy_top)), [&] { shift_pistons(dy); });
}

void System::shift_pistons(const double dy[2]) {
  for (int k = 0; k < 2; ++k) {
    const std::size_t b = k == 0 ? s_.n_sample : s_.n_bottom, e = k == 0 ? s_.n_bottom : s_.p.size();
    for (std::size_t i = b; i < e; ++i) s_.p.y[i] += dy[k];
    if (scene_.clumps()) {
      const std::size_t bb = k == 0 ? s_.nb_sample : s_.nb_bottom, be = k == 0 ? s_.nb_bottom : s_.b.size();
      for (std::size_t i = bb; i < be; ++i) s_.b.y[i] += dy[k];
    }
    s_.piston_y[k] += dy[k];
  }
}

void System::strain_y(double d_eps, double yc) {
  ParticleArrays& p = s_.p;
  const bool clumps = scene_.clumps();
  double dy[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    const std::size_t b = k == 0 ? s_.n_sample : s_.n_bottom, e = k == 0 ? s_.n_bottom : p.size();
    if (e == b) continue;
    double face = k == 0 ? -1e300 : 1e300;
    for (std::size_t i = b; i < e; ++i) face = k == 0 ? std::max(face, p.y[i] + p.r[i]) : std::min(face, p.y[i] - p.r[i]);
    dy[k] = -(face - yc) * d_eps;
  }
  double reach = std::max(std::fabs(dy[0]), std::fabs(dy[1]));
  for (std::size_t i = 0; i < s_.n_sample; ++i) reach = std::max(reach, std::fabs((p.y[i] - yc) * d_eps));
  displace(reach, [&] {
    if (clumps) {
      for (std::size_t b = 0; b < s_.nb_sample; ++b) s_.b.y[b] = yc + (s_.b.y[b] - yc) * (1.0 - d_eps);
      clumps_scatter(s_, 0, s_.nb_sample, true);
    } else {
      for (std::size_t i = 0; i < s_.n_sample; ++i) p.y[i] = yc + (p.y[i] - yc) * (1.0 - d_eps);
    }
    shift_pistons(dy);
  });
}

}  // namespace granlab
