#include "client/plot_packing.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace granlab::plot {
namespace {

std::string fmt(const char* f, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}

// Contacts per body (a clump is one grain), piston contacts included.
std::vector<int> contacts_per_body(const SnapshotRecord& s, int ppb) {
  std::vector<int> z(s.x.size() / ppb + 1, 0);
  for (std::size_t k = 0; k < s.ci.size(); ++k) {
    if (s.fn[k] <= 0) continue;
    ++z[s.ci[k] / ppb];
    ++z[s.cj[k] / ppb];
  }
  return z;
}

// The contacts as segments in force_classes widths (the strongest widest),
// their images in the margins too.
void add_force_chains(Figure& f, const SnapshotRecord& s, const PackingOptions& opt) {
  const double L = s.r_max, W = s.width / L;
  // Below what 1 Pa of stress puts on a grain, a force is round-off (the
  // deposit's touching contacts carry ~1e-17 N): no chain is drawn for it.
  const double floor = 1.0 * L * L;
  double fmax = 0;
  for (double v : s.fn) fmax = std::max(fmax, v);
  if (fmax < floor) f.title += " (none carry force)";
  if (fmax >= floor) {
    const int nc = opt.force_classes;
    const double lw_max = opt.px_per_rmax > 0 ? std::clamp(0.35 * opt.px_per_rmax, 0.6, opt.max_line_width)
                                              : opt.max_line_width;
    std::vector<Series> cls(nc);
    for (int q = 0; q < nc; ++q) {
      const double mid = (q + 0.5) / nc;
      cls[q].style = fmt("vectors nohead lw %.3g lc rgb '#b00000'", lw_max * mid / ((nc - 0.5) / nc));
      cls[q].using_cols = "1:2:3:4";
      cls[q].title = q == nc - 1 ? fmt("|F_n| up to %.3g N", fmax) : "";
    }
    for (std::size_t k = 0; k < s.ci.size(); ++k) {
      if (s.fn[k] < floor) continue;
      const int q = std::min(nc - 1, static_cast<int>(s.fn[k] / fmax * nc));
      const double xi = s.x[s.ci[k]] / L, yi = s.y[s.ci[k]] / L;
      double dx = s.x[s.cj[k]] / L - xi;
      const double dy = s.y[s.cj[k]] / L - yi;
      dx -= W * std::round(dx / W);  // minimum image
      cls[q].rows.push_back({xi, yi, dx, dy});
      // The same segment in the image margins beyond the cell's edges.
      const double lo = std::min(xi, xi + dx), hi = std::max(xi, xi + dx), margin = 0.06 * W;
      if (lo < margin) cls[q].rows.push_back({xi + W, yi, dx, dy});
      if (hi > W - margin) cls[q].rows.push_back({xi - W, yi, dx, dy});
    }
    for (auto& c : cls)
      if (!c.rows.empty()) f.series.push_back(std::move(c));
  }
}

void add_colour_scale(Figure& f, PackingColour colour, double rmin, double rmax) {
  if (colour == PackingColour::kSize) {
    f.preamble.push_back("set palette defined (0 '#2c7bb6', 0.5 '#ffffbf', 1 '#d7191c')");
    f.preamble.push_back("set cblabel 'R / R_{max}'");
    if (rmax > rmin) f.preamble.push_back(fmt("set cbrange [%.6g:%.6g]", rmin, rmax));
  } else {
    f.preamble.push_back("set palette maxcolors 9");
    f.preamble.push_back("set palette defined (0 '#ffffff', 1 '#fee391', 3 '#fe9929', 5 '#cc4c02', 8 '#662506')");
    f.preamble.push_back("set cbrange [-0.5:8.5]; set cbtics 1; set cblabel 'contacts per grain'");
  }
}

}  // namespace

Result<Figure> packing_figure(const SnapshotRecord& s, const PackingOptions& opt) {
  if (s.x.empty()) return Status::InvalidArgument("snapshot of state " + std::to_string(s.index) + " has no grains");
  if (opt.force_classes < 1 || opt.force_classes > 20)
    return Status::InvalidArgument("force_classes = " + std::to_string(opt.force_classes) + ": must be 1..20");
  const double L = s.r_max, W = s.width / L;
  const std::size_t n = s.x.size();
  const int ppb = std::max(1, s.particles_per_body);
  const std::vector<int> z = contacts_per_body(s, ppb);
  double ymin = 1e300, ymax = -1e300;
  const bool tiny = opt.px_per_rmax > 0 && opt.px_per_rmax < 5;
  const std::string outline = tiny ? " noborder" : " border lc rgb '#303030'";
  Series sample{"", "circles lc palette fs solid 0.85" + outline, "1:2:3:4", {}};
  Series piston{"pistons", "circles lc rgb '#a0a0a0' fs solid 0.9" + outline, "1:2:3", {}};
  double rmin = 1e300, rmax = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = s.x[i] / L, y = s.y[i] / L, r = s.r[i] / L;
    ymin = std::min(ymin, y - r);
    ymax = std::max(ymax, y + r);
    const double c = opt.colour == PackingColour::kSize ? r : double(z[i / ppb]);
    if (s.group[i] == 0) {
      rmin = std::min(rmin, r);
      rmax = std::max(rmax, r);
    }
    Series& to = s.group[i] == 0 ? sample : piston;
    auto put = [&](double xx) {
      if (s.group[i] == 0) to.rows.push_back({xx, y, r, c});
      else to.rows.push_back({xx, y, r});
    };
    put(x);
    // Periodic images near the cell's edges (the margin drawn beyond them).
    const double margin = 0.06 * W;
    if (x - r < margin) put(x + W);
    if (x + r > W - margin) put(x - W);
  }
  Figure f;
  char title[160];
  std::snprintf(title, sizeof title, "State %lld (cycle %d, %s)%s", static_cast<long long>(s.index), s.cycle,
                s.label == "start" ? "deposit" : (s.label == "final_load" ? "final loading" : "end of cycle"),
                opt.forces ? ", force chains" : "");
  f.title = title;
  f.xlabel = "x / R_{max}";
  f.ylabel = "y / R_{max}";
  f.series.push_back(std::move(sample));
  if (!piston.rows.empty()) f.series.push_back(std::move(piston));
  if (opt.forces) add_force_chains(f, s, opt);
  // A margin of images on both sides shows the cell's edges and what
  // crosses them.
  const double pad = 0.02 * (ymax - ymin), xpad = 0.06 * W;
  f.preamble = {
      "set size ratio -1",
      fmt("set xrange [%.6g:%.6g]; set yrange [%.6g:%.6g]", -xpad, W + xpad, ymin - pad, ymax + pad),
      "unset grid",
      "set key outside bottom center horizontal",
      // The periodic cell's edges and the piston faces.
      fmt("set arrow from 0,graph 0 to 0,graph 1 nohead dt 2 lw 1.5 lc rgb '#0060c0' front; "
          "set arrow from %.6g,graph 0 to %.6g,graph 1 nohead dt 2 lw 1.5 lc rgb '#0060c0' front",
          W, W),
      fmt("set arrow from 0,%.6g to %.6g,%.6g nohead lw 1 lc rgb '#404040' front", s.face_bottom / L, W,
          s.face_bottom / L),
      fmt("set arrow from 0,%.6g to %.6g,%.6g nohead lw 1 lc rgb '#404040' front", s.face_top / L, W, s.face_top / L),
  };
  add_colour_scale(f, opt.colour, rmin, rmax);
  return f;
}

}  // namespace granlab::plot
