// granlab: the command-line client of a granlab server. This file only
// declares the command line (CLI11); the commands are in commands.cc.
#include <CLI/CLI.hpp>

#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "client/args.h"
#include "client/commands.h"
#include "client/plot_kinds.h"
#include "client/config.h"
#include "client/status_map.h"

namespace {

using namespace granlab::cli;

constexpr const char* kMainFooter = R"(Examples:
  granlab submit --mu 0.1:1.0:0.1 --delta 0.5 --angularity 0 --rotation off --cycles 15 --seeds 3
  granlab watch 1
  granlab table mohr --sweep 1
  granlab export --sweep 1 --format csv --out sweep1.csv

Connection: --server, else GRANLAB_SERVER, else "server" in ~/.config/granlab/config.json,
else 127.0.0.1:50551. Token: --token, else GRANLAB_TOKEN, else "token" in the config file;
without a token a loopback server treats you as its local admin. The config file may also
hold "ca_cert" (PEM file; turns TLS on) and "tls": true.

Exit codes: 0 ok; 1 the server reported an error (its message names the field), or a
watched sweep ended with failed jobs; 2 usage error (nothing sent); 3 server unreachable or
not answering; 4 not authenticated or permission denied.

Run 'granlab COMMAND --help' for the options of one command.)";

constexpr const char* kSubmitFooter = R"(Values for --mu, --delta, --angularity:
  0.5              one value
  0.1,0.3,0.9      a list
  0.1:1.0:0.1      a range a:b:step, b included (0.1, 0.2, ..., 1.0)
  0.1:0.5:0.1,0.9  lists may contain ranges
An axis that is not given takes its value from the base scene (or the default).
The sweep makes one job per combination of the axes, times --seeds.

Base scene: --scene FILE (a JSON object with any scene keys), then each --set key=value
on top (values are JSON: numbers, true/false, "strings"; bare words are strings, e.g.
--set damping=restitution). 'granlab fields' lists every scene key.
Or --sweep FILE: a JSON object with the fields of SweepSpec (name, mu, polydispersity,
angularity, rotation, seeds, first_seed, cycles, until_stationary, base_scene_json);
options given on the command line override it. --dry-run prints such a file.

Examples:
  granlab submit --mu 0.1:1.0:0.1 --delta 0.5 --angularity 0 --rotation off --cycles 15 --seeds 3
  granlab submit --mu 0.3 --rotation both --cycles until_stationary --scene base.json
  granlab submit --mu 0.5 --cycles 1 --set width_rmax=8 --set height_rmax=28 --set piston_rmax=4 \
                 --set strain_step=0.01 --set eps_max=0.05 --watch
  granlab submit --sweep sweep.json --seeds 5)";

constexpr const char* kTableFooter = R"(Tables:
  mohr    one row per (mu, delta, beta, rotation): mean ± std over seeds of mu_M, cohesion c,
          K_final, alpha, Z, porosity, entropy S, cycles to the limit cycle, jobs done/total
  bulk    the same rows, for the bulk-modulus view
  cycles  one row per cycle of each job (of --sweep ID or --job ID)
  states  one row per relaxed stress state (of --sweep ID or --job ID)
Text output pairs <x>_mean/<x>_std into "mean ± std"; csv and json keep every column and digit.

Examples:
  granlab table mohr --sweep 3
  granlab table bulk --sweep 3 --format csv --out bulk.csv
  granlab table states --job 17 --format json)";

constexpr const char* kStudyFooter = R"(Phase 1 runs the reference scene and each grid value (one setting changed at a time).
Per axis the cheapest value whose deviations from the reference stay within --tol (and whose
states were all static) is chosen; phase 2 runs the combination for --seeds seeds (the
seed-to-seed spread) and at the --boxes sizes (finite-size deviation, and the cost-vs-grains
law behind the projection of the full programme). Writes DIR/study.txt, study.csv,
study.json and error_vs_cost_<quantity>.png/.svg/.gp. With --local, runs are cached in
DIR/runs by scene hash: an interrupted study resumes.

