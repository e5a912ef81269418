// Measurements of one (relaxed) state (docs/physics.md, Measurements).
// Everything here reads the System and computes; nothing changes it.
//
// Geometry: the bottom piston's inner face is the highest point of its
// grains, the top piston's the lowest point of its grains; the sample height
// h is the distance between the faces and eps_yy = (H0 - h)/H0. Stresses use
// the thickness t = 2 R_av and are compressive-positive, in Pa.
//
// Porosity counts the area of sample grains between the two faces (a grain
// cut by a face counts only its part inside); piston grains never reach past
// their face by construction. Clumps count the union area of their three
// disks (exact for the clump; clipping at the faces is done per member disk
// scaled by the clump's union/sum ratio, an approximation documented here).
#pragma once

#include <cstdint>
#include <vector>

#include "dem/fabric.h"
#include "dem/system.h"

namespace granlab {

struct MeasureParams {
  double h0 = 0;          // sample height of the initial packing, m
  int angle_bins = 36;
  int overlap_bins = 50;
  double overlap_hist_max = 0.3;  // overlap histogram covers [0, this) of R_i+R_j; beyond: overflow
};

struct StateMeasure {
  double height = 0, eps_yy = 0;
  double face_bottom = 0, face_top = 0;
  double sigma_yy_bottom = 0, sigma_yy_top = 0, sigma_yy = 0;  // Pa
  // Pa, study's method: the mean over `line_cuts` vertical cuts spaced
  // 2 Rmax (x = W/2 when the box holds one), and its standard error.
  double sigma_xx_line = 0, sigma_xx_line_err = 0;
  std::int64_t line_cuts = 0;
  double lw_xx = 0, lw_yy = 0, lw_xy = 0;                        // Pa, Love–Weber tensor
  std::int64_t n_grains = 0;     // sample grains (bodies)
  std::int64_t contacts = 0;     // contacts involving a sample grain
  double coordination = 0;       // Z, piston contacts included, pistons not counted as grains
  double coordination_no_rattlers = 0;
  std::int64_t rattlers = 0;
  // Z_m = (sum of contacts per grain - N1) / (N - N0 - N1), N0 and N1 the
  // grains with no contact and with one (piston contacts count).
  double mechanical_coordination = 0;
  double rattler_fraction = 0;  // rattlers / grains
  // Per sample grain (body), for snapshots: its contacts (as in Z) and
  // whether the rattler removal took it out.
  std::vector<std::int32_t> grain_contacts;
  std::vector<std::uint8_t> grain_rattler;
  Fabric fabric;                // the sample-sample contacts' anisotropies (fabric.h)
  double porosity = 0;
  std::vector<std::uint64_t> angle_counts;
  double entropy = 0;            // of angle_counts, nats
  double overlap_mean = 0, overlap_max = 0;
  std::vector<std::uint64_t> overlap_counts;
  std::uint64_t overlap_overflow = 0;
  double kinetic = 0, elastic = 0;  // J
};

// The contact law of neighbour pair `k` (State::pairs) evaluated at the
// current state without advancing its history; zero forces when the pair does
// not overlap.
struct ContactForce {
  double nx = 0, ny = 0, xi = 0, fn = 0, f = 0;  // normal (i -> j), overlap, normal force, tangential f (F_s on j = -f t)
  bool touching = false;  // overlap > -kTouchTolerance (R_i + R_j): counted as a contact
};
// Grains closer than this fraction of R_i + R_j to tangency touch: the
// deposit's contacts are tangencies computed in floating point (|xi| ~ 1e-15
// of R_i + R_j either side of zero), far below any gap that matters. They
// carry no force but count in Z, the contact angles and S.
inline constexpr double kTouchTolerance = 1e-9;
ContactForce contact_at(const System& sys, std::size_t k);

// Sample height between the piston faces (m).
double sample_height(const System& sys, double* face_bottom = nullptr, double* face_top = nullptr);

Result<StateMeasure> measure(const System& sys, const MeasureParams& prm);

// Union area of a clump of three disks of radius 1 whose centres form an
// equilateral triangle of side 2 beta (exact to ~1e-10).
double clump_union_area(double beta);

}  // namespace granlab
