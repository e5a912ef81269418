// granlab-worker: runs the DEM protocol. `run SCENE.json` runs one scene
// standalone (no server); `fields` documents every scene key; `serve` leases
// jobs from granlab-server (worker/serve.h; absent with GRANLAB_CORE_ONLY).
#include <CLI/CLI.hpp>

#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "common/version.h"
#include "common/remaining_time.h"
#include "dem/protocol.h"
#include "dem/records_json.h"
#include "dem/snapshot_json.h"
#ifdef GRANLAB_WITH_SERVE
#include "serve.h"
#endif

namespace {

using namespace granlab;

// --export-layout: the packing the run starts from (the deposit, or the
// resumed state) at full precision, in granlab-bench's layout format, so that
// dem/bench/lammps/ can start another code from exactly these grains. The
// header adds what a dissipation model needs (t_c, viscous_eta) and which
// grains move (a deposit is at rest: moving 0).
bool write_layout(const std::string& path, const System& sys) {
  std::ofstream o(path);
  const Scene& sc = sys.scene();
  const State& s = sys.state();
  const ParticleArrays& p = s.p;
  std::size_t moving = 0;
  for (std::size_t i = 0; i < s.n_sample; ++i)
    if (p.vx[i] != 0.0 || p.vy[i] != 0.0 || (!p.omega.empty() && p.omega[i] != 0.0)) ++moving;
  std::size_t loaded = 0;
  for (double h : s.history) loaded += h != 0.0;
  o.precision(17);
  o << "# granlab layout (granlab-worker run --export-layout): x y r group (0 sample, 1 bottom piston, 2 top "
       "piston), SI units\n";
  o << "# width " << sys.width() << " dt " << sys.dt() << " kn " << sc.kn << " ks " << sc.ks << " mu " << sc.mu
    << " rho " << sc.rho << " rotation " << (sc.rotating() ? 1 : 0) << " skin_rmax " << sc.skin_rmax << " t_c "
    << sys.contact_period() << " viscous_eta "
    << (sc.damping == Damping::kViscous ? sc.viscous_coeff / sys.contact_period() : 0.0) << " moving " << moving
    << " springs " << loaded << " steps " << s.steps << "\n";
  for (std::size_t i = 0; i < p.size(); ++i) {
    const int g = i < s.n_sample ? 0 : i < s.n_bottom ? 1 : 2;
    o << p.x[i] << " " << p.y[i] << " " << p.r[i] << " " << g << "\n";
  }
  return static_cast<bool>(o);
}

// --export-states: every state as measured, at full precision, one block per
// state: "# state INDEX cycle C phase P particles N pairs M dt DT t_c TC
// sim_time T steps S retries R" (S: steps so far, R: guard retries so far),
// then N lines "p id group x y r vx vy omega fx fy" (particle order of this
// state) and M lines "c i j shift spring" for every pair within 1e-9
// (R_i + R_j) of touching or overlapping (i, j: 0-based lines of this block;
// shift: x image offset added to x_j; spring: the tangential displacement xs,
// f = sqrt(xi R_eff) k_s xs).
void write_state_dump(std::ostream& o, const System& sys, const StateRecord& r) {
  const State& s = sys.state();
  const ParticleArrays& p = s.p;
  std::vector<std::size_t> near;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const Pair& pr = s.pairs[k];
    const double dx = p.x[pr.j] - p.x[pr.i] + pr.shift, dy = p.y[pr.j] - p.y[pr.i];
    if (pr.sumr - std::sqrt(dx * dx + dy * dy) > -1e-9 * pr.sumr) near.push_back(k);
  }
  char b[512];
  std::snprintf(b, sizeof b,
                "# state %lld cycle %d phase %s particles %zu pairs %zu dt %.17g t_c %.17g sim_time %.17g steps %lld "
                "retries %lld\n",
                static_cast<long long>(r.index), r.cycle, phase_name(r.phase), p.size(), near.size(), sys.dt(),
                sys.contact_period(), s.time, static_cast<long long>(s.steps),
                static_cast<long long>(sys.profile().retries));
  o << b;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const int g = i < s.n_sample ? 0 : i < s.n_bottom ? 1 : 2;
    std::snprintf(b, sizeof b, "p %lld %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                  static_cast<long long>(p.id.empty() ? static_cast<std::int64_t>(i) : p.id[i]), g, p.x[i], p.y[i],
                  p.r[i], p.vx[i], p.vy[i], p.omega.empty() ? 0.0 : p.omega[i], p.fx[i], p.fy[i]);
    o << b;
  }
  for (std::size_t k : near) {
    const Pair& pr = s.pairs[k];
    std::snprintf(b, sizeof b, "c %d %d %.17g %.17g\n", pr.i, pr.j, pr.shift, s.history.empty() ? 0.0 : s.history[k]);
    o << b;
  }
  o.flush();
}