Examples:
  granlab study accuracy --local --jobs 2                       # the README's study (~35 min on 2 cores)
  granlab study accuracy --dry-run > grid.json                  # the default grid as a --grid file
  granlab study accuracy --local --set width_rmax=8 --set height_rmax=28 --set piston_rmax=4 \
      --axis dt_safety=0.1 --seeds 2 --boxes none --out tiny   # a tiny study)";

constexpr const char* kWatchFooter = R"(Shows one progress bar per job (state, cycle of planned, states done, ETA) and one for
the sweep, redrawn in place on a terminal (plain lines otherwise or with --plain).
Reconnects with backoff if the server restarts. Exit code 0 when every job is done,
1 when some failed.)";

constexpr const char* kExportFooter = R"(Rows of a sweep (--sweep):
  csv: one table; its first column 'row' is 'state' or 'cycle', the other columns are the
  union of the states and cycles columns (empty where a row has no such field).
  json: {"sweep_id": ID, "states": [...], "cycles": [...]}, one object per row.
Snapshots of one job (--job or --run, with --vtk and/or --lammps; new or empty directories):
  --vtk DIR     grains_IIIIII.vtp and contacts_IIIIII.vtp per snapshot (IIIIII: the state index),
                grains.pvd and contacts.pvd: open the .pvd files in ParaView
  --lammps DIR  grains.dump (particles) and contacts.dump (a dump local) for OVITO,
                states.csv (timestep = state index, cycle, label, eps_yy, sigma_yy_mpa)
  SI units (m, m/s, rad/s, N). Jobs of older workers (snapshot format 1, without
  velocities, spins or overlaps) cannot be exported. A directory is written whole or not
  at all.

Examples:
  granlab export --sweep 3 --format csv --out sweep3.csv
  granlab export --job 4 --vtk job4-vtk --lammps job4-lammps
  granlab export --run rows.jsonl --states 0,40 --vtk packing   # rows of `granlab-worker run --json`)";

constexpr const char* kShowSummary = "show one sweep with its jobs (show sweep ID) or one job (show job ID)";

constexpr const char* kShowFooter = R"(Usage:
  granlab show sweep ID    the sweep: owner, job counts, its axes, one line per job
  granlab show job ID      one job: parameters, progress, wall time, worker, scene
  granlab show ID          the sweep ID if there is one, else the job ID
Sweeps and jobs are numbered apart, so an ID can name both a sweep and a job: give
'sweep' or 'job' to say which. Without it granlab shows the sweep and says when there
is also a job of that number.)";

void add_format(CLI::App* sub, std::string& target, const char* what) {
  sub->add_option("--format", target, what)->type_name("FMT");
}

// A subcommand and what runs it once parsed. Each add_* below declares one;
// the options live in a shared_ptr that the run function holds.
struct Command {
  CLI::App* app = nullptr;
  std::function<int(const Connection&)> run;
  bool needs_server = true;  // false: runs without resolving the connection
};

// A subcommand with its options in a shared_ptr, for its Command to hold.
template <class O>
std::pair<CLI::App*, std::shared_ptr<O>> subcommand(CLI::App& app, const char* name, const char* what) {
  return {app.add_subcommand(name, what), std::make_shared<O>()};
}

// The Command that runs `run` on the parsed options.
template <class O>
Command runs(CLI::App* sub, std::shared_ptr<O> o, int (*run)(const Connection&, const O&)) {
  return {sub, [o, run](const Connection& conn) { return run(conn, *o); }};
}

void add_out(CLI::App* sub, std::string& target) {
  sub->add_option("--out", target, "write to FILE instead of standard output")->type_name("FILE");
}

