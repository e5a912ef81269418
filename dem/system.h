// A composed simulation: the scene's physics chosen once into a pipeline of
// specialised stages (neighbour update, forces, integrate, guards), each timed
// into a Profile. The caller (protocol, tests, benchmark) moves the pistons and
// asks for steps; the system guards every step against broken assumptions
// (docs/physics.md, Guards) and either retries from its last good state with a
// smaller dt or returns a specific error. It never returns a wrong number
// silently.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "dem/forces.h"
#include "dem/integrate.h"
#include "dem/pair_list.h"
#include "dem/scene.h"
#include "dem/state.h"
#include "dem/stepper.h"
#include "common/status.h"

namespace granlab {

// Hand-made configurations (tests, benchmarks): one entry per grain (a disk,
// or a clump centred at x, y with orientation theta when angularity > 0).
struct GrainSpec {
  double x = 0, y = 0, r = 0;
  double vx = 0, vy = 0, omega = 0, theta = 0;
  int group = 0;  // 0 = sample, 1 = bottom piston, 2 = top piston
};
struct Layout {
  double width = 0;  // periodic width, m
  std::vector<GrainSpec> grains;
};

// Implementations of the pair-force loop, chosen once per System: the fused
// scalar loop (any x86-64), or the two-pass loop whose first pass is
// vectorised for AVX-512 (forces_simd.h). They compute the same bits.
enum class ForceKernel { kScalar, kAvx2, kAvx512 };
std::vector<ForceKernel> available_force_kernels();  // scalar first, best last
ForceKernel best_force_kernel();
const char* force_kernel_name(ForceKernel k);

// Where a System's time goes (s): the neighbour list, the force loop, the
// integrator, the guards (snapshots and checks), and moves made outside the
// integrator (strain steps, piston jumps, FIRE's step back; each with the
// force evaluation at its end).
struct Profile {
  double neighbour_s = 0, forces_s = 0, integrate_s = 0, guards_s = 0, moves_s = 0;
  std::int64_t steps = 0, rebuilds = 0, retries = 0;
};

class System {
 public:
  // The study's packing for a validated scene (packing.h: deposition,
  // pistons, the clumps' closing; docs/physics.md, Packing and pistons).
  static Result<System> build(const Scene& scene);
  // A given configuration; the scene supplies material, damping, numerics.
  static Result<System> from_layout(const Scene& scene, const Layout& layout);

  // Advances `steps` Verlet steps of dt, guarding them (stepper.h; FIRE is
  // FireStepper's).
  Status run(std::int64_t steps);

  // Rigid piston displacement now (stepwise loading) and piston velocities
  // (continuous loading), along y; positive = upwards.
  void move_pistons(double dy_bottom, double dy_top);
  void set_piston_velocity(double v_bottom, double v_top);
  // Homogeneous strain increment along y about y_centre (compression for
  // d_eps > 0): sample grains move affinely, each piston rigidly with its
  // inner face (so the face-to-face height shrinks by exactly d_eps). A
  // better start for the relaxation than moving only the pistons, which would
  // put the whole step into the piston contacts. Both moves load the
  // tangential springs with the displacement they impose (see displace).
  void strain_y(double d_eps, double y_centre);

  // Measurements on the current, synchronised state.
  double kinetic_energy() const;  // translational + rotational, sample only
  double elastic_energy() const;  // Hertz + Mindlin springs
  double max_overlap_ratio() const;  // max xi / (R_i + R_j)
  struct OverlapStats {
    std::int64_t contacts = 0;
    double mean = 0, max = 0;  // of xi / (R_i + R_j) over contacts
  };
  OverlapStats overlap_stats() const;
  // y-force on each piston (0 = bottom, 1 = top) from the last force
  // evaluation (N); a compressed sample pushes the bottom piston down (< 0)
  // and the top piston up (> 0).
  double piston_force(int which) const;
  std::int64_t contacts() const;  // pairs with overlap > 0
  // Mean |net force| over sample bodies and mean elastic |F_n| over contacts
  // (the force-ratio relaxation criterion is their quotient).
  // mean_torque: mean |torque| / lever (radius for disks, circumscribed
  // radius for clumps) over sample bodies, 0 without rotation.
  struct ForceBalance {
    double mean_net = 0, mean_contact = 0, mean_torque = 0;
  };
  ForceBalance force_balance() const;

