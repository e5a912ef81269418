// The mutable state of a simulation, in one struct so a snapshot (guard
// retry) or a checkpoint is a copy of it. Hot per-particle data is kept as
// structure of arrays, laid out in three ranges:
//
//   [0, n_sample)          sample particles (integrated)
//   [n_sample, n_bottom)   bottom-piston particles (rigid, moved by the caller)
//   [n_bottom, n)          top-piston particles
//
// "Particles" are the collision disks. For plain disks each particle is its
// own body. For clumps (angularity > 0) three consecutive particles form one
// body; bodies have their own arrays and ranges in the same order.
// Arrays for effects a scene does not have are left empty: a non-rotating
// scene has no omega/torque/inverse inertia at all (docs/physics.md, Grains).
#pragma once

#include <cstdint>
#include <vector>

#include "dem/pair.h"

namespace granlab {

struct ParticleArrays {
  std::vector<double> x, y, vx, vy, fx, fy, r;
  std::vector<double> omega, torque;      // rotation only
  std::vector<double> inv_mass, inv_inertia;  // disks only (bodies carry them for clumps)
  std::vector<std::int64_t> id;           // stable identity across re-sorting (disks)
  std::vector<double> lx, ly;             // clumps: offset from the body centre in its frame
  std::size_t size() const { return x.size(); }
};

struct BodyArrays {  // clumps only
  std::vector<double> x, y, theta, vx, vy, omega, fx, fy, torque, inv_mass, inv_inertia;
  std::vector<std::int64_t> id;
  std::size_t size() const { return x.size(); }
};

// FIRE's own state inside a relaxation (docs/physics.md, FIRE): part of the
// checkpoint, so a relaxation interrupted mid-way resumes bit for bit.
struct FireState {
  double dt = 0;      // the step now (s)
  double dt_max = 0;  // its ceiling (s), halved by a guard retry
  double alpha = 0;   // velocity mixing
  std::int64_t n_pos = 0;  // consecutive steps with P > 0
  std::int64_t steps = 0;  // steps since the relaxation began (FIRE 2.0's initial delay)
};

// A State in three parts. StateCore is what a checkpoint saves and the
// guard snapshots before each chunk of steps; StateCaches can be rebuilt
// from the core at any time (System::refresh_caches); StateScratch is
// overwritten by every force evaluation. Members are reached through State
// as one struct.
struct StateCore {
  ParticleArrays p;
  BodyArrays b;
  std::size_t n_sample = 0, n_bottom = 0;  // particle range ends (see above)
  std::size_t nb_sample = 0, nb_bottom = 0;  // body range ends (clumps)

  PairList pairs;               // sorted by i, then j
  std::vector<double> history;  // tangential spring per pair (tangential only)
  std::vector<double> eta;      // Tsuji damping coefficient per pair (tsuji only)

  double piston_y[2] = {0, 0};   // cumulative displacement of bottom/top piston
  double piston_v[2] = {0, 0};   // piston velocities (continuous loading)
  double time = 0;
  std::int64_t steps = 0;
  // Largest displacement of any particle since the last rebuild (m), from
  // the reference positions taken at that rebuild: the sample's unit (disk,
  // or clump centre plus rotation times lever arm) and each rigid piston.
  double disp_since_build = 0;
  std::vector<double> x_ref, y_ref, theta_ref;  // per integrated unit (disk or clump)
  double piston_ref[2] = {0, 0};
  std::int64_t rebuilds = 0;
  FireState fire;
};

struct StateCaches {
  std::vector<std::int32_t> row_start;  // pairs of particle i: [row_start[i], row_start[i+1])
  // Clumps only (see clump_contacts.h): member pairs grouped by body pair
  // (entries group_entry[group_start[g] .. group_start[g+1]]) and the weight
  // of each member contact, a function of the positions computed with the
  // forces.
  std::vector<std::int32_t> group_start, group_entry;
  std::vector<double> pair_w;
};

struct StateScratch {
  // The force loop's (forces.h) per-pair force on j and tangential force.
  std::vector<double> pair_fx, pair_fy, pair_ft;
  // Clumps: cos and sin of each body's angle at the last position scatter,
  // reused by the velocity scatter of the same step.
  std::vector<double> body_cos, body_sin;
};

struct State : StateCore, StateCaches, StateScratch {};

}  // namespace granlab
