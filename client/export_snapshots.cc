// `granlab export --job ID | --run FILE --vtk DIR --lammps DIR`: one job's
// snapshots as ParaView and OVITO files (export_files.h). Every snapshot is
// read and checked before a file is written; each directory appears whole
// or not at all.
#include <cmath>
#include <iostream>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "client/args.h"
#include "client/commands.h"
#include "client/export_files.h"
#include "client/plot_rows.h"
#include "client/rpc_client.h"
#include "client/status_map.h"

namespace granlab::cli {

namespace pb = granlab::v1;
using nlohmann::json;

namespace {

struct Source {
  std::string what;  // "job 4" or the file name
  plot::JobRows rows;
};

std::string index_list(const std::vector<std::int64_t>& v) {
  std::string s;
  for (std::size_t k = 0; k < v.size() && k < 40; ++k) s += (k ? ", " : "") + std::to_string(v[k]);
  if (v.size() > 40) s += ", ... (" + std::to_string(v.size()) + " in all)";
  return s;
}

// The states to export: all the snapshots, or those --states names (each
// must have one).
std::vector<std::int64_t> chosen(const std::string& what, const std::vector<std::int64_t>& have, const std::string& states) {
  if (have.empty())
    throw CommandError(kExitServerError, what + " has no snapshot (the worker stores one at the deposit, at each final "
                                                "loading state and at each cycle's end; a job that has not reached its "
                                                "first state has none yet)");
  if (states.empty()) return have;
  const std::set<std::int64_t> known(have.begin(), have.end());
  std::vector<std::int64_t> out;
  for (long long i : parse_index_list("--states", states)) {
    if (!known.count(i))
      throw CommandError(kExitServerError, "--states: " + what + " has no snapshot of state " + std::to_string(i) +
                                               "; its snapshots are of states " + index_list(have));
    out.push_back(i);
  }
  return out;
}

Status add_rows(plot::JobRows& rows, const std::vector<pb::Row>& got, const std::string& where) {
  for (const auto& r : got) {
    if (r.json().empty()) continue;
    json j = json::parse(r.json(), nullptr, false);
    if (j.is_discarded()) return Status::DataLoss(where + ": the server sent a row that is not JSON");
    GL_TRY(plot::add_row(rows, j, where));
  }
  return Status::Ok();
}

Source from_server(const Connection& c, std::int64_t job, const std::string& states) {
  Client client(c);
  const double timeout = std::max(c.timeout_s, 300.0);
  Source src{"job " + std::to_string(job), {}};
  std::vector<std::int64_t> have;
  for (const auto& r : client.get_rows(job, "snapshot", -1, timeout)) have.push_back(r.index());
  const std::vector<std::int64_t> want = chosen(src.what, have, states);
  std::cerr << "granlab: fetching " << want.size() << " snapshot(s) of " << src.what << "\n";
  for (std::size_t k = 0; k < want.size(); ++k) {
    const std::string where = src.what + " snapshot of state " + std::to_string(want[k]);
    for (const char* kind : {"snapshot", "state"})
      if (Status st = add_rows(src.rows, client.get_rows(job, kind, want[k], timeout), where); !st.ok())
        throw CommandError(kExitServerError, st.message());
    if (want.size() > 4 && (k + 1) % 10 == 0) std::cerr << "granlab: " << k + 1 << "/" << want.size() << "\n";
  }
  plot::sort_rows(src.rows);
  return src;
}

Source from_file(const std::string& path, const std::string& states) {
  auto rows = plot::read_run_file(path);
  if (!rows.ok()) throw UsageError("--run: " + rows.status().message());
  Source src{path, std::move(rows).value()};
  std::vector<std::int64_t> have;
  for (const auto& s : src.rows.snapshots) have.push_back(s.index);
  const std::vector<std::int64_t> want = chosen(src.what, have, states);
  const std::set<std::int64_t> keep(want.begin(), want.end());
  std::erase_if(src.rows.snapshots, [&](const SnapshotRecord& s) { return !keep.count(s.index); });
  return src;
}

}  // namespace

int run_export_snapshots(const Connection& c, const ExportOptions& o) {
  if (!o.sweep.empty()) throw UsageError("export --vtk/--lammps: exports one job's snapshots; give --job ID or --run FILE, not --sweep");
  if (o.job.empty() == o.run_file.empty()) throw UsageError("export --vtk/--lammps: give exactly one of --job ID, --run FILE");
  if (!o.out.empty()) throw UsageError("export --out: writes the rows of a sweep; snapshots go to --vtk DIR / --lammps DIR");
  if (!o.vtk_dir.empty() && o.vtk_dir == o.lammps_dir) throw UsageError("export: --vtk and --lammps need two directories");
  const Source src = o.job.empty() ? from_file(o.run_file, o.states) : from_server(c, parse_id("--job", o.job), o.states);

  // The pictured states' strain and stress, by index.
  std::map<std::int64_t, const json*> state_rows;
  for (const json& s : src.rows.states) state_rows[s.value("index", std::int64_t{-1})] = &s;
  std::vector<exporter::Frame> frames;
  for (const SnapshotRecord& s : src.rows.snapshots) {
    if (Status st = exporter::check_exportable(s); !st.ok()) throw CommandError(kExitServerError, src.what + ": " + st.message());
    exporter::Frame f{&s, NAN, NAN};
    if (auto it = state_rows.find(s.index); it != state_rows.end()) {
      f.eps_yy = plot::num(*it->second, "eps_yy");
      f.sigma_yy_mpa = plot::num(*it->second, "sigma_yy_mpa");
    }
    frames.push_back(f);
  }
  auto write = [&](const std::string& dir, const char* option, auto writer, const char* what) {
    std::vector<std::string> files;
    Status st = exporter::write_directory(dir, [&](const std::filesystem::path& tmp) { return writer(frames, tmp, files); });
    if (!st.ok()) throw UsageError(std::string(option) + ": " + st.message());
    std::cerr << "wrote " << files.size() << " files (" << what << ", " << frames.size() << " snapshot(s) of "
              << src.what << ") to " << dir << "\n";
    std::cout << dir << "\n";
  };
  if (!o.vtk_dir.empty()) write(o.vtk_dir, "--vtk", exporter::write_vtk, "VTK PolyData and .pvd series for ParaView");
  if (!o.lammps_dir.empty())
    write(o.lammps_dir, "--lammps", exporter::write_lammps, "LAMMPS dump and dump local for OVITO");
  return kExitOk;
}

}  // namespace granlab::cli
