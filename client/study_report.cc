#include "client/study_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <map>
#include <sstream>

#include "client/gnuplot.h"
#include "client/pareto.h"

namespace granlab::cli {

namespace fs = std::filesystem;

namespace {

std::string num(double v, const char* f = "%.10g") {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string percent(double v) {
  if (!std::isfinite(v)) return "";
  if (v == 0) return "0";
  char b[32];
  std::snprintf(b, sizeof b, v * 100 >= 10 ? "%.0f" : "%.2g", v * 100);
  return b;
}

// Exact agreement with the reference (Z is a ratio of integer counts, so a
// setting can reproduce it exactly) cannot sit on a log axis: such points
// are drawn on a line a factor kZeroBelow under the smallest non-zero value
// of the plot, and the plot says so.
constexpr double kZeroBelow = 4.0;

// Quantity names in gnuplot's enhanced text.
constexpr const char* kPlotTitles[kQuantities] = {"μ_M", "K_{final}", "α", "Z", "porosity", "S"};

// gnuplot's enhanced text reads '_' as a subscript: escape it in names.
std::string literal(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '_' || c == '^' || c == '{' || c == '}' || c == '@' || c == '&' || c == '~') out += '\\';
    out += c == '\'' ? '"' : c;
  }
  return out;
}

// "relax_criterion=kinetic_ratio relax_tol=1e-06" -> "kinetic_ratio 1e-06".
std::string values_only(const std::string& label) {
  std::istringstream is(label);
  std::string out, tok;
  while (is >> tok) {
    const auto eq = tok.find('=');
    if (!out.empty()) out += ' ';
    out.append(eq == std::string::npos ? tok : tok.substr(eq + 1));
  }
  return out;
}

}  // namespace

bool is_numerical_axis(const std::string& axis) {
  return axis != "reference" && axis != "seeds" && axis != "box" && axis != "spread" && axis != "seed";
}

std::string verdict_of(const Values& dev, const Tolerances& t, double max_imbalance) {
  std::string out;
  for (int i = 0; i < kQuantities; ++i)
    if (std::isfinite(t.tol[i]) && !(dev[i] <= t.tol[i])) out += (out.empty() ? "" : ", ") + std::string(kQuantityTitles[i]);
  if (!balanced(max_imbalance, t)) out += (out.empty() ? "" : ", ") + std::string("imbalance");
  return out.empty() ? "within" : "OUT: " + out;
}

TextTable study_table(const std::vector<StudyRow>& rows, bool human) {
  TextTable t;
  t.columns = {"axis", "setting", "wall_s", "core_s", "steps", "states", "not_static"};
  for (int i = 0; i < kQuantities; ++i)
    t.columns.push_back(human ? std::string("Δ") + kQuantityTitles[i] + " %" : std::string("dev_") + kQuantityKeys[i]);
  t.columns.push_back(human ? "imbalance %" : "max_imbalance");
  if (!human)
    for (int i = 0; i < kQuantities; ++i) t.columns.push_back(kQuantityKeys[i]);
  if (!human) t.columns.push_back("sample_grains");
  t.columns.push_back("verdict");
  for (const StudyRow& r : rows) {
    std::vector<std::string> c = {r.axis, r.label};
    const bool has_run = r.axis != "spread";
    c.push_back(has_run ? num(r.m.wall_s, human ? "%.1f" : "%.4f") : "");
    c.push_back(has_run ? num(r.core_s, human ? "%.1f" : "%.4f") : "");
    c.push_back(has_run && r.m.steps ? num(static_cast<double>(r.m.steps), human ? "%.3g" : "%.0f") : "");
    c.push_back(has_run && r.m.states ? std::to_string(r.m.states) : "");
    c.push_back(has_run && r.m.states ? std::to_string(r.m.unconverged) : "");
    for (int i = 0; i < kQuantities; ++i) c.push_back(human ? percent(r.dev[i]) : num(r.dev[i]));
    c.push_back(human ? percent(r.m.max_imbalance) : num(r.m.max_imbalance));
    if (!human) {
      for (int i = 0; i < kQuantities; ++i) c.push_back(num(r.m.q[i]));
      c.push_back(r.m.sample_grains ? std::to_string(r.m.sample_grains) : "");
    }
    c.push_back(r.m.ok || !has_run ? r.verdict : "failed: " + r.m.error);
    t.rows.push_back(std::move(c));
  }
  return t;
}

