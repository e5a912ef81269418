// The CLI's commands. main.cc fills these option structs from the command
// line (CLI11) and calls run_*; the functions talk to the server and return
// the process exit code (see status_map.h). They throw UsageError (exit 2)
// for bad values and CommandError for failed calls.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "client/config.h"
#include "client/study.h"

namespace granlab::cli {

struct SubmitOptions {
  std::string name;
  std::optional<std::string> mu, delta, angularity, rotation, cycles;
  std::optional<std::string> seeds, first_seed;
  std::string scene_file;
  std::vector<std::string> sets;
  std::string sweep_file;
  bool dry_run = false;
  bool watch = false;
  bool quiet = false;
};

struct ListOptions {
  bool all_users = false;
  std::string format = "text";
};

struct ShowOptions {
  std::string kind;  // "sweep", "job" or "" (try both)
  std::string id;
  std::string format = "text";
};

struct CancelOptions {
  std::string sweep;  // positional
  std::string job;    // --job
};

struct WatchOptions {
  std::string sweep;
  bool plain = false;  // plain lines even on a terminal
};

struct TableOptions {
  std::string table;  // mohr | bulk | cycles | states
  std::string sweep, job;
  std::string format = "text";
  std::string out;
};

struct ExportOptions {
  std::string sweep;
  std::string format = "csv";
  std::string out;
  // Snapshots for ParaView / OVITO (export_files.h): one job's, from the
  // server or a `granlab-worker run --json` file.
  std::string job, run_file;
  std::string vtk_dir, lammps_dir;
  std::string states;  // comma-separated state indices; empty: every snapshot
};

struct PlotOptions {
  std::string kind;                 // see client/plot_kinds.h
  std::string sweep, job;
  std::vector<std::string> run_files;  // exactly one source: a sweep, a job or run files
  std::string out;                  // base name; default KIND-jobN / KIND-sweepN / KIND-<file stem>
  std::string size;                 // WIDTHxHEIGHT pixels
  std::string states;               // angles, rose: comma-separated state indices
  std::string state;                // packing: the snapshot's state index
  std::string colour = "size";      // packing: size | coordination
  bool forces = false;              // packing: force chains
  std::string format = "png,svg";
};

int run_submit(const Connection& c, const SubmitOptions& o);
int run_list(const Connection& c, const ListOptions& o);
int run_show(const Connection& c, const ShowOptions& o);
int run_cancel(const Connection& c, const CancelOptions& o);
int run_watch(const Connection& c, const WatchOptions& o);
int run_table(const Connection& c, const TableOptions& o);
int run_export(const Connection& c, const ExportOptions& o);
// The --vtk / --lammps half of run_export (export_snapshots.cc).
int run_export_snapshots(const Connection& c, const ExportOptions& o);
// Needs no server with --run FILE (the connection is then not used).
int run_plot(const Connection& c, const PlotOptions& o);
// `study accuracy`: on the server (one sweep per setting) or, with o.local, here.
int run_study_accuracy(const Connection& c, const StudyOptions& o);

// "0.1.0 (git describe)" of this build.
std::string client_version();
// Every scene key with default, unit and range (for --set and --scene).
std::string scene_fields_help();

}  // namespace granlab::cli
