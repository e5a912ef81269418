// `granlab plot`: the request from the options, the rows from the server
// (or a --run file), then plot_job.h / plot_sweep.h draw them.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "client/args.h"
#include "client/commands.h"
#include "client/plot_kinds.h"
#include "client/rpc_client.h"
#include "client/status_map.h"

namespace granlab::cli {

namespace pb = granlab::v1;
using nlohmann::json;

namespace {

// Every row a job picture can use, from the server. Snapshots are large:
// only the one the packing shows is fetched.
plot::JobRows fetch_job_rows(Client& client, std::int64_t job, const plot::PlotRequest& req, double timeout) {
  plot::JobRows rows;
  auto add = [&](const std::vector<pb::Row>& got, const std::string& kind) {
    for (const auto& r : got) {
      if (r.json().empty()) continue;
      json j;
      try {
        j = json::parse(r.json());
      } catch (const json::exception& e) {
        throw CommandError(kExitServerError, "the server sent a " + kind + " row that is not JSON: " + e.what());
      }
      const std::string where = "job " + std::to_string(job) + " " + kind + " " + std::to_string(r.index());
      if (Status st = plot::add_row(rows, j, where); !st.ok()) throw CommandError(kExitServerError, st.message());
    }
  };
  if (req.kind == "packing") {
    // The list first (indices and labels), then the chosen snapshot whole.
    std::vector<SnapshotRecord> heads;
    for (const auto& r : client.get_rows(job, "snapshot", -1, timeout)) {
      SnapshotRecord h;
      h.index = r.index();
      h.cycle = r.cycle();
      h.label = r.label();
      heads.push_back(h);
    }
    auto pick = plot::pick_snapshot(heads, req.state);
    if (!pick.ok()) throw CommandError(kExitServerError, "job " + std::to_string(job) + ": " + pick.status().message());
    add(client.get_rows(job, "snapshot", (*pick)->index, timeout), "snapshot");
  } else {
    add(client.get_rows(job, "state", -1, timeout), "state");
    add(client.get_rows(job, "cycle", -1, timeout), "cycle");
    add(client.get_rows(job, "job", -1, timeout), "job");
  }
  plot::sort_rows(rows);
  return rows;
}

plot::PlotRequest plot_request(const PlotOptions& o) {
  plot::PlotRequest req;
  req.kind = o.kind;
  if (!o.states.empty()) req.states = parse_index_list("--states", o.states);
  if (!o.state.empty()) req.state = parse_index_list("--state", o.state).at(0);
  if (o.colour == "size") req.packing.colour = plot::PackingColour::kSize;
  else if (o.colour == "coordination") req.packing.colour = plot::PackingColour::kCoordination;
  else throw UsageError("--colour: '" + o.colour + "' must be size or coordination");
  req.packing.forces = o.forces;
  if (!o.size.empty()) {
    int w = 0, h = 0;
    char tail = 0;
    if (std::sscanf(o.size.c_str(), "%dx%d%c", &w, &h, &tail) != 2 || w < 16 || h < 16 || w > 20000 || h > 20000)
      throw UsageError("--size: '" + o.size + "' must be WIDTHxHEIGHT in pixels, each 16..20000 (e.g. 800x600)");
    req.size = std::make_pair(w, h);
  }
  req.formats.clear();
  std::stringstream ss(o.format);
  std::string f;
  while (std::getline(ss, f, ',')) {
    if (f == "png") req.formats.push_back(plot::Format::kPng);
    else if (f == "svg") req.formats.push_back(plot::Format::kSvg);
    else throw UsageError("--format: '" + f + "' must be png, svg or png,svg");
  }
  if (req.formats.empty()) throw UsageError("--format: give png, svg or png,svg");
  return req;
}

// The done jobs of a sweep with their cycle and job rows; the others are
// counted in `skipped`.
std::vector<plot::SweepJob> fetch_sweep_jobs(Client& client, std::int64_t sweep, double timeout, int& skipped) {
  std::vector<plot::SweepJob> jobs;
  for (const pb::Job& jb : client.list_jobs(sweep)) {
    if (jb.status() != pb::DONE) {
      ++skipped;
      continue;
    }
    plot::JobRows rows;
    for (const char* k : {"cycle", "job"})
      for (const auto& r : client.get_rows(jb.id(), k, -1, timeout))
        if (Status st = plot::add_row(rows, json::parse(r.json()), "job " + std::to_string(jb.id())); !st.ok())
          throw CommandError(kExitServerError, st.message());
    plot::sort_rows(rows);
    auto sj = plot::sweep_job(json::parse(jb.scene_json()), rows);
    if (!sj.ok()) {
      ++skipped;
      continue;
    }
    jobs.push_back(std::move(sj).value());
  }
  return jobs;
}

// Standalone runs as the jobs of one sweep: each file's scene row says
// which parameters its rows are of.
std::vector<plot::SweepJob> run_files_as_sweep(const std::vector<std::string>& paths) {
  std::vector<plot::SweepJob> jobs;
  for (const std::string& path : paths) {
    auto rows = plot::read_run_file(path);
    if (!rows.ok()) throw UsageError("--run: " + rows.status().message());
    if (!rows->scene)
      throw UsageError("--run: " + path + ": no scene row (the first row of `granlab-worker run --json`), so the "
                                          "parameters of its rows are unknown");
    auto sj = plot::sweep_job(*rows->scene, *rows);
    if (!sj.ok()) throw UsageError("--run: " + path + ": " + sj.status().message());
    jobs.push_back(std::move(sj).value());
  }
  return jobs;
}

}  // namespace

int run_plot(const Connection& c, const PlotOptions& o) {
  const plot::KindInfo* kind = plot::find_kind(o.kind);
  if (!kind) throw UsageError("plot KIND: '" + o.kind + "' is not one of " + plot::kind_list());
  const int sources = !o.sweep.empty() + !o.job.empty() + !o.run_files.empty();
  if (sources != 1) throw UsageError("plot: give exactly one of --sweep ID, --job ID, --run FILE");
  if (kind->sweep && !o.job.empty()) throw UsageError("plot " + o.kind + ": pictures a sweep; give --sweep ID or --run FILE...");
  if (!kind->sweep && !o.sweep.empty())
    throw UsageError("plot " + o.kind + ": pictures one job; give --job ID or --run FILE");
  if (!kind->sweep && o.run_files.size() > 1)
    throw UsageError("plot " + o.kind + ": pictures one job; give one --run FILE");
  const plot::PlotRequest req = plot_request(o);
  std::string base = o.out;
  Result<std::vector<std::string>> files = std::vector<std::string>{};
  const double timeout = std::max(c.timeout_s, 300.0);
  if (!o.run_files.empty() && kind->sweep) {
    if (base.empty()) base = o.kind + "-runs";
    files = plot::render_sweep_plot(req, run_files_as_sweep(o.run_files), base);
  } else if (!o.run_files.empty()) {
    auto rows = plot::read_run_file(o.run_files[0]);
    if (!rows.ok()) throw UsageError("--run: " + rows.status().message());
    if (base.empty()) base = o.kind + "-" + std::filesystem::path(o.run_files[0]).stem().string();
    files = plot::render_job_plot(req, *rows, base);
  } else if (!o.job.empty()) {
    const std::int64_t job = parse_id("--job", o.job);
    Client client(c);
    const plot::JobRows rows = fetch_job_rows(client, job, req, timeout);
    if (base.empty()) base = o.kind + "-job" + std::to_string(job);
    files = plot::render_job_plot(req, rows, base);
  } else {
    const std::int64_t sweep = parse_id("--sweep", o.sweep);
    Client client(c);
    int skipped = 0;
    const std::vector<plot::SweepJob> jobs = fetch_sweep_jobs(client, sweep, timeout, skipped);
    if (skipped) std::cerr << "granlab: " << skipped << " job(s) not done yet or without a cycle: left out\n";
    if (base.empty()) base = o.kind + "-sweep" + std::to_string(sweep);
    files = plot::render_sweep_plot(req, jobs, base);
  }
  if (!files.ok()) {
    const Status& st = files.status();
    const int code = st.code() == StatusCode::kInvalidArgument ? kExitUsage : kExitServerError;
    throw CommandError(code, st.message());
  }
  for (const auto& f : *files) std::cout << f << "\n";
  return kExitOk;
}

}  // namespace granlab::cli