void add_global_flags(CLI::App& app, ConnectionFlags& flags) {
  app.add_option("--server", flags.server, "server address HOST:PORT (default 127.0.0.1:50551)")->type_name("ADDR");
  app.add_option("--token", flags.token, "access token; prefer GRANLAB_TOKEN or the config file: a command line is visible to every local user (ps)")
      ->type_name("TOKEN");
  app.add_flag("--tls", flags.tls, "connect with TLS (implied by --ca-cert)");
  app.add_flag("--insecure", flags.insecure,
               "allow sending a token without TLS to a server that is not on this machine (refused otherwise)");
  app.add_option("--ca-cert", flags.ca_cert, "PEM file of the CA that signed the server's certificate")
      ->type_name("FILE");
  app.add_option("--timeout", flags.timeout_s, "deadline of each request, in seconds (default 30)")
      ->type_name("SECONDS");
}

Command add_submit(CLI::App& app) {
  // The axes are kept as text and passed on only when given (an axis not
  // given takes its value from the base scene).
  struct Flags {
    SubmitOptions o;
    std::string mu, delta, beta, rotation, cycles, seeds, first_seed;
    CLI::Option *mu_opt, *delta_opt, *beta_opt, *rot_opt, *cycles_opt, *seeds_opt, *first_opt;
  };
  auto f = std::make_shared<Flags>();
  auto* s = app.add_subcommand("submit", "submit a parameter sweep; prints its id and job counts");
  s->footer(kSubmitFooter);
  f->mu_opt = s->add_option("--mu", f->mu, "grain friction coefficients mu")->type_name("VALUES");
  f->delta_opt = s->add_option("--delta,--polydispersity", f->delta, "polydispersity delta")->type_name("VALUES");
  f->beta_opt = s->add_option("--angularity,--beta", f->beta, "grain angularity beta (0 = disks)")
                    ->type_name("VALUES");
  f->rot_opt = s->add_option("--rotation", f->rotation, "grain rotation: on, off or both")->type_name("on|off|both");
  f->cycles_opt = s->add_option("--cycles", f->cycles, "loading-unloading cycles per job, or until_stationary")
                      ->type_name("N|until_stationary");
  f->seeds_opt = s->add_option("--seeds", f->seeds, "seeds per parameter point, 1..1000 (default 1)")
                     ->type_name("N");
  f->first_opt = s->add_option("--first-seed", f->first_seed, "first seed (default 1)")->type_name("N");
  s->add_option("--name", f->o.name, "a name for the sweep, shown by 'granlab list'")->type_name("TEXT");
  s->add_option("--scene", f->o.scene_file, "base scene: JSON file with any scene keys")->type_name("FILE");
  s->add_option("--set", f->o.sets, "set one base-scene key (repeatable)")->type_name("KEY=VALUE");
  s->add_option("--sweep", f->o.sweep_file, "read the sweep from a JSON file (SweepSpec fields)")
      ->type_name("FILE");
  s->add_flag("--dry-run", f->o.dry_run, "check and print the sweep; do not submit");
  s->add_flag("--watch", f->o.watch, "follow the sweep after submitting (as 'granlab watch')");
  s->add_flag("-q,--quiet", f->o.quiet, "print only the sweep id");
  return {s, [f](const Connection& conn) {
            SubmitOptions o = f->o;
            if (f->mu_opt->count()) o.mu = f->mu;
            if (f->delta_opt->count()) o.delta = f->delta;
            if (f->beta_opt->count()) o.angularity = f->beta;
            if (f->rot_opt->count()) o.rotation = f->rotation;
            if (f->cycles_opt->count()) o.cycles = f->cycles;
            if (f->seeds_opt->count()) o.seeds = f->seeds;
            if (f->first_opt->count()) o.first_seed = f->first_seed;
            return run_submit(conn, o);
          }};
}

Command add_list(CLI::App& app) {
  auto [s, o] = subcommand<ListOptions>(app, "list", "list sweeps: id, name, owner, job counts by state, created");
  s->add_flag("--all", o->all_users, "every user's sweeps (admin)");
  add_format(s, o->format, "text (default), csv or json");
  return runs(s, o, run_list);
}