class RunObserver : public ProtocolObserver {
 public:
  RunObserver(const Scene& sc, bool json, std::int64_t stop_after) : sc_(sc), json_(json), stop_after_(stop_after) {
    t0_ = std::chrono::steady_clock::now();
    walls_.states_per_cycle = 2.0 * sc.eps_max / sc.strain_step;
    walls_.cycles_planned = sc.until_stationary ? 0 : static_cast<int>(sc.cycles);
  }
  void on_state(const StateRecord& r) override {
    if (states_out_) write_state_dump(*states_out_, *sys_, r);
    ++states_;
    steps_ += r.steps;
    if (json_) std::cout << to_json(r).dump() << "\n" << std::flush;
    const double el = elapsed();
    const int n_cycles = static_cast<int>(sc_.until_stationary ? sc_.max_cycles : sc_.cycles);
    if (r.cycle != walls_.cycle) {
      // A cycle seen from its first state models the next (a resumed run's first one is partial).
      walls_.previous.clear();
      if (r.cycle == walls_.cycle + 1 && whole_cycle_) walls_.previous = std::move(walls_.current);
      walls_.current.clear();
      walls_.cycle = r.cycle;
      whole_cycle_ = r.cycle_index == 0;
    }
    walls_.current.push_back(r.wall_s);
    std::fprintf(stderr,
                 "\rcycle %d of %d%s  %-6s state %4lld  eps_yy %+.4f  sigma_yy %9.3f MPa  %s  %.3g steps/s  ETA %s   ",
                 r.cycle, n_cycles, sc_.until_stationary ? " (max)" : "", phase_name(r.phase),
                 static_cast<long long>(r.index), r.m.eps_yy, r.m.sigma_yy * 1e-6, r.converged ? "static" : "NOT static",
                 el > 0 ? static_cast<double>(steps_) / el : 0.0, eta(remaining_wall_s(walls_)).c_str());
    std::fflush(stderr);
  }
  void on_cycle(const CycleRecord& c) override {
    if (json_) std::cout << to_json(c).dump() << "\n" << std::flush;
    std::fprintf(stderr, "\ncycle %d: mu_M %s  K_final %s MPa  Z %.3f  porosity %.4f  entropy %.4f%s\n", c.cycle,
                 c.mohr ? fmt(c.mohr->mu).c_str() : ("n/a (" + c.mohr_error + ")").c_str(),
                 c.bulk ? fmt(c.bulk->k_final * 1e-6).c_str() : "n/a", c.coordination, c.porosity, c.entropy,
                 c.complete ? "" : "  [incomplete: hit eps_min]");
  }
  void on_job(const JobRecord& j) override {
    if (json_) std::cout << to_json(j).dump() << "\n" << std::flush;
    std::fprintf(stderr, "job: %d cycles, limit cycle %s, phi_min %s, %lld states, %.1f s\n", j.cycles,
                 j.limit_cycle ? std::to_string(*j.limit_cycle).c_str() : "not reached",
                 j.phi_min_deg ? (fmt(*j.phi_min_deg) + " deg").c_str() : j.phi_min_reason.c_str(),
                 static_cast<long long>(j.states), elapsed());
  }
  void on_snapshot(const SnapshotRecord& s) override {
    if (json_ && snapshots_) std::cout << to_json(s).dump() << "\n" << std::flush;
  }
  bool should_stop() override { return stop_after_ > 0 && states_ >= stop_after_; }
  bool snapshots_ = true;
  const System* sys_ = nullptr;
  std::ostream* states_out_ = nullptr;  // --export-states

 private:
  static std::string fmt(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.4g", v);
    return b;
  }
  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }
  static std::string eta(double s) {
    if (s < 0) return "?";
    char b[32];
    std::snprintf(b, sizeof b, "%dh%02dm%02ds", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60,
                  static_cast<int>(s) % 60);
    return b;
  }
  const Scene& sc_;
  bool json_;
  std::int64_t stop_after_;
  std::int64_t states_ = 0, steps_ = 0;
  RunWalls walls_;
  bool whole_cycle_ = false;
  std::chrono::steady_clock::time_point t0_;
};

