// granlab-bench: throughput of the DEM core on jammed reference packings
// (docs/benchmarks.md). One line per case:
//   case=<name> grains=<N> contacts_per_grain=<Z> steps=<S> particle_steps_per_s=<x> ...
// Each case starts from the same jammed layout (per size) and is timed
// `--repeats` times from a fresh system; the median is printed. Effects are
// added one at a time to a bare scene so each effect's cost can be read off.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <vector>

#include "dem/fabric.h"
#include "dem/measure.h"
#include "dem/snapshot.h"
#include "dem/snapshot_json.h"
#include "jammed.h"

namespace {

using namespace granlab;

struct Case {
  std::string name;
  std::function<void(Scene&)> modify;
  bool clumps = false;
};

std::vector<Case> all_cases() {
  return {
      {"bare", [](Scene& s) { s.rotation = false; s.mu = 0.0; }},
      {"nonrot", [](Scene& s) { s.rotation = false; }},
      {"rot", [](Scene& s) { s.rotation = true; }},
      {"nonrot+restitution", [](Scene& s) { s.rotation = false; s.damping = Damping::kRestitution; }},
      {"nonrot+cundall", [](Scene& s) { s.rotation = false; s.damping = Damping::kCundall; }},
      {"nonrot+viscous", [](Scene& s) { s.rotation = false; s.damping = Damping::kViscous; }},
      {"rot+cundall", [](Scene& s) { s.rotation = true; s.damping = Damping::kCundall; }},
      {"clumps_b0.5", [](Scene& s) { s.angularity = 0.5; }, true},
  };
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void write_layout(const std::string& path, const Layout& l, const System& sys) {
  std::ofstream o(path);
  const Scene& s = sys.scene();
  o.precision(17);
  o << "# granlab jammed layout: x y r group (0 sample, 1 bottom piston, 2 top piston), SI units\n";
  o << "# width " << l.width << " dt " << sys.dt() << " kn " << s.kn << " ks " << s.ks << " mu " << s.mu << " rho "
    << s.rho << " rotation " << (s.rotating() ? 1 : 0) << " skin_rmax " << s.skin_rmax << "\n";
  for (const GrainSpec& g : l.grains) o << g.x << " " << g.y << " " << g.r << " " << g.group << "\n";
}

struct Options {
  std::string size = "both";
  std::int64_t steps_large = 2000, steps_small = 20000;
  int repeats = 5;
  double target = 0.015;
  std::vector<std::string> only;
  std::string export_layout;
  std::int64_t seed = 1;
  double skin_rmax = Scene{}.skin_rmax;
  std::string kernel = force_kernel_name(best_force_kernel());
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("--size", o.size, "large (W=100,H=200 Rmax, ~10,900 grains), small (W=30,H=60, ~1,000) or both")
      ->check(CLI::IsMember({"large", "small", "both"}));
  app.add_option("--steps-large", o.steps_large, "timed steps per repeat, large size");
  app.add_option("--steps-small", o.steps_small, "timed steps per repeat, small size");
  app.add_option("--repeats", o.repeats, "timed repeats per case (median printed)")->check(CLI::PositiveNumber);
  app.add_option("--overlap", o.target, "mean overlap xi/(R_i+R_j) of the jammed packing");
  std::vector<std::string> names;
  for (const Case& c : all_cases()) names.push_back(c.name);
  app.add_option("--case", o.only, "run only these cases (default: all)")->check(CLI::IsMember(names));
  app.add_option("--export-layout", o.export_layout,
                 "write the jammed layout of the first case run to this file (for the LAMMPS comparison)");
  app.add_option("--seed", o.seed, "deposition seed");
  app.add_option("--skin-rmax", o.skin_rmax, "Verlet skin / Rmax of the timed runs (the scene default unless set)")
      ->check(CLI::Range(0.0, 2.0));
  app.add_option("--kernel", o.kernel, "force kernel of the timed runs (default: the best this CPU runs)")
      ->check(CLI::IsMember({"scalar", "avx2", "avx512"}));
}

// The timed repeats of one case: particle-steps/s of each, and the last one's
// profile, contacts and piston forces at its start and end.
struct Timing {
  std::vector<double> rate;
  Profile prof;
  std::int64_t c0 = 0, c1 = 0;
  double f0[2] = {0, 0}, f1[2] = {0, 0};
  std::size_t grains = 0;
  double dt = 0;
  // One state's measurement (measure(), median of kMeasureRepeats) and, of
  // it, the part the fabric and force anisotropies add: their contact loop
  // (the contact law evaluated again and FabricAccumulator::add) and finish.
  double measure_ms = 0, fabric_ms = 0;
  // One snapshot (take_snapshot and its JSON text, median) in format 2, and
  // its size beside format 1's (the picture-only rounding) of the same state.
  double snapshot_ms = 0, snapshot_kb = 0, snapshot_v1_kb = 0;
};

constexpr int kMeasureRepeats = 21;

void time_measure(const System& sys, Timing& t) {
  auto median_ms = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return 1e3 * v[v.size() / 2];
  };
  std::vector<double> all, fab, snap;
  for (int r = 0; r < kMeasureRepeats; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    auto m = measure(sys, MeasureParams{});
    all.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (!m.ok()) return;
    t0 = std::chrono::steady_clock::now();
    SnapshotRecord rec = take_snapshot(sys, *m, 1, 0, true, "final_load");
    const std::string text = to_json(rec).dump();
    snap.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    t.snapshot_kb = static_cast<double>(text.size()) / 1024.0;
    rec.format = 1;
    t.snapshot_v1_kb = static_cast<double>(to_json(rec).dump().size()) / 1024.0;
    const State& s = sys.state();
    t0 = std::chrono::steady_clock::now();
    FabricAccumulator acc(36, sys.scene().mu);
    for (std::size_t k = 0; k < s.pairs.size(); ++k) {
      const Pair& pr = s.pairs[k];
      if (static_cast<std::size_t>(pr.i) >= s.n_sample || static_cast<std::size_t>(pr.j) >= s.n_sample) continue;
      const ContactForce c = contact_at(sys, k);
      if (c.touching && c.xi > 0) acc.add(c.nx, c.ny, c.fn, -c.f, pr.sumr - c.xi);
    }
    volatile double sink = acc.finish().sff_q_over_p;
    (void)sink;
    fab.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  t.measure_ms = median_ms(all);
  t.fabric_ms = median_ms(fab);
  t.snapshot_ms = median_ms(snap);
}

// A warm-up run (caches, page faults, CPU frequency; it writes export_layout
// once, then clears it), then `repeats` timed runs from a fresh system.
Result<Timing> time_case(const Scene& sc, const Layout& layout, ForceKernel fk, std::int64_t steps, int repeats,
                         std::string& export_layout) {
  auto make = [&]() -> Result<System> {
    auto r = System::from_layout(sc, layout);
    if (r.ok()) {
      if (Status st = r->set_force_kernel(fk); !st.ok()) return st;
    }
    return r;
  };
  {
    auto w = make();
    if (!w.ok()) return w.status();
    (void)w->run(std::min<std::int64_t>(steps, 500));
    if (!export_layout.empty()) {
      write_layout(export_layout, layout, *make());
      export_layout.clear();
    }
  }
  Timing t;
  for (int r = 0; r < repeats; ++r) {
    auto sys = make();
    t.c0 = sys->contacts();
    t.f0[0] = sys->piston_force(0);
    t.f0[1] = sys->piston_force(1);
    const auto t0 = std::chrono::steady_clock::now();
    if (Status st = sys->run(steps); !st.ok()) return st;
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    t.grains = sc.clumps() ? sys->state().b.size() : sys->state().p.size();
    t.rate.push_back(static_cast<double>(t.grains) * static_cast<double>(steps) / sec);
    t.prof = sys->profile();
    t.c1 = sys->contacts();
    t.f1[0] = sys->piston_force(0);
    t.f1[1] = sys->piston_force(1);
    t.dt = sys->dt();
    if (r == repeats - 1) time_measure(*sys, t);
  }
  return t;
}

void print_case(const std::string& name, const std::string& sname, const Timing& t, std::int64_t steps, int repeats,
                double med, const std::string& kernel) {
  const Profile& prof = t.prof;
  const double tot = prof.forces_s + prof.integrate_s + prof.neighbour_s + prof.guards_s;
  std::printf(
      "case=%s size=%s grains=%zu contacts_per_grain=%.3f steps=%lld particle_steps_per_s=%.4g "
      "min=%.4g max=%.4g repeats=%d dt=%.6g rebuilds=%lld forces=%.0f%% integrate=%.0f%% neighbour=%.0f%% "
      "guards=%.0f%% contacts_start=%lld contacts_end=%lld fy_bottom_start=%.9g fy_bottom_end=%.9g "
      "fy_top_start=%.9g fy_top_end=%.9g kernel=%s measure_ms=%.3g fabric_ms=%.3g "
      "snapshot_ms=%.3g snapshot_kb=%.0f snapshot_format1_kb=%.0f\n",
      name.c_str(), sname.c_str(), t.grains, 2.0 * static_cast<double>(t.c0) / static_cast<double>(t.grains),
      static_cast<long long>(steps), med, *std::min_element(t.rate.begin(), t.rate.end()),
      *std::max_element(t.rate.begin(), t.rate.end()), repeats, t.dt, static_cast<long long>(prof.rebuilds),
      100 * prof.forces_s / tot, 100 * prof.integrate_s / tot, 100 * prof.neighbour_s / tot, 100 * prof.guards_s / tot,
      static_cast<long long>(t.c0), static_cast<long long>(t.c1), t.f0[0], t.f1[0], t.f0[1], t.f1[1], kernel.c_str(),
      t.measure_ms, t.fabric_ms, t.snapshot_ms, t.snapshot_kb, t.snapshot_v1_kb);
  std::fflush(stdout);
}

// Each case's cost per particle-step relative to the case `ref` (if it ran).
void print_relative(const std::string& sname, std::map<std::string, double>& rates, const char* ref) {
  if (!rates.count(ref)) return;
  std::printf("# %s: cost per particle-step relative to %s (1.00 = same):", sname.c_str(), ref);
  for (const auto& [name, r] : rates) std::printf(" %s=%.2f", name.c_str(), rates[ref] / r);
  std::printf("\n");
}

// Every selected case at one size (width x height in Rmax); false on an error (said why).
// (o.export_layout is cleared once written.)
bool run_size(Options& o, const std::string& sname, double width, double height, ForceKernel fk) {
  Scene base;
  base.width_rmax = width;
  base.height_rmax = height;
  base.polydispersity = 0.5;
  base.mu = 0.3;
  base.damping = Damping::kNone;
  base.seed = o.seed;
  const std::int64_t steps = sname == "large" ? o.steps_large : o.steps_small;
  std::map<bool, bench::JamResult> jams;
  std::map<std::string, double> rates;
  for (const Case& c : all_cases()) {
    if (!o.only.empty() && std::find(o.only.begin(), o.only.end(), c.name) == o.only.end()) continue;
    if (!jams.count(c.clumps)) {
      Scene js = base;
      if (c.clumps) js.angularity = 0.5;
      auto j = bench::jam(js, o.target, [](const std::string& m) { std::cerr << m << "\n"; });
      if (!j.ok()) {
        std::cerr << "jamming failed: " << j.status().ToString() << "\n";
        return false;
      }
      std::fprintf(stderr, "# %s %s: jammed %zu grains in %.1f s (%lld steps), mean overlap %.4f, max %.4f\n",
                   sname.c_str(), c.clumps ? "clumps" : "disks", j->layout.grains.size(), j->seconds,
                   static_cast<long long>(j->steps), j->mean_overlap, j->max_overlap);
      jams[c.clumps] = std::move(j).value();
    }
    Scene sc = base;
    c.modify(sc);
    sc.skin_rmax = o.skin_rmax;
    auto t = time_case(sc, jams[c.clumps].layout, fk, steps, o.repeats, o.export_layout);
    if (!t.ok()) {
      std::cerr << c.name << ": " << t.status().ToString() << "\n";
      return false;
    }
    const double med = median(t->rate);
    rates[c.name] = med;
    print_case(c.name, sname, *t, steps, o.repeats, med, o.kernel);
  }
  print_relative(sname, rates, "bare");
  // The frictionless bare packing rearranges and rebuilds its list far more
  // often; against the frictional non-rotating case each effect stands alone.
  print_relative(sname, rates, "nonrot");
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"granlab-bench: particle-steps per second of the DEM core on jammed packings"};
  Options o;
  add_options(app, o);
  CLI11_PARSE(app, argc, argv);
  const ForceKernel fk = o.kernel == "avx512" ? ForceKernel::kAvx512
                         : o.kernel == "avx2" ? ForceKernel::kAvx2
                                              : ForceKernel::kScalar;
  if (o.size != "small" && !run_size(o, "large", 100.0, 200.0, fk)) return 1;
  if (o.size != "large" && !run_size(o, "small", 30.0, 60.0, fk)) return 1;
  return 0;
}