Command add_show(CLI::App& app) {
  struct Flags {
    ShowOptions o;
    std::string a, b;  // WHAT [ID]
  };
  auto f = std::make_shared<Flags>();
  auto* s = app.add_subcommand("show", kShowSummary);
  s->footer(kShowFooter);
  s->add_option("WHAT", f->a, "'sweep', 'job', or an ID")->required()->type_name("sweep|job|ID");
  s->add_option("ID", f->b, "the ID, after 'sweep' or 'job'")->type_name("ID");
  add_format(s, f->o.format, "text (default) or json");
  return {s, [f](const Connection& conn) {
            ShowOptions o = f->o;
            if (f->b.empty()) o.id = f->a;
            else o.kind = f->a, o.id = f->b;
            return run_show(conn, o);
          }};
}

Command add_cancel(CLI::App& app) {
  auto [s, o] =
      subcommand<CancelOptions>(app, "cancel", "cancel the queued and running jobs of a sweep, or one job");
  s->footer("Examples:\n  granlab cancel 3\n  granlab cancel 3 --job 17\n  granlab cancel --job 17");
  s->add_option("SWEEP", o->sweep, "sweep id")->type_name("ID");
  s->add_option("--job", o->job, "cancel only this job")->type_name("ID");
  return runs(s, o, run_cancel);
}

Command add_watch(CLI::App& app) {
  auto [s, o] = subcommand<WatchOptions>(app, "watch", "follow a sweep live until it ends");
  s->footer(kWatchFooter);
  s->add_option("SWEEP", o->sweep, "sweep id")->required()->type_name("ID");
  s->add_flag("--plain", o->plain, "plain lines, one per change, even on a terminal");
  return runs(s, o, run_watch);
}

Command add_table(CLI::App& app) {
  auto [s, o] = subcommand<TableOptions>(app, "table", "print a result table: mohr, bulk, cycles or states");
  s->footer(kTableFooter);
  s->add_option("TABLE", o->table, "which table")->required()->type_name("mohr|bulk|cycles|states");
  s->add_option("--sweep", o->sweep, "sweep id")->type_name("ID");
  s->add_option("--job", o->job, "job id (cycles and states only)")->type_name("ID");
  add_format(s, o->format, "text (default, aligned), csv or json");
  add_out(s, o->out);
  return runs(s, o, run_table);
}

Command add_export(CLI::App& app) {
  auto [s, o] = subcommand<ExportOptions>(
      app, "export", "export a sweep's state and cycle rows, or a job's snapshots for ParaView and OVITO");
  s->footer(kExportFooter);
  s->add_option("--sweep", o->sweep, "sweep id: its rows as csv or json")->type_name("ID");
  add_format(s, o->format, "rows: csv (default) or json");
  add_out(s, o->out);
  s->add_option("--job", o->job, "job id: its snapshots (with --vtk / --lammps)")->type_name("ID");
  s->add_option("--run", o->run_file, "rows of `granlab-worker run --json` instead of a job (no server needed)")
      ->type_name("FILE");
  s->add_option("--vtk", o->vtk_dir, "write VTK PolyData files and .pvd series (ParaView) to DIR")->type_name("DIR");
  s->add_option("--lammps", o->lammps_dir, "write LAMMPS dump files (OVITO) to DIR")->type_name("DIR");
  s->add_option("--states", o->states, "only the snapshots of these states (e.g. 0,40); default: every snapshot")
      ->type_name("LIST");
  return runs(s, o, run_export);
}