int run_scene(const std::string& path, bool json, const std::string& checkpoint_out, const std::string& resume_in,
              std::int64_t stop_after, bool snapshots, const std::string& layout_out, const std::string& states_out) {
  auto scene = Scene::load_file(path);
  if (!scene.ok()) {
    std::cerr << "granlab-worker: " << scene.status().message() << "\n";
    return 2;
  }
  // Before the deposit, which can take a while: the file says at once what it holds.
  if (json) std::cout << scene_row(*scene).dump() << "\n" << std::flush;
  Result<Protocol> proto = Status::Internal("unset");
  if (!resume_in.empty()) {
    std::ifstream in(resume_in, std::ios::binary);
    if (!in) {
      std::cerr << "granlab-worker: cannot read checkpoint '" << resume_in << "'\n";
      return 2;
    }
    std::stringstream ss;
    ss << in.rdbuf();
    proto = Protocol::resume(*scene, ss.str());
  } else {
    std::fprintf(stderr, "granlab-worker: depositing (scene %s)\n", scene->hash().substr(0, 12).c_str());
    proto = Protocol::create(*scene);
  }
  if (!proto.ok()) {
    std::cerr << "granlab-worker: " << proto.status().ToString() << "\n";
    return 1;
  }
  const System& sys = proto->system();
  std::fprintf(stderr, "granlab-worker: %zu grains, dt %.4g s, pipeline %s\n",
               sys.scene().clumps() ? sys.state().b.size() : sys.state().p.size(), sys.dt(), sys.pipeline().c_str());
  if (!layout_out.empty()) {
    if (sys.scene().clumps()) {
      std::cerr << "granlab-worker: --export-layout writes disks only (this scene has clumps)\n";
      return 2;
    }
    if (!write_layout(layout_out, sys)) {
      std::cerr << "granlab-worker: cannot write layout '" << layout_out << "'\n";
      return 1;
    }
  }
  std::ofstream states_file;
  RunObserver obs(*scene, json, stop_after);
  obs.snapshots_ = snapshots;
  if (!states_out.empty()) {
    if (sys.scene().clumps()) {
      std::cerr << "granlab-worker: --export-states writes disks only (this scene has clumps)\n";
      return 2;
    }
    states_file.open(states_out);
    if (!states_file) {
      std::cerr << "granlab-worker: cannot write states to '" << states_out << "'\n";
      return 1;
    }
    obs.sys_ = &sys;
    obs.states_out_ = &states_file;
  }
  const Status st = proto->run(obs);
  std::fprintf(stderr, "\n");
  if (!checkpoint_out.empty()) {
    std::ofstream out(checkpoint_out, std::ios::binary);
    const std::string bytes = proto->checkpoint();
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) {
      std::cerr << "granlab-worker: cannot write checkpoint '" << checkpoint_out << "'\n";
      return 1;
    }
  }
  if (!st.ok()) {
    std::cerr << "granlab-worker: job failed: " << st.ToString() << "\n";
    return 1;
  }
  return 0;
}

#ifdef GRANLAB_WITH_SERVE
// The `serve` subcommand's options; the environment gives the defaults.
struct ServeCommand {
  granlab::serve::ServeOptions so;
  std::string token_file;
  CLI::App* cmd = nullptr;
  CLI::Option* token_opt = nullptr;
};

