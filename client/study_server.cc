// `granlab study accuracy`: its runs here (study_run.h) or on the server,
// one sweep of one job per setting.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <thread>

#include "client/args.h"
#include "client/commands.h"
#include "client/rpc_client.h"
#include "client/study_run.h"
#include "client/sweep_input.h"

namespace granlab::cli {

namespace pb = granlab::v1;

namespace {

double cell_number(const pb::Table& t, const pb::Table::Row& row, const std::string& column) {
  for (int c = 0; c < t.columns_size() && c < row.cells_size(); ++c)
    if (t.columns(c) == column) {
      double v = 0;
      return parse_double(row.cells(c), v) ? v : std::nan("");
    }
  return std::nan("");
}

// The study's runs as sweeps of one job each (the server deduplicates runs
// it already has by scene hash), waited for, then read back from the cycles
// and states tables. A worker is one process on one core, so a job's wall
// time is its core-seconds.
std::vector<RunMetrics> run_study_on_server(const Connection& c, const std::vector<StudySetting>& settings) {
  Client client(c);
  std::vector<std::int64_t> sweeps;
  for (const StudySetting& s : settings) {
    SweepInput in;
    in.name = "study accuracy: " + s.axis + " " + s.label;
    in.base_scene = s.scene;
    in.seeds = 1;
    in.first_seed = s.scene.value("seed", std::int64_t{1});
    validate_locally(in);
    pb::SubmitSweepRequest req;
    *req.mutable_spec() = to_spec(in);
    pb::SubmitSweepResponse resp;
    client.check(client.stub().SubmitSweep(client.unary().get(), req, &resp));
    sweeps.push_back(resp.sweep_id());
    std::cerr << "study: submitted sweep " << resp.sweep_id() << " (" << s.axis << " " << s.label << ")"
              << (resp.known() ? ", already known" : "") << "\n";
  }
  std::string last;
  for (;;) {
    int done = 0, open = 0;
    for (std::int64_t id : sweeps) {
      const pb::Sweep sw = client.get_sweep(id);
      open += sw.queued() + sw.running();
      done += sw.done() + sw.failed() + sw.cancelled();
    }
    const std::string line = "study: " + std::to_string(done) + "/" + std::to_string(sweeps.size()) + " runs finished";
    if (line != last) std::cerr << line << "\n", last = line;
    if (open == 0) break;
    std::this_thread::sleep_for(std::chrono::seconds(2));
  }
  std::vector<RunMetrics> out(settings.size());
  for (std::size_t i = 0; i < settings.size(); ++i) {
    RunMetrics& m = out[i];
    const std::vector<pb::Job> jobs = client.list_jobs(sweeps[i]);
    if (jobs.empty() || jobs[0].status() != pb::DONE) {
      m.error = jobs.empty() ? "no job" : "job " + std::to_string(jobs[0].id()) + " did not finish: " + jobs[0].error();
      continue;
    }
    m.wall_s = m.core_s = jobs[0].wall_s();
    const pb::Table cyc = client.get_table("cycles", sweeps[i], 0, 120);
    const pb::Table st = client.get_table("states", sweeps[i], 0, 120);
    for (const auto& row : st.rows()) {
      ++m.states;
      const double steps = cell_number(st, row, "steps");
      if (std::isfinite(steps)) m.steps += static_cast<std::int64_t>(steps);
      for (int k = 0; k < st.columns_size() && k < row.cells_size(); ++k)
        if (st.columns(k) == "converged" && row.cells(k) == "false") ++m.unconverged;
    }
    if (cyc.rows_size() == 0) {
      m.error = "no cycle rows";
      continue;
    }
    const auto& lastc = cyc.rows(cyc.rows_size() - 1);
    m.cycles = static_cast<int>(cell_number(cyc, lastc, "cycle"));
    m.q = {cell_number(cyc, lastc, "mu_m"),         cell_number(cyc, lastc, "k_final_mpa"),
           cell_number(cyc, lastc, "alpha"),        cell_number(cyc, lastc, "coordination"),
           cell_number(cyc, lastc, "porosity"),     cell_number(cyc, lastc, "entropy")};
    m.ok = std::isfinite(m.q[kMuM]) && std::isfinite(m.q[kKFinal]);
    if (!m.ok) m.error = "the last cycle has no Mohr or bulk fit";
  }
  return out;
}

}  // namespace

int run_study_accuracy(const Connection& c, const StudyOptions& o) {
  StudyRunner runner;
  if (o.local) {
    LocalRunOptions lo;
    lo.worker = o.worker.empty() ? default_worker_path() : std::filesystem::path(o.worker);
    lo.dir = o.out_dir;
    lo.jobs = o.jobs > 0 ? o.jobs : std::max(1u, std::thread::hardware_concurrency());
    lo.reuse = !o.no_reuse;
    lo.max_run_s = o.max_run_s;
    runner = [lo](const std::vector<StudySetting>& s) { return run_local(s, lo, std::cerr); };
  } else {
    runner = [&c](const std::vector<StudySetting>& s) { return run_study_on_server(c, s); };
  }
  return run_study(o, runner, std::cout, std::cerr);
}

}  // namespace granlab::cli