std::string plot_footer() {
  std::string kinds;
  for (const auto& k : granlab::plot::plot_kinds())
    kinds += "  " + std::string(k.name) + std::string(24 - std::min<size_t>(22, std::string(k.name).size()), ' ') +
             k.what + (k.sweep ? " [--sweep or --run...]" : "") + "\n";
  return "Kinds:\n" + kinds +
         "\nExamples:\n  granlab plot packing --job 4 --colour coordination --forces\n"
         "  granlab plot loops --run rows.jsonl --out loops   # rows of `granlab-worker run --json`\n"
         "  granlab plot sweep-mu-m --sweep 2 --size 800x600\n"
         "  granlab plot sweep-mu-m --run a.jsonl --run b.jsonl   # standalone runs as one sweep";
}

Command add_plot(CLI::App& app) {
  auto [s, o] = subcommand<PlotOptions>(
      app, "plot", "render a picture (PNG and SVG, with its gnuplot script) of a job or a sweep");
  s->footer(plot_footer());
  s->add_option("KIND", o->kind, "which picture (below)")->required();
  s->add_option("--sweep", o->sweep, "a sweep (sweep-* kinds)")->type_name("ID");
  s->add_option("--job", o->job, "a job of the server")->type_name("ID");
  s->add_option("--run", o->run_files,
                 "rows of `granlab-worker run --json` (no server needed): one file for a job's picture, one per job "
                 "for a sweep-* picture")
      ->type_name("FILE");
  s->add_option("--out", o->out, "base name of the files (default KIND-jobN, KIND-sweepN or KIND-FILESTEM)")
      ->type_name("BASE");
  s->add_option("--size", o->size, "image size in pixels (default per kind)")->type_name("WxH");
  s->add_option("--format", o->format, "png, svg or png,svg (default)");
  s->add_option("--states", o->states,
                "angles, rose: state indices (default: the deposit and the final loading states of the first "
                "and the last cycle)")
      ->type_name("I,J,...");
  s->add_option("--state", o->state, "packing: the state whose snapshot to draw (default: last final loading state)")
      ->type_name("I");
  s->add_option("--colour", o->colour, "packing: colour grains by size (default) or coordination");
  s->add_flag("--forces", o->forces, "packing: draw force chains (width grows with |F_n|)");
  return runs(s, o, run_plot);
}

// `study accuracy`: the parsed subcommand is the inner one.
Command add_study(CLI::App& app) {
  auto o = std::make_shared<StudyOptions>();
  auto* s_study = app.add_subcommand("study", "numerical studies: 'study accuracy' (what accuracy costs in time)");
  s_study->require_subcommand(1);
  auto* s = s_study->add_subcommand(
      "accuracy", "vary one numerical setting at a time around a converged reference; cost vs deviation");
  s->footer(kStudyFooter);
  s->add_flag("--local", o->local, "run here (granlab-worker processes) instead of as sweeps on the server");
  s->add_option("--jobs,-j", o->jobs, "--local: runs at once (default: cores)")->type_name("N");
  s->add_option("--out", o->out_dir, "output directory (default study-accuracy)")->type_name("DIR");
  s->add_option("--grid", o->grid_file, "grid file instead of the default grid (see --dry-run)")->type_name("FILE");
  s->add_option("--set", o->sets, "set one reference-scene key (repeatable)")->type_name("KEY=VALUE");
  s->add_option("--axis", o->axes, "replace the grid's axes by this one (repeatable)")->type_name("KEY=V1,V2");
  s->add_option("--seeds", o->seeds, "seeds at the chosen settings (default 3)")->type_name("N");
  s->add_option("--boxes", o->boxes, "box sizes at the chosen settings, in Rmax (default 28x56,40x80)")
      ->type_name("WxH,...|none");
  s->add_option("--tol", o->tol,
                "tolerances (default mu_m=0.02,k_final=0.02,alpha=0.1,z=0.01,porosity=0.01,entropy=0.01)")
      ->type_name("Q=FRAC,...");
  s->add_option("--chosen", o->chosen, "use these settings in phase 2 instead of the automatic choice")
      ->type_name("KEY=VALUE");
  s->add_option("--max-run-s", o->max_run_s, "--local: stop a run after this many seconds, 0 = never (default 1800)")
      ->type_name("SECONDS");
  s->add_flag("--no-reuse", o->no_reuse, "--local: rerun settings that already ran in DIR");
  s->add_flag("--dry-run", o->dry_run, "print the grid (a --grid file) and the runs; run nothing");
  s->add_option("--worker", o->worker, "--local: granlab-worker executable (default: next to granlab)")
      ->type_name("PATH");
  return {s, [o](const Connection& conn) { return run_study_accuracy(conn, *o); }};
}

