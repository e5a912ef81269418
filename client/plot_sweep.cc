#include "client/plot_sweep.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <tuple>

#include "dem/math_constants.h"
#include "dem/sliding_theory.h"

namespace granlab::plot {
namespace {

std::string g(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

using nlohmann::json;

double quantity(const SweepJob& j, SweepQuantity q) {
  switch (q) {
    case SweepQuantity::kMuM: return j.mu_m;
    case SweepQuantity::kBulk: return j.k_final_mpa;
    case SweepQuantity::kCoordination: return j.coordination;
    case SweepQuantity::kPorosity: return j.porosity;
    case SweepQuantity::kAC: return j.a_c;
    case SweepQuantity::kAN: return j.a_n;
    case SweepQuantity::kAT: return j.a_t;
    case SweepQuantity::kSff: return j.q_over_p_sff;
  }
  return NAN;
}

// Sum of squared misfits at phi; NaN if phi is outside some job's domain.
double misfit(const std::vector<const SweepJob*>& jobs, double phi) {
  double s = 0;
  for (const SweepJob* j : jobs) {
    auto t = sliding_theory(j->mu, j->angle_probs, phi);
    if (!t.ok()) return NAN;
    s += (*t - j->mu_m) * (*t - j->mu_m);
  }
  return s;
}

}  // namespace

Result<SweepJob> sweep_job(const json& scene, const JobRows& rows) {
  SweepJob j;
  for (auto [key, out] : {std::pair{"mu", &j.mu}, std::pair{"polydispersity", &j.delta},
                          std::pair{"angularity", &j.beta}}) {
    auto it = scene.find(key);
    if (it == scene.end() || !it->is_number()) return Status::InvalidArgument(std::string("scene: key '") + key + "' is missing");
    *out = it->get<double>();
  }
  j.rotation = scene.value("rotation", false);
  j.seed = scene.value("seed", 0LL);
  const json* c = summary_cycle(rows);
  if (!c) return Status::FailedPrecondition("no finished cycle");
  j.mu_m = num(*c, "mu_m");
  j.k_final_mpa = num(*c, "k_final_mpa");
  j.coordination = num(*c, "coordination");
  j.porosity = num(*c, "porosity");
  j.a_c = num(*c, "a_c");
  j.a_n = num(*c, "a_n");
  j.a_t = num(*c, "a_t");
  j.q_over_p_sff = num(*c, "q_over_p_sff");
  double total = 0;
  if (auto it = c->find("angle_counts"); it != c->end() && it->is_array())
    for (const auto& v : *it) {
      j.angle_probs.push_back(v.is_number() ? v.get<double>() : 0.0);
      total += j.angle_probs.back();
    }
  if (total > 0) for (double& p : j.angle_probs) p /= total;
  else j.angle_probs.clear();
  return j;
}

double fit_phi_min(const std::vector<SweepJob>& all) {
  std::vector<const SweepJob*> jobs;
  for (const auto& j : all)
    if (std::isfinite(j.mu_m) && !j.angle_probs.empty()) jobs.push_back(&j);
  if (jobs.empty()) return NAN;
  // The valid domain is common to all jobs: above every pole, below every upper limit.
  double lo = -1e300, hi = 1e300;
  for (const SweepJob* j : jobs) {
    auto l = sliding_theory_limits(j->mu);
    if (!l.ok()) return NAN;
    lo = std::max(lo, l->phi_singular);
    hi = std::min(hi, l->upper);
  }
  if (!(hi > lo)) return NAN;
  // The misfit need not be unimodal across jobs: a scan, then golden section
  // around the best grid point.
  const int n = 400;
  double best = NAN, best_phi = NAN;
  for (int k = 1; k <= n; ++k) {
    const double phi = lo + (hi - lo) * k / n;
    const double m = misfit(jobs, phi);
    if (std::isfinite(m) && !(m >= best)) {
      best = m;
      best_phi = phi;
    }
  }
  if (!std::isfinite(best_phi)) return NAN;
  double a = std::max(lo + 1e-12, best_phi - (hi - lo) / n), b = std::min(hi, best_phi + (hi - lo) / n);
  const double r = (std::sqrt(5.0) - 1) / 2;
  for (int it = 0; it < 60; ++it) {
    const double c = b - r * (b - a), d = a + r * (b - a);
    const double fc = misfit(jobs, c), fd = misfit(jobs, d);
    if (!std::isfinite(fc) || (std::isfinite(fd) && fd < fc)) a = c;
    else b = d;
  }
  const double phi = 0.5 * (a + b);
  return std::isfinite(misfit(jobs, phi)) && misfit(jobs, phi) <= best ? phi : best_phi;
}

namespace {

// A group's jobs by their x value.
using ByX = std::map<double, std::vector<const SweepJob*>>;

// Mean ± std over the seeds at each x.
Series mean_series(const ByX& at, SweepQuantity y, std::string name, const std::string& colour, int point = 7,
                   const char* dash = "") {
  Series s{std::move(name),
           "yerrorlines pt " + std::to_string(point) + " ps 0.8 lw 1.5 " + dash + "lc rgb '" + colour + "'", "1:2:3", {}};
  for (const auto& [x, js] : at) {
    double sum = 0, sum2 = 0;
    int n = 0;
    for (const SweepJob* j : js) {
      const double v = quantity(*j, y);
      if (!std::isfinite(v)) continue;
      sum += v;
      sum2 += v * v;
      ++n;
    }
    if (n == 0) continue;
    const double mean = sum / n;
    const double sd = n > 1 ? std::sqrt(std::max(0.0, (sum2 - n * mean * mean) / (n - 1))) : 0.0;
    s.rows.push_back({x, mean, sd});
  }
  return s;
}

// Eq. 9 of the sliding-plane theory at the group's fitted phi_min; false
// when phi_min does not fit.
bool theory_series(const std::vector<const SweepJob*>& members, const ByX& at, const std::string& colour,
                   Series& out) {
  std::vector<SweepJob> copy;
  for (const SweepJob* j : members) copy.push_back(*j);
  const double phi = fit_phi_min(copy);
  if (!std::isfinite(phi)) return false;
  char t[96];
  std::snprintf(t, sizeof t, "Eq. 9, {/Symbol f}_{min} = %.1f° (fitted)", phi * 180.0 / kPi);
  out = Series{t, "lines lw 2 dt 2 lc rgb '" + colour + "'", "1:2", {}};
  for (const auto& [x, js] : at) {
    double sum = 0;
    int n = 0;
    for (const SweepJob* j : js) {
      if (j->angle_probs.empty()) continue;
      if (auto v = sliding_theory(j->mu, j->angle_probs, phi); v.ok()) {
        sum += *v;
        ++n;
      }
    }
    if (n) out.rows.push_back({x, sum / n});
  }
  return true;
}

// A series' name: the parameters that vary across the sweep, other than the
// x axis (only those tell the series apart).
class SeriesNamer {
 public:
  SeriesNamer(const std::vector<SweepJob>& jobs, const SweepPlot& p) : p_(p) {
    for (const auto& j : jobs) {
      mus_.insert(j.mu);
      deltas_.insert(j.delta);
      betas_.insert(j.beta);
      rots_.insert(j.rotation);
    }
  }
  std::string operator()(const SweepJob& j) const {
    const bool by_mu = p_.x == SweepAxis::kMu;
    std::vector<std::string> parts;
    auto other = [&] {
      if (by_mu && deltas_.size() > 1) parts.push_back("{/Symbol d} = " + g(j.delta));
      if (!by_mu && mus_.size() > 1) parts.push_back("{/Symbol m} = " + g(j.mu));
    };
    auto beta = [&] {
      if (betas_.size() > 1 || p_.angularity_first) parts.push_back("{/Symbol b} = " + g(j.beta));
    };
    if (p_.angularity_first) {
      beta();
      other();
    } else {
      other();
      beta();
    }
    if (rots_.size() > 1) parts.push_back(j.rotation ? "rotating" : "not rotating");
    std::string s;
    for (const auto& q : parts) s += (s.empty() ? "" : ", ") + q;
    return s.empty() ? std::string("simulation") : s;
  }

