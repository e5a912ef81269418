#include "client/plot_job.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "dem/math_constants.h"

namespace granlab::plot {
namespace {

using nlohmann::json;

int n_cycles(const JobRows& rows) {
  int n = 0;
  for (const auto& s : rows.states) n = std::max(n, s.value("cycle", 0));
  return n;
}

// Legend entries for the first and the last cycle only: the colour grade
// tells the ones between.
std::string cycle_title(int c, int n) {
  if (c == 1 || c == n) return "cycle " + std::to_string(c);
  return "";
}

std::string line_style(const std::string& base, int c, int n) {
  return base + " lc rgb '" + cycle_colour(c, n) + "'";
}

// A cycle's states in order, starting with the previous cycle's last state.
std::vector<const json*> cycle_states(const JobRows& rows, int c) {
  std::vector<const json*> out;
  const json* carried = nullptr;
  for (const auto& s : rows.states) {
    const int sc = s.value("cycle", 0);
    if (sc == c - 1) carried = &s;
    if (sc == c) {
      if (carried && out.empty()) out.push_back(carried);
      out.push_back(&s);
    }
  }
  return out;
}

const json* state_at(const JobRows& rows, long long index) {
  for (const auto& s : rows.states)
    if (s.value("index", -1LL) == index) return &s;
  return nullptr;
}

std::string state_label(const json& s) {
  const long long idx = s.value("index", 0LL);
  if (idx == 0) return "deposit (state 0)";
  char b[96];
  std::snprintf(b, sizeof b, "state %lld, cycle %d %s, eps %.3g", idx, s.value("cycle", 0),
                s.value("phase", std::string("?")).c_str(), num(s, "eps_yy"));
  return b;
}

// Probabilities per bin of a state's contact-angle counts.
std::vector<double> angle_probs(const json& s) {
  std::vector<double> p;
  auto it = s.find("angle_counts");
  if (it == s.end() || !it->is_array()) return p;
  double total = 0;
  for (const auto& v : *it) {
    p.push_back(v.is_number() ? v.get<double>() : 0.0);
    total += p.back();
  }
  if (total > 0)
    for (double& v : p) v /= total;
  return p;
}

Figure titled(std::string title, std::string xlabel, std::string ylabel) {
  Figure f;
  f.title = std::move(title);
  f.xlabel = std::move(xlabel);
  f.ylabel = std::move(ylabel);
  return f;
}

Status need_states(const JobRows& rows) {
  if (rows.states.empty()) return Status::FailedPrecondition("the job has no stored states yet");
  return Status::Ok();
}

}  // namespace

std::string cycle_colour(int k, int n) {
  const double t = n > 1 ? double(k - 1) / double(n - 1) : 0.0;
  // Through a light middle would vanish on white: blue -> purple -> red.
  const int r = static_cast<int>(std::lround(0x21 + t * (0xc0 - 0x21)));
  const int g = static_cast<int>(std::lround(0x66 + t * (0x1a - 0x66)));
  const int b = static_cast<int>(std::lround(0xac + t * (0x2b - 0xac)));
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", r, g, b);
  return buf;
}

// One line per cycle through the cycle's states, point(state) -> {x, y}.
template <class Point>
Result<Figure> per_cycle_figure(const JobRows& rows, const char* title, const char* xlabel, const char* ylabel,
                                const char* key, Point point) {
  if (Status st = need_states(rows); !st.ok()) return st;
  Figure f = titled(title, xlabel, ylabel);
  const int n = n_cycles(rows);
  for (int c = 1; c <= n; ++c) {
    Series s{cycle_title(c, n), line_style("linespoints pt 7 ps 0.4 lw 1.5", c, n), "1:2", {}};
    for (const json* st : cycle_states(rows, c)) s.rows.push_back(point(*st));
    f.series.push_back(std::move(s));
  }
  f.preamble = {key};
  return f;
}

Result<Figure> loops_figure(const JobRows& rows) {
  return per_cycle_figure(rows, "Hysteresis loops", "{/Symbol e}_{yy}", "{/Symbol s}_{yy} [MPa]",
                          "set key inside left top", [](const json& st) -> std::vector<double> {
                            return {num(st, "eps_yy"), num(st, "sigma_yy_mpa")};
                          });
}

Result<Figure> bulk_figure(const JobRows& rows) {
  if (rows.cycles.empty()) return Status::FailedPrecondition("the job has no finished cycle yet (K comes per cycle)");
  Figure f = titled("Bulk modulus along the loading branch", "{/Symbol s}_{yy} [MPa]", "K [MPa]");
  const int n = rows.cycles.back().value("cycle", 1);
  for (const auto& cyc : rows.cycles) {
    const int c = cyc.value("cycle", 1);
    Series s{cycle_title(c, n), line_style("linespoints pt 7 ps 0.5 lw 1.2", c, n), "1:2", {}};
    if (auto it = cyc.find("k_curve_mpa"); it != cyc.end() && it->is_array())
      for (const auto& p : *it)
        if (p.is_array() && p.size() == 2 && p[0].is_number() && p[1].is_number())
          s.rows.push_back({p[0].get<double>(), p[1].get<double>()});
    f.series.push_back(std::move(s));
  }
  // The limit cycle's fit, drawn from its reported parameters.
  if (const json* lc = summary_cycle(rows)) {
    const double k0 = num(*lc, "k0_mpa"), a = num(*lc, "a_mpa"), alpha = num(*lc, "alpha"),
                 s0 = num(*lc, "sigma0_mpa");
    double smax = 0;
    if (auto it = lc->find("k_curve_mpa"); it != lc->end() && it->is_array())
      for (const auto& p : *it)
        if (p.is_array() && p.size() == 2 && p[0].is_number()) smax = std::max(smax, p[0].get<double>());
    if (std::isfinite(k0) && std::isfinite(a) && std::isfinite(alpha) && s0 > 0 && smax > s0) {
      char t[128];
      std::snprintf(t, sizeof t, "fit, cycle %d: K_0 + a ({/Symbol s}/{/Symbol s}_0 - 1)^{%.3g}", lc->value("cycle", 0),
                    alpha);
      Series fit{t, "lines lw 2.5 dt 2 lc rgb 'black'", "1:2", {}};
      for (int k = 0; k <= 100; ++k) {
        const double s = s0 + (smax - s0) * k / 100.0;
        fit.rows.push_back({s, k0 + a * std::pow(s / s0 - 1.0, alpha)});
      }
      f.series.push_back(std::move(fit));
    }
  }
  f.preamble = {"set key inside right bottom"};
  return f;
}

Result<Figure> mohr_figure(const JobRows& rows) {
  if (rows.cycles.empty()) return Status::FailedPrecondition("the job has no finished cycle yet (Mohr fits come per cycle)");
  const int first = rows.cycles.front().value("cycle", 1), last = rows.cycles.back().value("cycle", 1);
  std::set<int> pick = {first, (first + last) / 2, last};
  const int n = last;
  Figure f =
      titled("Mohr circles of loading states and Mohr-Coulomb envelopes", "{/Symbol s} [MPa]", "{/Symbol t} [MPa]");
  double smax = 0;
  for (int c : pick) {
    // The carried state (the previous cycle's last) is this cycle's first
    // loading state, as in the worker's fit.
    const auto all = cycle_states(rows, c);
    std::vector<const json*> load;
    for (const json* s : all)
      if (s == all.front() || s->value("phase", std::string()) == "load") load.push_back(s);
    double peak = 0;
    for (const json* s : load) peak = std::max(peak, num(*s, "sigma_yy_mpa"));
    Series circles{"cycle " + std::to_string(c), line_style("lines lw 1", c, n), "1:2", {}};
    std::vector<const json*> stressed;
    for (const json* s : load)
      if (num(*s, "sigma_yy_mpa") > 1e-6 * peak) stressed.push_back(s);  // the fits skip unstressed states too
    // Sixty nested circles are a smear: draw at most kMaxCircles, evenly
    // spaced, always including the largest (the fit uses them all).
    constexpr std::size_t kMaxCircles = 12;
    std::vector<const json*> drawn;
    for (std::size_t k = 0; k < kMaxCircles && !stressed.empty(); ++k) {
      const std::size_t i = stressed.size() <= kMaxCircles
                                ? k
                                : stressed.size() - 1 - k * (stressed.size() - 1) / (kMaxCircles - 1);
      if (i >= stressed.size()) break;
      if (drawn.empty() || drawn.back() != stressed[i]) drawn.push_back(stressed[i]);
    }
    for (const json* s : drawn) {
      const double syy = num(*s, "sigma_yy_mpa"), sxx = num(*s, "sigma_xx_mpa");
      const double C = 0.5 * (syy + sxx), R = 0.5 * std::fabs(syy - sxx);
      for (int k = 0; k <= 60; ++k) {
        const double a = kPi * k / 60.0;
        circles.rows.push_back({C + R * std::cos(a), R * std::sin(a)});
      }
      circles.rows.push_back({NAN, NAN});  // a gap between circles
      smax = std::max(smax, C + R);
    }
    f.series.push_back(std::move(circles));
  }
  for (int c : pick) {
    const json* cyc = nullptr;
    for (const auto& r : rows.cycles)
      if (r.value("cycle", 0) == c) cyc = &r;
    if (!cyc) continue;
    const double mu = num(*cyc, "mu_m"), coh = num(*cyc, "cohesion_mpa");
    if (!std::isfinite(mu) || !std::isfinite(coh)) continue;
    char t[96];
    std::snprintf(t, sizeof t, "envelope %d: {/Symbol m}_M %.3g, c %.3g MPa", c, mu, coh);
    Series env{t, line_style("lines lw 2 dt 2", c, n), "1:2", {}};
    // docs/physics.md, Fits: the fit R = c cos phi_M + C sin phi_M is the line
    // tau = c + mu_M sigma tangent to the circles.
    env.rows.push_back({0.0, coh});
    env.rows.push_back({smax, coh + mu * smax});
    f.series.push_back(std::move(env));
  }
  // Equal scales keep circles round; the picture is then about three times
  // wider than high.
  f.preamble = {"set size ratio -1", "set key outside bottom center maxrows 3 width -2", "set yrange [0:*]",
                "set xrange [0:*]"};
  f.height = 520;
  return f;
}

std::vector<long long> default_angle_states(const JobRows& rows) {
  std::vector<long long> out;
  if (rows.states.empty()) return out;
  out.push_back(rows.states.front().value("index", 0LL));
  const int n = n_cycles(rows);
  for (int c : {1, n}) {
    long long best = -1;
    for (const auto& s : rows.states)
      if (s.value("cycle", 0) == c && s.value("phase", std::string()) == "load") best = s.value("index", 0LL);
    if (best >= 0 && std::find(out.begin(), out.end(), best) == out.end()) out.push_back(best);
  }
  return out;
}

namespace {

Result<std::vector<const json*>> pick_states(const JobRows& rows, const std::vector<long long>& states) {
  if (Status st = need_states(rows); !st.ok()) return st;
  std::vector<long long> idx = states.empty() ? default_angle_states(rows) : states;
  std::vector<const json*> out;
  for (long long i : idx) {
    const json* s = state_at(rows, i);
    if (!s) return Status::InvalidArgument("--states: the job has no state " + std::to_string(i));
    out.push_back(s);
  }
  return out;
}

}  // namespace

Result<Figure> angle_histogram_figure(const JobRows& rows, const std::vector<long long>& states) {
  auto picked = pick_states(rows, states);
  if (!picked.ok()) return picked.status();
  Figure f = titled("Contact-angle distribution", "{/Symbol f} (normal from vertical) [deg]", "P({/Symbol f}) [1/deg]");
  const int n = static_cast<int>(picked->size());
  for (int k = 0; k < n; ++k) {
    const json& s = *(*picked)[k];
    const auto p = angle_probs(s);
    if (p.empty()) continue;
    const double w = 180.0 / p.size();
    Series ser{state_label(s) + ", S = " + [&] {
                 char b[16];
                 std::snprintf(b, sizeof b, "%.3f", num(s, "entropy"));
                 return std::string(b);
               }(),
               line_style("histeps lw 2", k + 1, n), "1:2", {}};
    for (std::size_t b = 0; b < p.size(); ++b) ser.rows.push_back({-90.0 + (b + 0.5) * w, p[b] / w});
    f.series.push_back(std::move(ser));
  }
  f.preamble = {"set xrange [-90:90]", "set xtics 30", "set yrange [0:*]", "set key outside bottom center"};
  f.height = 700;
  return f;
}

Result<Figure> angle_rose_figure(const JobRows& rows, const std::vector<long long>& states) {
  auto picked = pick_states(rows, states);
  if (!picked.ok()) return picked.status();
  Figure f = titled("Contact-normal rose (y = loading axis)", "x", "y");
  const int n = static_cast<int>(picked->size());
  double rmax = 0;
  for (int k = 0; k < n; ++k) {
    const json& s = *(*picked)[k];
    const auto p = angle_probs(s);
    if (p.empty()) continue;
    const std::size_t nb = p.size();
    const double w = kPi / nb;
    const std::string colour = "rgb '" + cycle_colour(k + 1, n) + "'";
    Series ser{state_label(s), "filledcurves closed fc " + colour + " fs transparent solid 0.2 border lc " + colour,
               "1:2", {}};
    // A normal at angle phi from the vertical and its opposite are one
    // contact: the rose has both lobes. Going once round, sector q covers
    // psi in [-90 + q w, -90 + (q+1) w) degrees from +y, clockwise.
    for (std::size_t q = 0; q < 2 * nb; ++q) {
      const double r = p[q % nb] / (w * 180.0 / kPi);
      rmax = std::max(rmax, r);
      for (double psi : {-0.5 * kPi + q * w, -0.5 * kPi + (q + 1) * w})
        ser.rows.push_back({r * std::sin(psi), r * std::cos(psi)});
    }
    ser.rows.push_back(ser.rows.front());
    f.series.push_back(std::move(ser));
  }
  const double lim = rmax > 0 ? rmax * 1.1 : 1.0;
  char range[96];
  std::snprintf(range, sizeof range, "set xrange [%.6g:%.6g]; set yrange [%.6g:%.6g]", -lim, lim, -lim, lim);
  f.preamble = {"set size ratio -1", range, "set key outside bottom center", "set format x ''", "set format y ''",
                "set xzeroaxis; set yzeroaxis"};
  f.xlabel = "P({/Symbol f}) [1/deg] along each direction";
  f.ylabel = "";
  return f;
}

Result<Figure> entropy_figure(const JobRows& rows) {
  return per_cycle_figure(rows, "Contact-angle entropy", "stress-state index", "S = -{/Symbol S} P_k ln P_k",
                          "set key inside right bottom", [](const json& st) -> std::vector<double> {
                            // A state without contacts has no angle distribution: a gap, not S = 0.
                            const bool none = st.value("contacts", 1LL) == 0;
                            return {num(st, "index"), none ? NAN : num(st, "entropy")};
                          });
}

Result<Figure> anisotropy_figure(const JobRows& rows) {
  if (Status st = need_states(rows); !st.ok()) return st;
  bool any = false;
  for (const json& st : rows.states) any |= st.contains("a_n");
  if (!any)
    return Status::FailedPrecondition(
        "the job's state rows carry no anisotropies (a_c, a_n, ...): they were computed by a worker older than them");
  Figure f = titled("Fabric and force anisotropies", "stress-state index", "anisotropy, q/p");
  struct Line {
    const char* key;
    const char* title;
    const char* style;
  };
  const Line lines[] = {
      {"a_c", "a_c (contact normals)", "lines lw 2 lc rgb '#1b9e77'"},
      {"a_n", "a_n (normal forces)", "lines lw 2 lc rgb '#d95f02'"},
      {"a_t", "a_t (tangential forces)", "lines lw 2 lc rgb '#7570b3'"},
      {"a_l", "a_l (branch lengths)", "lines lw 1 lc rgb '#999999'"},
      {"q_over_p_lw", "q/p measured (Love-Weber)", "lines lw 2 lc rgb 'black'"},
      {"q_over_p_sff", "q/p from {/Symbol S} a_k cos 2({/Symbol q}_k - 90{/Symbol \260})/2", "lines lw 2 dt 2 lc rgb '#e7298a'"},
  };
  for (const Line& l : lines) {
    Series s{l.title, l.style, "1:2", {}};
    for (const json& st : rows.states) s.rows.push_back({num(st, "index"), num(st, l.key)});
    f.series.push_back(std::move(s));
  }
  f.preamble = {"set key outside bottom center maxrows 3", "set xzeroaxis"};
  f.height = 700;
  return f;
}

}  // namespace granlab::plot
