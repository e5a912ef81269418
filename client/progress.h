// Progress display for `granlab watch`: bars, durations, one line per job and
// a summary line per sweep. Pure functions of plain structs (no gRPC), so the
// layout is unit tested; commands.cc fills the structs from WatchEvents.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/job_state.h"

namespace granlab::cli {

// The job states and their names are the server's (common/job_state.h).
using granlab::JobState;
using granlab::job_state_name;

struct JobView {
  std::int64_t id = 0;
  JobState state = JobState::kUnknown;
  int cycle = 0;           // current or last cycle (1-based; 0 = not started)
  int cycles_planned = 0;  // fixed count, or the cap when until_stationary
  std::int64_t states_done = 0;
  double eta_s = -1;   // server's estimate, < 0 unknown
  double wall_s = 0;   // wall time so far (or total when finished)
  std::string kind;    // jobs of one kind cost about the same: rotation, disks or clumps, box (job_kind)
  std::string params;  // "mu=0.1 delta=0.5 beta=0 rot=off seed=1"
  std::vector<std::pair<std::string, std::string>> param_list;  // the same, as (name, value)
  std::string error;
};

struct SweepView {
  std::int64_t id = 0;
  std::string name;
  int jobs = 0, queued = 0, running = 0, done = 0, failed = 0, cancelled = 0;
  bool finished() const { return jobs > 0 && queued == 0 && running == 0; }
};

// What makes jobs cost about the same: "rot=on clumps=no box=50x100" ("" if unparsable).
std::string job_kind(const std::string& scene_json);
// "mu=0.1 delta=0.5 beta=0 rot=off seed=1" from a job's scene JSON ("" if unparsable).
std::string job_params_label(const std::string& scene_json);
std::vector<std::pair<std::string, std::string>> job_params(const std::string& scene_json);
// Sets each job's `params` to the parameters that differ between the jobs
// (all of them when nothing differs), so a watch line shows what matters.
void label_varying_params(std::vector<JobView>& jobs);

// "[#######-------]" with `width` characters between the brackets.
std::string render_bar(double fraction, int width);
// "42s", "3m05s", "2h05m", "3d04h"; "?" for negative (unknown).
std::string format_duration(double seconds);

// 0..1: done = 1; running from the server's ETA when known, else from cycles.
double job_fraction(const JobView& j);
// Sweep fraction: finished jobs plus the running jobs' fractions, over all jobs.
double sweep_fraction(const SweepView& s, const std::vector<JobView>& jobs);
// "ETA 3m05s", or "estimating" while there is no figure (seconds < 0).
std::string eta_text(double seconds);

// Seconds until the sweep ends, or < 0 when it cannot be estimated yet: the
// work left (each running job's own ETA, plus each queued job at the mean
// duration of the finished ones) divided by the workers (the jobs now
// running), and at least the longest running job's ETA. Unknown while a
// running job has no ETA, or while jobs are queued and none has finished.
double sweep_eta(const SweepView& s, const std::vector<JobView>& jobs);

// `params_width` pads the parameters (shown after the state) so columns align.
std::string render_job_line(const JobView& j, int bar_width, int params_width = 0);
std::string render_sweep_line(const SweepView& s, const std::vector<JobView>& jobs, int bar_width);

// The lines of one redraw: the sweep line, then job lines (at most
// `max_job_lines`; running and failed jobs first, then by id, with a
// "... N more" line for the rest). Each line is cut to `columns` characters.
std::vector<std::string> render_watch_frame(const SweepView& s, const std::vector<JobView>& jobs, int max_job_lines,
                                            int columns);

// Cut a line to `columns` display characters (adds "…" when cut).
std::string fit_width(const std::string& line, int columns);

}  // namespace granlab::cli
