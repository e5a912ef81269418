// Pictures of one job: hysteresis loops, K(sigma_yy), Mohr
// circles, contact-angle histogram and rose, entropy over the states. Each
// builder turns a job's rows into a gnuplot Figure; nothing is computed here
// that the worker has not reported, except the geometry of drawing (circles,
// fitted curves evaluated from their reported parameters).
#pragma once

#include <string>
#include <vector>

#include "client/gnuplot.h"
#include "client/plot_rows.h"

namespace granlab::plot {

// "#rrggbb" for cycle k of n (1-based): dark blue (first) to dark red (last).
std::string cycle_colour(int k, int n);

// sigma_yy (MPa) against eps_yy, one closed loop per cycle (each starts at
// the previous cycle's last state, which is its first).
Result<Figure> loops_figure(const JobRows& rows);
// The K(sigma_yy) curve of every cycle and the limit cycle's power-law fit
// K = K0 + a (sigma/sigma0 - 1)^alpha (Eq. 7).
Result<Figure> bulk_figure(const JobRows& rows);
// Mohr circles of the loading states of the first, a middle and the last
// cycle (at most 12 per cycle, evenly spaced) with their fitted envelopes
// |tau| = c + mu_M sigma (upper half-plane).
Result<Figure> mohr_figure(const JobRows& rows);
// Contact-angle distribution at the given states (indices; empty: the
// deposit and the final loading states of the first and the last cycle).
Result<Figure> angle_histogram_figure(const JobRows& rows, const std::vector<long long>& states);
Result<Figure> angle_rose_figure(const JobRows& rows, const std::vector<long long>& states);
// Contact-angle entropy S against the state index, one series per cycle.
Result<Figure> entropy_figure(const JobRows& rows);
// a_c, a_n, a_t, a_l against the state index, and the stress-force-fabric
// estimate of q/p beside the measured (Love-Weber) q/p (docs/physics.md).
Result<Figure> anisotropy_figure(const JobRows& rows);

// The states the angle pictures use by default (see above).
std::vector<long long> default_angle_states(const JobRows& rows);

}  // namespace granlab::plot
