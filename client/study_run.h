// Runs study settings on this machine: one `granlab-worker run SCENE --json`
// process per setting, up to `jobs` at once, with a progress line per start
// and finish. Outputs are kept under DIR/runs/ named by the scene hash, so a
// repeated or interrupted study reuses every run that already finished (the
// hash covers every scene key, so a cached run is the same computation).
#pragma once

#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "client/study_grid.h"
#include "client/study_metrics.h"

namespace granlab::cli {

struct LocalRunOptions {
  std::filesystem::path worker;  // granlab-worker executable
  std::filesystem::path dir;     // study output directory (runs/ goes inside)
  int jobs = 1;                  // processes at once
  bool reuse = true;             // reuse finished runs of the same scene hash
  double max_run_s = 0;          // stop a run after this many seconds (0 = never); it is reported failed
};

// Metrics per setting, in order. A run that fails is returned not ok with the
// last line of its stderr as the error; the others still run.
std::vector<RunMetrics> run_local(const std::vector<StudySetting>& settings, const LocalRunOptions& o,
                                  std::ostream& progress);

// The granlab-worker next to this executable (same build), else "granlab-worker" on PATH.
std::filesystem::path default_worker_path();

}  // namespace granlab::cli