Command add_fields(CLI::App& app) {
  auto* s = app.add_subcommand("fields", "list every scene key (for --set and --scene) with default and range");
  return {s,
          [](const Connection&) {
            std::cout << "Scene keys (use with --set KEY=VALUE or in a --scene file):\n" << scene_fields_help();
            return kExitOk;
          },
          false};
}

// Set after the subcommands exist: CLI11 copies a parent's footer into new subcommands.
void add_footers(CLI::App& app) {
  app.footer(kMainFooter);
  for (CLI::App* sub : app.get_subcommands({})) {
    sub->fallthrough();
    const std::string own = sub->get_footer();
    sub->footer(own + (own.empty() ? "" : "\n\n") +
                "Global options --server, --token, --tls, --ca-cert, --insecure, --timeout go before or after the\n"
                "command (see granlab --help for them, the config file and the exit codes).");
  }
}

// CLI11 reports a mistyped command as "A subcommand is required"; name it
// instead. Returns an exit code when main should stop here.
std::optional<int> check_command_name(CLI::App& app, int argc, char** argv) {
  std::string first;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--server" || a == "--token" || a == "--ca-cert" || a == "--timeout") {
      ++i;
      continue;
    }
    if (!a.empty() && a[0] == '-') continue;
    first = a;
    break;
  }
  if (argc == 1) {
    std::cout << app.help();
    return kExitUsage;
  }
  bool known = first.empty();
  std::string names;
  for (CLI::App* sub : app.get_subcommands({})) {
    known |= sub->get_name() == first;
    names += (names.empty() ? "" : ", ") + sub->get_name();
  }
  if (!known) {
    std::cerr << "granlab: unknown command '" << first << "' (commands: " << names << "; see granlab --help)\n";
    return kExitUsage;
  }
  return std::nullopt;
}

// The parsed command, run; its exceptions become exit codes.
int run_parsed(const std::vector<Command>& commands, const ConnectionFlags& flags) {
  try {
    for (const Command& cmd : commands) {
      if (!cmd.app->parsed()) continue;
      if (!cmd.needs_server) return cmd.run(Connection{});
      return cmd.run(resolve_connection(flags, real_env, default_config_path(real_env)));
    }
  } catch (const UsageError& e) {
    std::cerr << "granlab: " << e.what() << "\n";
    return kExitUsage;
  } catch (const CommandError& e) {
    std::cerr << "granlab: " << e.what() << "\n";
    return e.code;
  } catch (const std::exception& e) {
    std::cerr << "granlab: unexpected error: " << e.what() << "\n";
    return kExitServerError;
  }
  return kExitUsage;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"granlab: submit parameter sweeps of 2D granular packings to a granlab server,\n"
               "follow them, and fetch Mohr-friction and bulk-modulus tables.",
               "granlab"};
  app.get_formatter()->column_width(36);
  app.require_subcommand(1);
  app.set_version_flag("--version", client_version());
  ConnectionFlags flags;
  add_global_flags(app, flags);
  const std::vector<Command> commands = {add_submit(app), add_list(app),  add_show(app),
                                         add_cancel(app), add_watch(app), add_table(app),
                                         add_export(app), add_plot(app),  add_study(app),
                                         add_fields(app)};
  add_footers(app);
  if (const auto rc = check_command_name(app, argc, argv)) return *rc;
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitUsage;
  }
  return run_parsed(commands, flags);
}