  const State& state() const { return s_; }
  State& mutable_state() { return s_; }
  const Scene& scene() const { return scene_; }
  Features features() const { return feat_; }
  // The contact law in force: the scene's, but frictionless while a clump
  // deposit is closed (packing.cc). Set it only between steps.
  const ContactLaw& contact_law() const { return law_; }
  void set_contact_law(const ContactLaw& law) { law_ = law; }
  std::string pipeline() const;
  // The force kernel (best available by default; all give the same bits).
  ForceKernel force_kernel() const { return force_kernel_; }
  Status set_force_kernel(ForceKernel k);
  double dt() const { return dt_; }
  double contact_period() const { return t_c_; }
  double width() const { return width_; }
  const Profile& profile() const { return profile_; }
  // Stable hash of the physical state (positions, velocities, history, time).
  std::uint64_t state_hash() const;

  // Checkpoint of everything that determines the future (state, dt and the
  // overlap it is sized for); restoring into a System composed from the same
  // scene continues bit for bit.
  std::string save() const;
  Status restore(std::string_view bytes);
  // The header of saved bytes (magic, version, scene hash), without a System.
  static Status check_saved_header(std::string_view bytes, std::string_view scene_hash);

  // Sizes dt for contacts up to this overlap ratio (docs/physics.md, Time
  // step); the overlap guard then trips beyond it.
  void resize_dt(double overlap_ratio) { size_dt(overlap_ratio); }
  double dt_overlap() const { return dt_overlap_; }

  // Recomputes forces at the current positions without advancing history
  // (after a piston move or a restore).
  void refresh_forces();

 private:
  System() = default;
  Status compose();
  void rebuild(double skin);
  void rebuild() { rebuild(skin_); }
  // Moves grains outside the integrator: `move` changes positions only (no
  // displacement above max_disp, m), and turns disks by disk_turns (rad per
  // particle; empty: no disk turns). Every touching pair's spring is loaded
  // with the relative displacement the move imposed, as dynamics would load
  // it (spring_after_move), so a strain step or a piston jump keeps friction.
  template <class Move>
  void displace(double max_disp, Move&& move, std::span<const double> disk_turns = {});
  // Zero, pair loop, gather; the springs advance by the slip over spring_dt
  // (0: evaluated without advancing).
  unsigned compute_forces(double spring_dt);
  void refresh_caches();      // StateCaches from StateCore (after a restore)
  // The steppers and the guarded run take the steps (stepper.h).
  friend class VerletStepper;
  friend class FireStepper;
  friend Status run_guarded(System& sys, Stepper& stepper, std::int64_t steps);
  // FIRE's correction on P <= 0: every sample unit goes back by h v and
  // turns back by h omega, through displace (so the springs unload by the
  // relative move), and stops.
  void step_back(double h);
  Status check_state(double e0, bool work_free) const;
  void size_dt(double overlap_ratio);
  void shift_pistons(const double dy[2]);

  Scene scene_;
  Features feat_;
  State s_;
  double width_ = 0, skin_ = 0, max_radius_ = 0, lever_ = 0;
  double dt_ = 0, t_c_ = 0, dt_overlap_ = 0;
  double c_tsuji_ = 0;
  double y_lo_ = -1e300, y_hi_ = 1e300;  // a sample particle outside has left the box
  ContactLaw law_;
  IntegrateCtx ictx_;
  PairListParams plp_;
  PairListScratch pair_scratch_;
  BodyDamping body_damping_ = BodyDamping::kNone;
  ForceKernel force_kernel_ = ForceKernel::kScalar;
  unsigned (*force_fn_)(State&, const ForceCtx&) = nullptr;
  void (*kick_drift_fn_)(State&, const IntegrateCtx&, double) = nullptr;
  void (*kick_fn_)(State&, const IntegrateCtx&) = nullptr;
  Profile profile_;
  std::vector<double> move_x0_, move_y0_, move_th0_;  // displace(): positions before the move (scratch)
  std::vector<double> step_turns_;  // step_back(): each disk's turn (scratch)
};

}  // namespace granlab
