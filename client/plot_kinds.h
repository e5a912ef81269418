// `granlab plot KIND`: the picture kinds and how each is made from rows.
// Fetching the rows (server or file) is the command's job (commands.cc);
// this is shared with the tests, which draw every kind from a real run.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "client/gnuplot.h"
#include "client/plot_packing.h"
#include "client/plot_rows.h"
#include "client/plot_sweep.h"

namespace granlab::plot {

struct PlotRequest {
  std::string kind;
  std::vector<long long> states;       // angles, rose: which states
  std::optional<long long> state;      // packing: which snapshot (state index)
  PackingOptions packing;
  std::optional<std::pair<int, int>> size;  // pixels; default per kind
  std::vector<Format> formats = {Format::kPng, Format::kSvg};
};

// Every kind, with a one-line description, in the order of the README.
struct KindInfo {
  const char* name;
  bool sweep;  // needs a sweep (else a job or a run file)
  const char* what;
};
const std::vector<KindInfo>& plot_kinds();
const KindInfo* find_kind(const std::string& name);
std::string kind_list();  // "packing, loops, ..." for messages

// The snapshot the packing picture shows: `state` if given (an error lists
// the states that have one), else the last cycle's final loading state.
Result<const SnapshotRecord*> pick_snapshot(const std::vector<SnapshotRecord>& snaps, std::optional<long long> state);

// Builds and renders a job kind (everything but sweep-*) to base.png/.svg;
// returns the files written.
Result<std::vector<std::string>> render_job_plot(const PlotRequest& req, const JobRows& rows, const std::string& base);
Result<std::vector<std::string>> render_sweep_plot(const PlotRequest& req, const std::vector<SweepJob>& jobs,
                                                   const std::string& base);

}  // namespace granlab::plot
