// The packing (the study's Fig. 1) from a snapshot: sample grains coloured by
// size or by coordination, piston grains grey, the periodic cell (dashed
// x = 0 and x = W, with a margin of periodic images beyond them)
// and the piston faces; optionally the force chains, a segment between the
// centres of every contact whose width grows with |F_n| (contacts carrying
// less than 1 Pa x R_max^2, round-off such as the deposit's touching
// contacts, draw none).
//
// gnuplot draws it from datablocks (`with circles`): a 10^4-grain packing
// renders in about a second (docs/benchmarks.md, "Pictures"), so no second drawing
// library is needed.
#pragma once

#include "client/gnuplot.h"
#include "dem/snapshot.h"

namespace granlab::plot {

enum class PackingColour { kSize, kCoordination };

struct PackingOptions {
  PackingColour colour = PackingColour::kSize;
  bool forces = false;
  // Force chains are drawn in this many width classes of |F_n| / max|F_n|
  // (gnuplot has no per-segment line width); width ∝ the class's mid force.
  int force_classes = 5;
  double max_line_width = 4.0;  // gnuplot lw of the strongest class, at most
  // Pixels per R_max in the image, if known: small grains get thinner chains
  // and no outlines, or 10^4 grains would be all ink.
  double px_per_rmax = 0;
};

Result<Figure> packing_figure(const SnapshotRecord& s, const PackingOptions& opt);

}  // namespace granlab::plot
