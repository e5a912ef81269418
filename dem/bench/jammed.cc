#include "jammed.h"

#include <chrono>
#include <cmath>
#include <sstream>

namespace granlab::bench {

Result<JamResult> jam(const Scene& scene_in, double target, const std::function<void(const std::string&)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  Scene sc = scene_in;
  sc.damping = Damping::kCundall;
  sc.cundall_alpha = 0.7;
  auto built = System::build(sc);
  if (!built.ok()) return built.status();
  System& sys = built.value();
  const State& st = sys.state();
  double ylo = 1e300, yhi = -1e300;
  for (std::size_t i = st.n_sample; i < st.p.size(); ++i) {
    ylo = std::min(ylo, st.p.y[i]);
    yhi = std::max(yhi, st.p.y[i]);
  }
  const double yc = 0.5 * (ylo + yhi);
  JamResult out;
  for (int it = 0; it < 2000; ++it) {
    const auto o = sys.overlap_stats();
    if (o.mean >= target) break;
    // Big steps while the packing is loose, finer ones as the target nears.
    const double d_eps = o.mean < 0.3 * target ? 0.004 : 0.001;
    sys.strain_y(d_eps, yc);
    if (Status s = sys.run(300); !s.ok()) return s;
    if (progress && it % 10 == 0) {
      std::ostringstream m;
      m << "jam: step " << it << " mean overlap " << o.mean << " contacts " << o.contacts;
      progress(m.str());
    }
  }
  if (Status s = sys.run(3000); !s.ok()) return s;
  const auto o = sys.overlap_stats();
  out.mean_overlap = o.mean;
  out.max_overlap = o.max;
  out.steps = st.steps;
  out.layout.width = sys.width();
  const bool clumps = sc.clumps();
  const std::size_t units = clumps ? st.b.size() : st.p.size();
  for (std::size_t u = 0; u < units; ++u) {
    GrainSpec g;
    const bool sample = clumps ? u < st.nb_sample : u < st.n_sample;
    const bool bottom = clumps ? u < st.nb_bottom : u < st.n_bottom;
    g.group = sample ? 0 : (bottom ? 1 : 2);
    if (clumps) {
      g.x = st.b.x[u];
      g.y = st.b.y[u];
      g.theta = st.b.theta[u];
      g.r = st.p.r[3 * u];
    } else {
      g.x = st.p.x[u];
      g.y = st.p.y[u];
      g.r = st.p.r[u];
    }
    out.layout.grains.push_back(g);
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace granlab::bench