namespace {

// A horizontal line across the plot at level (a fraction; plotted in %).
void add_level(plot::Figure& fig, const std::string& title, const char* style, double level, double x0, double x1) {
  plot::Series s;
  s.title = title;
  s.style = style;
  s.rows = {{x0, level * 100}, {x1, level * 100}};
  fig.series.push_back(s);
}

// Where a deviation of exactly 0 is drawn (a log axis has no 0): kZeroBelow
// below the smallest positive deviation or level.
double zero_line(const std::vector<const StudyRow*>& pts, int q, std::initializer_list<double> levels) {
  double smallest = kNaN;
  for (const StudyRow* r : pts)
    if (r->dev[q] > 0 && !(smallest <= r->dev[q])) smallest = r->dev[q];
  for (double h : levels)
    if (std::isfinite(h) && h > 0 && !(smallest <= h)) smallest = h;
  return std::isfinite(smallest) ? smallest / kZeroBelow : 1e-5;
}

// One point series per axis, in the order the axes first appear, and a label per point.
void add_axis_points(plot::Figure& fig, const std::vector<const StudyRow*>& pts, int q, double zero_at) {
  std::vector<std::string> order;
  std::map<std::string, plot::Series> by_axis;
  static const int kTypes[] = {7, 5, 9, 11, 13, 15, 4, 6, 8, 10};
  for (const StudyRow* r : pts) {
    if (!by_axis.count(r->axis)) {
      plot::Series s;
      s.title = r->axis == "chosen" ? "chosen (all changes together)" : literal(r->axis);
      const int pt = r->axis == "chosen" ? 3 : kTypes[order.size() % 10];
      s.style = "points pt " + std::to_string(pt) + " ps " + (r->axis == "chosen" ? "3 lc rgb 'black'" : "1.6");
      by_axis[r->axis] = s;
      order.push_back(r->axis);
    }
    by_axis[r->axis].rows.push_back({r->core_s, std::max(r->dev[q], zero_at) * 100});
    // Axis rows name their keys in the legend already; label the values.
    // ("tighter" mixes keys: keep them.)
    const std::string lab = r->axis == "chosen"    ? std::string("chosen")
                            : r->axis == "tighter" ? r->label
                                                   : values_only(r->label);
    // The chosen point often sits on an axis value: put its label below.
    fig.preamble.push_back("set label '" + literal(lab) + "' at " + num(r->core_s) + "," +
                           num(std::max(r->dev[q], zero_at) * 100) +
                           (r->axis == "chosen" ? " offset 0.8,-1.0 font ',9,bold'" : " offset 0.8,0.6 font ',9'"));
  }
  for (const std::string& a : order) fig.series.push_back(by_axis[a]);
}

// The Pareto front of the points as a staircase to x1, its points ringed.
void add_pareto_front(plot::Figure& fig, const std::vector<CostError>& ce, double x1) {
  plot::Series front;
  front.title = "Pareto front";
  front.style = "steps lw 2 lc rgb '#d62728'";
  for (std::size_t i : pareto_indices(ce)) front.rows.push_back({ce[i].cost, ce[i].error});
  if (front.rows.empty()) return;
  // Extend the staircase to the right edge: beyond the most accurate
  // point, more cost buys nothing on this plot.
  front.rows.push_back({x1, front.rows.back()[1]});
  fig.series.push_back(front);
  plot::Series ring;
  ring.title = "";
  ring.style = "points pt 6 ps 3 lc rgb '#d62728'";
  ring.rows.assign(front.rows.begin(), front.rows.end() - 1);
  fig.series.push_back(ring);
}

// Quantity q's deviation from the reference against the cost, one point per numerical axis row.
plot::Figure error_vs_cost(const std::vector<const StudyRow*>& pts, int q, double ref_cost, double tol, double spread,
                           double floor) {
  plot::Figure fig;
  fig.title = std::string("Accuracy study: ") + kPlotTitles[q] + " — deviation from the reference vs cost";
  fig.xlabel = "cost [core-seconds]";
  fig.ylabel = std::string("|Δ") + kPlotTitles[q] + "| / reference  [%]";
  fig.logx = fig.logy = true;
  fig.width = 1100;
  fig.height = 700;
  double xmin = std::isfinite(ref_cost) ? ref_cost : 1e300, xmax = std::isfinite(ref_cost) ? ref_cost : 0;
  double ymin = 1e300, ymax = 0;
  const double zero_at = zero_line(pts, q, {tol, spread, floor});
  bool any_zero = false;
  std::vector<CostError> ce;
  for (const StudyRow* r : pts) {
    any_zero |= r->dev[q] == 0;
    const double y = std::max(r->dev[q], zero_at) * 100;
    ce.push_back({r->core_s, y});
    xmin = std::min(xmin, r->core_s), xmax = std::max(xmax, r->core_s);
    ymin = std::min(ymin, y), ymax = std::max(ymax, y);
  }
  for (double h : {tol, spread, floor})
    if (std::isfinite(h) && h > 0) ymin = std::min(ymin, h * 100), ymax = std::max(ymax, h * 100);
  if (pts.empty()) xmin = 1, xmax = 10, ymin = 0.01, ymax = 10;
  // Room on the right for the labels of the dearest points.
  const double x0 = xmin / 1.6, x1 = xmax * 2.5, y0 = ymin / 3, y1 = ymax * 3;
  fig.preamble.push_back("set xrange [" + num(x0) + ":" + num(x1) + "]");
  fig.preamble.push_back("set yrange [" + num(y0) + ":" + num(y1) + "]");
  fig.preamble.push_back("set key outside right top box opaque");
  fig.preamble.push_back("set format y '%g'");
  if (std::isfinite(ref_cost)) {
    fig.preamble.push_back("set arrow from " + num(ref_cost) + ", graph 0 to " + num(ref_cost) +
                           ", graph 1 nohead dashtype 3 lc rgb 'gray40'");
    fig.preamble.push_back("set label 'reference' at " + num(ref_cost) + ", graph 0.97 right offset -0.5,0 tc rgb 'gray40'");
  }
  if (any_zero)
    fig.preamble.push_back("set label 'on this line: exactly the reference value' at graph 0.01, first " +
                           num(zero_at * 100) + " offset 0,-0.8 font ',9' tc rgb 'gray40'");
  add_axis_points(fig, pts, q, zero_at);
  add_pareto_front(fig, ce, x1);
  if (std::isfinite(tol))
    add_level(fig, "tolerance " + num(tol * 100, "%g") + "%", "lines lw 2 dashtype 2 lc rgb '#2ca02c'", tol, x0, x1);
  if (std::isfinite(spread) && spread > 0)
    add_level(fig, "seed-to-seed spread " + num(spread * 100, "%.2g") + "%", "lines lw 2 dashtype 4 lc rgb '#1f77b4'",
              spread, x0, x1);
  if (std::isfinite(floor) && floor > 0)
    add_level(fig, "numerical noise floor " + num(floor * 100, "%.2g") + "%", "lines lw 2 dashtype 3 lc rgb '#9467bd'",
              floor, x0, x1);
  return fig;
}

}  // namespace

Status write_plots(const std::vector<StudyRow>& rows, const Tolerances& tol, const Values& spread, const Values& floor,
                   const fs::path& dir) {
  double ref_cost = kNaN;
  for (const StudyRow& r : rows)
    if (r.axis == "reference") ref_cost = r.core_s;
  for (int q = 0; q < kQuantities; ++q) {
    std::vector<const StudyRow*> pts;
    for (const StudyRow& r : rows)
      if (is_numerical_axis(r.axis) && r.m.ok && std::isfinite(r.core_s) && std::isfinite(r.dev[q])) pts.push_back(&r);
    const plot::Figure fig = error_vs_cost(pts, q, ref_cost, tol.tol[q], spread[q], floor[q]);
    const Status st = plot::render(fig, dir / (std::string("error_vs_cost_") + kQuantityKeys[q]));
    if (!st.ok()) return st;
  }
  return Status::Ok();
}

}  // namespace granlab::cli