 private:
  const SweepPlot& p_;
  std::set<double> mus_, deltas_, betas_;
  std::set<bool> rots_;
};

}  // namespace

Result<Figure> sweep_figure(const std::vector<SweepJob>& jobs, const SweepPlot& p) {
  if (jobs.empty()) return Status::FailedPrecondition("the sweep has no finished job with a cycle yet");
  const bool by_mu = p.x == SweepAxis::kMu;
  using Key = std::tuple<double, double, double, bool>;  // (other axis or beta first, ...)
  auto key_of = [&](const SweepJob& j) {
    const double other = by_mu ? j.delta : j.mu;
    return p.angularity_first ? Key{j.beta, other, 0, j.rotation} : Key{other, j.beta, 0, j.rotation};
  };
  const SeriesNamer name_of(jobs, p);
  std::map<Key, std::vector<const SweepJob*>> groups;
  for (const auto& j : jobs) groups[key_of(j)].push_back(&j);

  Figure f;
  static const char* kNames[] = {"{/Symbol m}_M", "K_{final} [MPa]", "Z", "porosity", "a_c", "a_n", "a_t",
                                 "½{/Symbol S} a_k cos 2({/Symbol q}_k - 90°)"};
  static const char* kShort[] = {"{/Symbol m}_M", "K_{final}", "Z", "porosity"};
  if (p.anisotropies) {
    bool any = false;
    for (const auto& j : jobs) any = any || std::isfinite(j.a_c);
    if (!any)
      return Status::FailedPrecondition("the sweep's cycle rows have no anisotropies (a_c, a_n, a_t): they were "
                                        "stored by older workers");
  }
  const int qi = static_cast<int>(p.y);
  f.title = p.anisotropies ? std::string("fabric and force anisotropies at the final loading state") +
                                 (by_mu ? " against {/Symbol m}" : " against {/Symbol d}") + ", mean ± std over seeds"
                           : std::string(kShort[qi]) + (by_mu ? " against {/Symbol m}" : " against {/Symbol d}") +
                                 ", mean ± std over seeds";
  f.xlabel = by_mu ? "{/Symbol m}" : "{/Symbol d}";
  f.ylabel = p.anisotropies ? "anisotropy" : kNames[qi];
  int k = 0;
  const int ng = static_cast<int>(groups.size());
  static const char* kColours[] = {"#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"};
  for (const auto& [key, members] : groups) {
    const std::string colour = ng == 1 ? "#2166ac" : kColours[k % 8];
    ByX at;
    for (const SweepJob* j : members) at[by_mu ? j->mu : j->delta].push_back(j);
    if (p.anisotropies) {
      // One colour per group; the quantity by point type (a_c, a_n, a_t) and
      // the estimate of q/p dashed.
      const std::pair<SweepQuantity, int> qs[] = {
          {SweepQuantity::kAC, 7}, {SweepQuantity::kAN, 5}, {SweepQuantity::kAT, 9}, {SweepQuantity::kSff, 1}};
      for (auto [q, pt] : qs)
        f.series.push_back(mean_series(at, q, kNames[static_cast<int>(q)] + std::string(", ") + name_of(*members.front()),
                                       colour, pt, q == SweepQuantity::kSff ? "dt 2 " : ""));
      ++k;
      continue;
    }
    f.series.push_back(mean_series(at, p.y, name_of(*members.front()), colour));
    if (p.theory && by_mu && p.y == SweepQuantity::kMuM) {
      Series th;
      if (theory_series(members, at, colour, th)) f.series.push_back(std::move(th));
    }
    ++k;
  }
  f.preamble = {"set key outside bottom center maxrows 4", "set offsets graph 0.05, graph 0.05, 0, 0"};
  return f;
}

}  // namespace granlab::plot