void add_serve_command(CLI::App& app, ServeCommand& c) {
  auto& so = c.so;
  auto* serve = c.cmd = app.add_subcommand("serve", "lease jobs from granlab-server and run them (see proto/CONTRACT.md)");
  if (const char* e = std::getenv("GRANLAB_SERVER"); e && *e) so.server = e;
  if (const char* e = std::getenv("GRANLAB_TOKEN"); e && *e) so.token = e;
  serve->add_option("--server", so.server, "granlab-server address host:port (env GRANLAB_SERVER)")
      ->capture_default_str();
  c.token_opt =
      serve->add_option("--token", so.token, "worker token (default: env GRANLAB_TOKEN); sent as authorization: Bearer");
  if (const char* e = std::getenv("GRANLAB_TOKEN_FILE"); e && *e) c.token_file = e;
  serve->add_option("--token-file", c.token_file,
                    "read the worker token from this file (env GRANLAB_TOKEN_FILE); keeps it out of `ps` and the "
                    "environment; --token wins over it, it wins over GRANLAB_TOKEN");
  serve->add_flag("--tls", so.tls, "connect with TLS (system CA roots unless --ca-cert)");
  serve->add_option("--ca-cert", so.ca_cert, "PEM file of the CA that signed the server certificate (implies --tls)")
      ->check(CLI::ExistingFile);
  serve->add_flag("--once", so.once, "exit after one job (exit 0 if it completed or was cancelled, else 1)");
  serve->add_option("--max-idle-s", so.max_idle_s, "exit after this many seconds without work; 0 = never")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  serve->add_option("--checkpoint-every-s", so.checkpoint_every_s,
                    "checkpoint at least this often (s, at a state boundary); also after every cycle")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  serve->add_option("--batch-s", so.batch_s,
                    "send rows in batches of what this many seconds produced (also at each cycle's end and before "
                    "each checkpoint)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 60.0));
  serve->add_option("--batch-rows", so.batch_rows, "at most this many rows in one batch (1: every row alone)")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096));
  serve->add_option("--stop-grace-s", so.stop_grace_s,
                    "after SIGTERM/SIGINT, keep retrying the final uploads this long (s)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  serve->add_flag("--quiet", so.quiet, "no per-state progress lines on stderr");
  serve->add_flag("--insecure", so.insecure,
                  "allow sending the token without TLS to a server that is not on this machine (refused "
                  "otherwise: anyone on the network path could read it)");
}

// One token from the file, blanks around it stripped; "" when the file does
// not hold exactly one word.
std::string read_token_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  if (in) ss << in.rdbuf();
  std::string tok = ss.str();
  while (!tok.empty() && std::isspace(static_cast<unsigned char>(tok.back()))) tok.pop_back();
  while (!tok.empty() && std::isspace(static_cast<unsigned char>(tok.front()))) tok.erase(0, 1);
  if (!in || tok.find_first_of(" \t\r\n") != std::string::npos) return "";
  return tok;
}
#endif

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"granlab-worker: runs granlab's DEM loading protocol (docs/physics.md, section Protocol) on one scene"};
  app.require_subcommand(1);
  app.set_version_flag("--version", granlab::version_text("granlab-worker"));
  auto* run = app.add_subcommand("run", "run one scene file standalone; progress on stderr");
  std::string scene_path, ckpt, resume;
  bool json = false, no_snapshots = false;
  std::int64_t stop_after = 0;
  run->add_option("scene", scene_path, "scene JSON file (see `granlab-worker fields`)")->required();
  run->add_flag("--json", json, "print one JSON object per state, cycle, snapshot and job on stdout");
  run->add_flag("--no-snapshots", no_snapshots,
                "with --json: leave out the snapshot rows (positions and contact forces, for `granlab plot packing`)");
  run->add_option("--checkpoint", ckpt, "write a checkpoint to this file when the run stops or ends");
  run->add_option("--resume", resume, "resume from this checkpoint (same scene file)");
  run->add_option("--stop-after-states", stop_after, "stop after this many states (with --checkpoint: resumable)");
  std::string layout_out, states_out;
  run->add_option("--export-layout", layout_out,
                  "write the packing the run starts from (the deposit) at full precision, in granlab-bench's layout "
                  "format (disks only; for dem/bench/lammps/)");
  run->add_option("--export-states", states_out,
                  "write every state's particles (x, y, r, v, omega, F) and touching pairs with their springs at "
                  "full precision to this file (disks only; for dem/bench/lammps/protocol.py)");
  auto* fields = app.add_subcommand("fields", "list every scene key with its default, unit and range");
#ifdef GRANLAB_WITH_SERVE
  ServeCommand sc;
  add_serve_command(app, sc);
#endif
  CLI11_PARSE(app, argc, argv);
  if (*fields) {
    std::cout << "Scene keys (JSON object; every key optional):\n" << Scene::help();
    return 0;
  }
#ifdef GRANLAB_WITH_SERVE
  if (*sc.cmd) {
    if (!sc.token_file.empty() && sc.token_opt->count() == 0) {
      sc.so.token = read_token_file(sc.token_file);
      if (sc.so.token.empty()) {
        std::cerr << "granlab-worker: --token-file '" << sc.token_file
                  << "': cannot read one token from it (missing, unreadable, empty or several words)\n";
        return 2;
      }
    }
    return granlab::serve::run_serve(sc.so);
  }
#endif
  return run_scene(scene_path, json, ckpt, resume, stop_after, !no_snapshots, layout_out, states_out);
}
