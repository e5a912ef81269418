// granlab: the command-line client of a granlab server. This file only
// declares the command line (CLI11); the commands are in commands.cc.
#include <CLI/CLI.hpp>

#include <iostream>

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

void add_format(CLI::App* sub, std::string& target, const char* what) {
  sub->add_option("--format", target, what)->type_name("FMT");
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
  app.add_option("--server", flags.server, "server address HOST:PORT (default 127.0.0.1:50551)")->type_name("ADDR");
  app.add_option("--token", flags.token, "access token (else GRANLAB_TOKEN, else the config file)")
      ->type_name("TOKEN");
  app.add_flag("--tls", flags.tls, "connect with TLS (implied by --ca-cert)");
  app.add_option("--ca-cert", flags.ca_cert, "PEM file of the CA that signed the server's certificate")
      ->type_name("FILE");
  app.add_option("--timeout", flags.timeout_s, "deadline of each request, in seconds (default 30)")
      ->type_name("SECONDS");

  // submit
  SubmitOptions submit;
  std::string mu, delta, beta, rotation, cycles, seeds, first_seed;
  auto* s_submit = app.add_subcommand("submit", "submit a parameter sweep; prints its id and job counts");
  s_submit->footer(kSubmitFooter);
  auto* o_mu = s_submit->add_option("--mu", mu, "grain friction coefficients mu")->type_name("VALUES");
  auto* o_delta = s_submit->add_option("--delta,--polydispersity", delta, "polydispersity delta")->type_name("VALUES");
  auto* o_beta = s_submit->add_option("--angularity,--beta", beta, "grain angularity beta (0 = disks)")
                     ->type_name("VALUES");
  auto* o_rot = s_submit->add_option("--rotation", rotation, "grain rotation: on, off or both")->type_name("on|off|both");
  auto* o_cycles = s_submit->add_option("--cycles", cycles, "loading-unloading cycles per job, or until_stationary")
                       ->type_name("N|until_stationary");
  auto* o_seeds = s_submit->add_option("--seeds", seeds, "seeds per parameter point, 1..1000 (default 1)")
                      ->type_name("N");
  auto* o_first = s_submit->add_option("--first-seed", first_seed, "first seed (default 1)")->type_name("N");
  s_submit->add_option("--name", submit.name, "a name for the sweep, shown by 'granlab list'")->type_name("TEXT");
  s_submit->add_option("--scene", submit.scene_file, "base scene: JSON file with any scene keys")->type_name("FILE");
  s_submit->add_option("--set", submit.sets, "set one base-scene key (repeatable)")->type_name("KEY=VALUE");
  s_submit->add_option("--sweep", submit.sweep_file, "read the sweep from a JSON file (SweepSpec fields)")
      ->type_name("FILE");
  s_submit->add_flag("--dry-run", submit.dry_run, "check and print the sweep; do not submit");
  s_submit->add_flag("--watch", submit.watch, "follow the sweep after submitting (as 'granlab watch')");
  s_submit->add_flag("-q,--quiet", submit.quiet, "print only the sweep id");

  // list
  ListOptions list;
  auto* s_list = app.add_subcommand("list", "list sweeps: id, name, owner, job counts by state, created");
  s_list->add_flag("--all", list.all_users, "every user's sweeps (admin)");
  add_format(s_list, list.format, "text (default), csv or json");

  // show
  ShowOptions show;
  std::string show_a, show_b;
  auto* s_show = app.add_subcommand("show", "show one sweep (with its jobs) or one job");
  s_show->footer("Usage: granlab show sweep ID | granlab show job ID | granlab show ID (a sweep, else a job)");
  s_show->add_option("WHAT", show_a, "'sweep', 'job', or an ID")->required()->type_name("sweep|job|ID");
  s_show->add_option("ID", show_b, "the ID, after 'sweep' or 'job'")->type_name("ID");
  add_format(s_show, show.format, "text (default) or json");

  // cancel
  CancelOptions cancel;
  auto* s_cancel = app.add_subcommand("cancel", "cancel the queued and running jobs of a sweep, or one job");
  s_cancel->footer("Examples:\n  granlab cancel 3\n  granlab cancel 3 --job 17\n  granlab cancel --job 17");
  s_cancel->add_option("SWEEP", cancel.sweep, "sweep id")->type_name("ID");
  s_cancel->add_option("--job", cancel.job, "cancel only this job")->type_name("ID");

  // watch
  WatchOptions watch;
  auto* s_watch = app.add_subcommand("watch", "follow a sweep live until it ends");
  s_watch->footer(
      "Shows one progress bar per job (state, cycle of planned, states done, ETA) and one for\n"
      "the sweep, redrawn in place on a terminal (plain lines otherwise or with --plain).\n"
      "Reconnects with backoff if the server restarts. Exit code 0 when every job is done,\n"
      "1 when some failed.");
  s_watch->add_option("SWEEP", watch.sweep, "sweep id")->required()->type_name("ID");
  s_watch->add_flag("--plain", watch.plain, "plain lines, one per change, even on a terminal");

  // table
  TableOptions table;
  auto* s_table = app.add_subcommand("table", "print a result table: mohr, bulk, cycles or states");
  s_table->footer(kTableFooter);
  s_table->add_option("TABLE", table.table, "which table")->required()->type_name("mohr|bulk|cycles|states");
  s_table->add_option("--sweep", table.sweep, "sweep id")->type_name("ID");
  s_table->add_option("--job", table.job, "job id (cycles and states only)")->type_name("ID");
  add_format(s_table, table.format, "text (default, aligned), csv or json");
  s_table->add_option("--out", table.out, "write to FILE instead of standard output")->type_name("FILE");

  // export
  ExportOptions exp;
  auto* s_export = app.add_subcommand("export", "export every state and cycle row of a sweep");
  s_export->footer(
      "csv: one table; its first column 'row' is 'state' or 'cycle', the other columns are the\n"
      "union of the states and cycles columns (empty where a row has no such field).\n"
      "json: {\"sweep_id\": ID, \"states\": [...], \"cycles\": [...]}, one object per row.\n\n"
      "Example:\n  granlab export --sweep 3 --format csv --out sweep3.csv");
  s_export->add_option("--sweep", exp.sweep, "sweep id")->type_name("ID")->required();
  add_format(s_export, exp.format, "csv (default) or json");
  s_export->add_option("--out", exp.out, "write to FILE instead of standard output")->type_name("FILE");

  // plot
  PlotOptions plot;
  auto* s_plot = app.add_subcommand("plot", "render a picture (PNG and SVG, with its gnuplot script) of a job or a sweep");
  {
    std::string kinds;
    for (const auto& k : granlab::plot::plot_kinds())
      kinds += "  " + std::string(k.name) + std::string(24 - std::min<size_t>(22, std::string(k.name).size()), ' ') +
               k.what + (k.sweep ? " [--sweep]" : "") + "\n";
    s_plot->footer("Kinds:\n" + kinds +
                   "\nExamples:\n  granlab plot packing --job 4 --colour coordination --forces\n"
                   "  granlab plot loops --run rows.jsonl --out loops   # rows of `granlab-worker run --json`\n"
                   "  granlab plot sweep-mu-m --sweep 2 --size 800x600");
  }
  s_plot->add_option("KIND", plot.kind, "which picture (below)")->required();
  s_plot->add_option("--sweep", plot.sweep, "a sweep (sweep-* kinds)")->type_name("ID");
  s_plot->add_option("--job", plot.job, "a job of the server")->type_name("ID");
  s_plot->add_option("--run", plot.run_file, "rows of `granlab-worker run --json` (no server needed)")->type_name("FILE");
  s_plot->add_option("--out", plot.out, "base name of the files (default KIND-jobN, KIND-sweepN or KIND-FILESTEM)")
      ->type_name("BASE");
  s_plot->add_option("--size", plot.size, "image size in pixels (default per kind)")->type_name("WxH");
  s_plot->add_option("--format", plot.format, "png, svg or png,svg (default)");
  s_plot->add_option("--states", plot.states,
                     "angles, rose: state indices (default: the deposit and the final loading states of the first "
                     "and the last cycle)")
      ->type_name("I,J,...");
  s_plot->add_option("--state", plot.state, "packing: the state whose snapshot to draw (default: last final loading state)")
      ->type_name("I");
  s_plot->add_option("--colour", plot.colour, "packing: colour grains by size (default) or coordination");
  s_plot->add_flag("--forces", plot.forces, "packing: draw force chains (width grows with |F_n|)");

  // fields
  auto* s_fields = app.add_subcommand("fields", "list every scene key (for --set and --scene) with default and range");

  // Set after the subcommands exist: CLI11 copies a parent's footer into new subcommands.
  app.footer(kMainFooter);
  for (CLI::App* sub : app.get_subcommands({})) {
    sub->fallthrough();
    const std::string own = sub->get_footer();
    sub->footer(own + (own.empty() ? "" : "\n\n") +
                "Global options --server, --token, --tls, --ca-cert, --timeout go before or after the\n"
                "command (see granlab --help for them, the config file and the exit codes).");
  }

  // CLI11 reports a mistyped command as "A subcommand is required"; name it instead.
  {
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
      std::cerr << "granlab: unknown command '" << first << "' (commands: " << names
                << "; see granlab --help)\n";
      return kExitUsage;
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitUsage;
  }

  try {
    if (s_fields->parsed()) {
      std::cout << "Scene keys (use with --set KEY=VALUE or in a --scene file):\n" << scene_fields_help();
      return kExitOk;
    }
    const Connection conn = resolve_connection(flags, real_env, default_config_path(real_env));
    if (s_submit->parsed()) {
      if (o_mu->count()) submit.mu = mu;
      if (o_delta->count()) submit.delta = delta;
      if (o_beta->count()) submit.angularity = beta;
      if (o_rot->count()) submit.rotation = rotation;
      if (o_cycles->count()) submit.cycles = cycles;
      if (o_seeds->count()) submit.seeds = seeds;
      if (o_first->count()) submit.first_seed = first_seed;
      return run_submit(conn, submit);
    }
    if (s_list->parsed()) return run_list(conn, list);
    if (s_show->parsed()) {
      if (show_b.empty()) show.id = show_a;
      else show.kind = show_a, show.id = show_b;
      return run_show(conn, show);
    }
    if (s_cancel->parsed()) return run_cancel(conn, cancel);
    if (s_watch->parsed()) return run_watch(conn, watch);
    if (s_table->parsed()) return run_table(conn, table);
    if (s_export->parsed()) return run_export(conn, exp);
    if (s_plot->parsed()) return run_plot(conn, plot);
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
