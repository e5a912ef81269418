// layout_replay: runs granlab's DEM core on a layout file written by
// `granlab-bench --export-layout` (or gen_synthetic.py) with the bench's
// scene (damping none, material and mu from the header), and prints the
// contact count and piston forces at chosen steps. It is the granlab side of
// the LAMMPS comparison's diagnostics (compare.py --trace, --layout): the
// timed numbers of record come from granlab-bench itself.
//
// Not part of the CMake build (dem/bench/CMakeLists.txt globs only
// dem/bench/*.cc); compare.py compiles it against build/dem/libgranlab_dem.a and build/common/libgranlab_common.a.
//
//   layout_replay FILE [--rotation 0|1] [--steps 10,100,1000,2000]
// Output: one `dt=...` line, then `step=S contacts=C fy_bottom=F fy_top=F`.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "dem/system.h"

using namespace granlab;

namespace {

// The layout and the header's material (width, kn, ks, mu, rho) into sc; the
// header's rotation flag.
int read_layout(std::istream& in, Scene& sc, Layout& lay) {
  int hdr_rot = 0;
  std::string line;
  int hdr = 0;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line[0] == '#') {
      if (++hdr == 2) {
        std::istringstream h(line.substr(1));
        std::string key;
        double val;
        while (h >> key >> val) {
          if (key == "width") lay.width = val;
          else if (key == "kn") sc.kn = val;
          else if (key == "ks") sc.ks = val;
          else if (key == "mu") sc.mu = val;
          else if (key == "rho") sc.rho = val;
          else if (key == "rotation") hdr_rot = static_cast<int>(val);
        }
      }
      continue;
    }
    std::istringstream l(line);
    GrainSpec g;
    l >> g.x >> g.y >> g.r >> g.group;
    lay.grains.push_back(g);
  }
  return hdr_rot;
}

// Runs to each mark, printing the contacts and piston forces there; 1 on an error.
int replay(System& sys, const std::vector<long long>& marks) {
  auto report = [&](long long step) {
    std::printf("step=%lld contacts=%lld fy_bottom=%.12g fy_top=%.12g\n", step,
                static_cast<long long>(sys.contacts()), sys.piston_force(0), sys.piston_force(1));
  };
  report(0);
  long long done = 0;
  double sec = 0;
  for (long long m : marks) {
    if (m <= done) continue;
    const auto t0 = std::chrono::steady_clock::now();
    if (Status st = sys.run(m - done); !st.ok()) {
      std::cerr << st.ToString() << "\n";
      return 1;
    }
    sec += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    done = m;
    report(done);
  }
  if (done > 0)
    std::printf("particle_steps_per_s=%.4g (untimed diagnostic, includes checkpoint overhead)\n",
                static_cast<double>(sys.state().p.size()) * static_cast<double>(done) / sec);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: layout_replay FILE [--rotation 0|1] [--steps S1,S2,...]\n";
    return 2;
  }
  std::string path = argv[1];
  int rotation = -1;
  std::vector<long long> marks;
  for (int a = 2; a + 1 < argc; a += 2) {
    std::string k = argv[a], v = argv[a + 1];
    if (k == "--rotation") rotation = std::atoi(v.c_str());
    else if (k == "--steps") {
      std::stringstream ss(v);
      std::string t;
      while (std::getline(ss, t, ',')) marks.push_back(std::atoll(t.c_str()));
    } else {
      std::cerr << "unknown option " << k << "\n";
      return 2;
    }
  }
  std::ifstream in(path);
  if (!in) {
    std::cerr << "cannot open " << path << "\n";
    return 2;
  }
  Scene sc;  // the bench's base scene (granlab_bench.cc), material from the header
  sc.polydispersity = 0.5;
  sc.mu = 0.3;
  sc.damping = Damping::kNone;
  Layout lay;
  const int hdr_rot = read_layout(in, sc, lay);
  sc.rotation = (rotation >= 0 ? rotation : hdr_rot) != 0;
  auto sys = System::from_layout(sc, lay);
  if (!sys.ok()) {
    std::cerr << sys.status().ToString() << "\n";
    return 1;
  }
  std::printf("dt=%.17g grains=%zu rotation=%d pipeline=%s\n", sys->dt(), sys->state().p.size(), sc.rotation ? 1 : 0,
              sys->pipeline().c_str());
  return replay(*sys, marks);
}
