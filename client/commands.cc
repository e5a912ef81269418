// The CLI's commands on the server: submit, list, show, cancel, table,
// export. The gRPC wrapper is rpc_client.cc; watch, study on the server and
// plot fetching have their own files (watch.cc, study_server.cc,
// plot_fetch.cc).
#include "client/commands.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "client/args.h"
#include "client/progress.h"
#include "client/rpc_client.h"
#include "client/status_map.h"
#include "client/sweep_input.h"
#include "client/table_format.h"
#include "client/watch.h"
#include "proto/plain_json.h"
#include "dem/scene.h"
#include "common/version.h"

namespace granlab::cli {
namespace {

namespace pb = granlab::v1;
using nlohmann::json;

// Writes `text` to `out` (a file) or stdout.
void emit(const std::string& text, const std::string& out, const std::string& what) {
  if (out.empty() || out == "-") {
    std::cout << text << std::flush;
    return;
  }
  std::ofstream f(out, std::ios::binary | std::ios::trunc);
  if (!f) throw UsageError("--out: cannot write '" + out + "'");
  f << text;
  f.close();
  if (!f) throw CommandError(kExitServerError, "writing '" + out + "' failed");
  std::cerr << "wrote " << what << " to " << out << "\n";
}

std::string spec_axes(const pb::SweepSpec& s) {
  const json base = s.base_scene_json().empty() ? json::object() : json::parse(s.base_scene_json(), nullptr, false);
  const json defaults = Scene{}.to_json();
  auto shown = [](const json& v) { return v.is_boolean() ? std::string(v.get<bool>() ? "on" : "off") : v.dump(); };
  auto fixed = [&](const char* key) {
    if (base.is_object() && base.contains(key)) return shown(base[key]) + "  (base scene)";
    return (defaults.contains(key) ? shown(defaults[key]) : std::string("?")) + "  (default)";
  };
  auto list = [](const auto& vals, const std::string& if_empty) {
    std::vector<double> v(vals.begin(), vals.end());
    std::string o;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (v.size() > 6 && i == 3) {
        o += ", ...";
        i = v.size() - 2;
        continue;
      }
      o += (i ? ", " : "") + format_double(v[i]);
    }
    return v.empty() ? if_empty : o + (v.size() > 1 ? "  (" + std::to_string(v.size()) + " values)" : "");
  };
  std::string rot;
  for (int i = 0; i < s.rotation_size(); ++i) rot += std::string(i ? ", " : "") + (s.rotation(i) ? "on" : "off");
  std::ostringstream o;
  o << "  mu           " << list(s.mu(), fixed("mu")) << "\n";
  o << "  delta        " << list(s.polydispersity(), fixed("polydispersity")) << "\n";
  o << "  angularity   " << list(s.angularity(), fixed("angularity")) << "\n";
  o << "  rotation     " << (rot.empty() ? fixed("rotation") : rot) << "\n";
  const long long first = s.first_seed() > 0 ? s.first_seed() : 1;
  o << "  seeds        " << s.seeds() << " (" << first << ".." << first + s.seeds() - 1 << ")\n";
  o << "  cycles       " << (s.until_stationary() ? std::string("until stationary") : std::to_string(s.cycles()))
    << "\n";
  o << "  base scene   " << (s.base_scene_json().empty() ? std::string("defaults") : s.base_scene_json()) << "\n";
  return o.str();
}

// ------------------------------------------------------------------- show

std::string non_default_scene(const std::string& scene_json) {
  const json j = json::parse(scene_json, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return scene_json;
  const json d = Scene{}.to_json();
  json diff = json::object();
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!d.contains(it.key()) || d[it.key()] != it.value()) diff[it.key()] = it.value();
  return diff.dump();
}

void print_sweep(Client& client, const pb::Sweep& s) {
  std::cout << "sweep " << s.id() << (s.name().empty() ? "" : "  \"" + s.name() + "\"") << "\n";
  std::cout << "  owner        " << (s.owner().empty() ? "-" : s.owner()) << "\n";
  std::cout << "  created      " << (s.created_at().empty() ? "-" : s.created_at()) << "\n";
  std::cout << "  jobs         " << s.jobs() << ": " << s.done() << " done, " << s.running() << " running, "
            << s.queued() << " queued, " << s.failed() << " failed, " << s.cancelled() << " cancelled\n";
  if (s.has_spec()) std::cout << spec_axes(s.spec());

  const std::vector<pb::Job> jobs = client.list_jobs(s.id());
  if (jobs.empty()) return;
  // Jobs are keyed by physics version; a sweep shares results across builds.
  std::map<std::string, int> physics, builds;
  for (const auto& j : jobs) {
    ++physics[j.physics_version().empty() ? "-" : j.physics_version()];
    if (!j.worker_build().empty()) ++builds[j.worker_build()];
  }
  auto counted = [](const std::map<std::string, int>& m) {
    std::string out;
    for (const auto& [k, n] : m) out += (out.empty() ? "" : ", ") + k + " (" + std::to_string(n) + ")";
    return out.empty() ? std::string("-") : out;
  };
  std::cout << "  physics      " << counted(physics) << "\n";
  std::cout << "  run by build " << counted(builds) << "\n";
  TextTable t;
  t.columns = {"job", "status", "mu", "delta", "beta", "rotation", "seed", "cycle", "states", "wall", "worker", "error"};
  for (const auto& j : jobs) {
    const json sc = json::parse(j.scene_json(), nullptr, false);
    auto num = [&](const char* k) {
      return (!sc.is_discarded() && sc.contains(k) && sc[k].is_number()) ? format_double(sc[k].get<double>())
                                                                         : std::string("-");
    };
    std::string rot = "-";
    if (!sc.is_discarded() && sc.contains("rotation") && sc["rotation"].is_boolean())
      rot = sc["rotation"].get<bool>() ? "on" : "off";
    std::string cycle = std::to_string(j.cycle());
    if (j.cycles_planned() > 0) cycle += "/" + std::to_string(j.cycles_planned());
    t.rows.push_back({std::to_string(j.id()), job_state_name(state_of(j.status())), num("mu"), num("polydispersity"),
                      num("angularity"), rot, std::to_string(j.seed()), cycle, std::to_string(j.states_done()),
                      j.wall_s() > 0 ? format_duration(j.wall_s()) : "-",
                      j.worker_host().empty() ? "-" : j.worker_host(), first_line(j.error(), 60)});
  }
  std::cout << "\n" << format_text(t);
}

void print_job(const pb::Job& j) {
  const JobView v = view_of(j);
  std::cout << "job " << j.id() << "  (sweep " << j.sweep_id() << ")  " << job_state_name(v.state) << "\n";
  if (!v.params.empty()) std::cout << "  parameters   " << v.params << "\n";
  std::ostringstream prog;
  if (v.state == JobState::kQueued && j.states_done() == 0) prog << "not started yet";
  else if (j.cycles_planned() > 0) prog << "cycle " << j.cycle() << " of " << j.cycles_planned();
  else prog << "cycle " << j.cycle();
  if (j.states_done() > 0 || v.state != JobState::kQueued) prog << ", " << j.states_done() << " states";
  if (j.states_done() > 0) {
    char buf[96];
    auto clean = [](double x) { return std::fabs(x) < 1e-12 ? 0.0 : x; };  // no "-1.2e-16" for zero
    std::snprintf(buf, sizeof buf, ", last state eps_yy %.5g, sigma_yy %.5g MPa", clean(j.eps_yy()),
                  clean(j.sigma_yy_mpa()));
    prog << buf;
  }
  if (v.state == JobState::kRunning) prog << ", " << eta_text(j.eta_s());
  std::cout << "  progress     " << prog.str() << "\n";
  std::cout << "  wall time    " << (j.wall_s() > 0 ? format_duration(j.wall_s()) : "-") << "\n";
  std::cout << "  attempts     " << j.attempts() << "\n";
  std::cout << "  worker       " << (j.worker_host().empty() ? "-" : j.worker_host()) << "\n";
  std::cout << "  physics      " << (j.physics_version().empty() ? "-" : j.physics_version()) << "\n";
  std::cout << "  builds       queued by " << (j.code_version().empty() ? "-" : j.code_version()) << ", run by "
            << (j.worker_build().empty() ? "-" : j.worker_build()) << "\n";
  std::cout << "  scene hash   " << (j.scene_hash().empty() ? "-" : j.scene_hash()) << "\n";
  std::cout << "  scene        " << non_default_scene(j.scene_json()) << "  (keys that differ from the defaults)\n";
  if (!j.error().empty()) std::cout << "  error        " << j.error() << "\n";
  if (v.state == JobState::kDone)
    std::cout << "  results      granlab table cycles --job " << j.id() << "   granlab table states --job " << j.id()
              << "\n";
}

}  // namespace

// ------------------------------------------------------------------ submit

int run_submit(const Connection& c, const SubmitOptions& o) {
  SweepInput in;
  if (!o.sweep_file.empty()) {
    const std::string label = "--sweep " + o.sweep_file;
    in = sweep_from_json(read_json_file("--sweep", o.sweep_file), label);
  }
  if (!o.scene_file.empty()) {
    const json scene = read_json_file("--scene", o.scene_file);
    if (!scene.is_object()) throw UsageError("--scene: '" + o.scene_file + "' must hold a JSON object of scene keys");
    merge_scene(in.base_scene, scene);
    for (auto it = scene.begin(); it != scene.end(); ++it)
      in.source["scene:" + it.key()] = "--scene " + o.scene_file + " (key " + it.key() + ")";
  }
  for (const std::string& s : o.sets) {
    auto [key, value] = parse_set("--set", s);
    in.base_scene[key] = value;
    in.source["scene:" + key] = "--set " + s;
  }
  auto axis_opt = [&](const std::optional<std::string>& v, const char* opt, const char* field,
                      std::vector<double>& dst) {
    if (!v) return;
    dst = parse_values(opt, *v);
    in.source[field] = opt;
  };
  if (!o.name.empty()) in.name = o.name, in.source["name"] = "--name";
  axis_opt(o.mu, "--mu", "mu", in.mu);
  axis_opt(o.delta, "--delta", "polydispersity", in.polydispersity);
  axis_opt(o.angularity, "--angularity", "angularity", in.angularity);
  if (o.rotation) in.rotation = parse_rotation("--rotation", *o.rotation), in.source["rotation"] = "--rotation";
  if (o.cycles) in.cycles = parse_cycles("--cycles", *o.cycles), in.source["cycles"] = "--cycles";
  if (o.seeds) {
    std::int64_t n = 0;
    if (!parse_int64(*o.seeds, n) || n < 1 || n > 1000)
      throw UsageError("--seeds: '" + *o.seeds + "' is not a number of seeds in [1, 1000]");
    in.seeds = n, in.source["seeds"] = "--seeds";
  }
  if (o.first_seed) {
    std::int64_t n = 0;
    if (!parse_int64(*o.first_seed, n) || n < 1)
      throw UsageError("--first-seed: '" + *o.first_seed + "' is not a positive integer");
    in.first_seed = n, in.source["first_seed"] = "--first-seed";
  }
  validate_locally(in);

  if (o.dry_run) {
    std::cout << "sweep (not submitted: --dry-run)\n" << describe(in);
    std::cout << "\nas a --sweep file:\n" << sweep_to_json(in).dump(2) << "\n";
    return kExitOk;
  }

  Client client(c);
  pb::SubmitSweepRequest req;
  *req.mutable_spec() = to_spec(in);
  pb::SubmitSweepResponse resp;
  client.check(client.stub().SubmitSweep(client.unary().get(), req, &resp));
  if (o.quiet) {
    std::cout << resp.sweep_id() << "\n";
  } else {
    const int fresh = resp.jobs() - resp.known();
    std::cout << "submitted sweep " << resp.sweep_id() << ": " << resp.jobs() << (resp.jobs() == 1 ? " job" : " jobs");
    if (resp.known() == 0) std::cout << " (all new)\n";
    else if (fresh == 0) std::cout << " (all already known from earlier sweeps: reused, not run again)\n";
    else std::cout << " (" << fresh << " new, " << resp.known() << " already known from earlier sweeps and reused)\n";
    if (!o.watch) {
      std::cout << "  follow it:    granlab watch " << resp.sweep_id() << "\n";
      std::cout << "  results:      granlab table mohr --sweep " << resp.sweep_id() << "\n";
    }
  }
  if (o.watch) return watch_sweep(client, resp.sweep_id(), false);
  return kExitOk;
}

// -------------------------------------------------------------------- list

int run_list(const Connection& c, const ListOptions& o) {
  const Format fmt = parse_format("--format", o.format);
  Client client(c);
  pb::ListSweepsRequest req;
  req.set_all_users(o.all_users);
  std::vector<pb::Sweep> sweeps;
  client.check(for_each_page<pb::ListSweepsResponse>(
      req,
      [&](const pb::ListSweepsRequest& q, pb::ListSweepsResponse& r) {
        return client.stub().ListSweeps(client.unary().get(), q, &r);
      },
      [&](const pb::ListSweepsResponse& r) { sweeps.insert(sweeps.end(), r.sweeps().begin(), r.sweeps().end()); }));
  TextTable t;
  t.columns = {"id", "name", "owner", "jobs", "queued", "running", "done", "failed", "cancelled", "created"};
  for (const auto& s : sweeps)
    t.rows.push_back({std::to_string(s.id()), s.name().empty() && fmt == Format::kText ? "-" : s.name(), s.owner(),
                      std::to_string(s.jobs()), std::to_string(s.queued()), std::to_string(s.running()),
                      std::to_string(s.done()), std::to_string(s.failed()), std::to_string(s.cancelled()),
                      s.created_at()});
  if (fmt == Format::kText && t.rows.empty()) {
    std::cout << "no sweeps" << (o.all_users ? "" : " of yours") << " yet; start one with e.g.\n"
              << "  granlab submit --mu 0.1:0.5:0.1 --seeds 3\n";
    return kExitOk;
  }
  std::cout << render(t, fmt);
  return kExitOk;
}

// -------------------------------------------------------------------- show

int run_show(const Connection& c, const ShowOptions& o) {
  if (!o.kind.empty() && o.kind != "sweep" && o.kind != "job")
    throw UsageError("show: '" + o.kind + "' is neither 'sweep' nor 'job' (usage: granlab show [sweep|job] ID)");
  const std::int64_t id = parse_id(o.kind.empty() ? "show" : "show " + o.kind, o.id);
  const Format fmt = parse_format("--format", o.format);
  if (fmt == Format::kCsv) throw UsageError("--format: show prints text or json");
  Client client(c);
  auto try_sweep = [&](pb::Sweep& out) {
    pb::GetSweepRequest req;
    req.set_sweep_id(id);
    return client.stub().GetSweep(client.unary().get(), req, &out);
  };
  auto try_job = [&](pb::Job& out) {
    pb::GetJobRequest req;
    req.set_job_id(id);
    return client.stub().GetJob(client.unary().get(), req, &out);
  };
  pb::Sweep sweep;
  pb::Job job;
  bool have_sweep = false, have_job = false;
  if (o.kind != "job") {
    const grpc::Status st = try_sweep(sweep);
    if (st.ok()) have_sweep = true;
    else if (st.error_code() != grpc::StatusCode::NOT_FOUND || o.kind == "sweep") client.check(st);
  }
  if (o.kind == "job" || (o.kind.empty())) {
    const grpc::Status st = try_job(job);
    if (st.ok()) have_job = true;
    else if (st.error_code() != grpc::StatusCode::NOT_FOUND || o.kind == "job") client.check(st);
  }
  if (!have_sweep && !have_job)
    throw CommandError(kExitServerError, "no sweep or job " + std::to_string(id) + " (see: granlab list)");
  if (fmt == Format::kJson) {
    if (have_sweep) {
      json j = granlab::v1::plain_json(sweep);
      json jobs = json::array();
      for (const auto& jb : client.list_jobs(id)) jobs.push_back(granlab::v1::plain_json(jb));
      j["job_list"] = jobs;
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << granlab::v1::plain_json(job).dump(2) << "\n";
    }
    return kExitOk;
  }
  if (have_sweep) {
    print_sweep(client, sweep);
    if (have_job && o.kind.empty())
      std::cout << "\n(there is also a job " << id << ": granlab show job " << id << ")\n";
  } else {
    print_job(job);
  }
  return kExitOk;
}

// ------------------------------------------------------------------ cancel

int run_cancel(const Connection& c, const CancelOptions& o) {
  if (o.sweep.empty() && o.job.empty()) throw UsageError("cancel: give a SWEEP id, or --job ID");
  pb::CancelRequest req;
  std::string what;
  std::int64_t in_sweep = 0;
  if (!o.job.empty()) {
    req.set_job_id(parse_id("--job", o.job));
    what = "job " + o.job;
    if (!o.sweep.empty()) in_sweep = parse_id("cancel SWEEP", o.sweep);
  } else {
    req.set_sweep_id(parse_id("cancel SWEEP", o.sweep));
    what = "sweep " + o.sweep;
  }
  Client client(c);
  if (in_sweep) {  // "cancel 3 --job 17": make sure 17 is one of sweep 3's jobs
    bool found = false;
    for (const auto& j : client.list_jobs(in_sweep)) found |= j.id() == req.job_id();
    if (!found)
      throw CommandError(kExitServerError, "job " + o.job + " is not part of sweep " + o.sweep +
                                               " (see: granlab show sweep " + o.sweep + ")");
  }
  pb::CancelResponse resp;
  client.check(client.stub().Cancel(client.unary().get(), req, &resp));
  if (!o.job.empty()) {
    if (resp.cancelled() == 0) std::cout << "nothing to cancel: " << what << " is not queued or running\n";
    else std::cout << "cancelled " << what << "\n";
  } else if (resp.cancelled() == 0) {
    std::cout << "nothing to cancel in " << what << ": no job is queued or running\n";
  } else {
    std::cout << "cancelled " << resp.cancelled() << (resp.cancelled() == 1 ? " job" : " jobs") << " of " << what
              << " (finished jobs keep their results)\n";
  }
  return kExitOk;
}

// ------------------------------------------------------------------- table

int run_table(const Connection& c, const TableOptions& o) {
  static const std::set<std::string> kTables = {"mohr", "bulk", "cycles", "states"};
  if (!kTables.count(o.table))
    throw UsageError("table: '" + o.table + "' is not one of mohr, bulk, cycles, states");
  const Format fmt = parse_format("--format", o.format);
  std::int64_t sweep = 0, job = 0;
  if (!o.sweep.empty()) sweep = parse_id("--sweep", o.sweep);
  if (!o.job.empty()) job = parse_id("--job", o.job);
  if (o.table == "mohr" || o.table == "bulk") {
    if (job) throw UsageError("--job: the " + o.table + " table is per sweep; use --sweep ID");
    if (!sweep) throw UsageError("table " + o.table + ": --sweep ID is required");
  } else {
    if (sweep && job) throw UsageError("table " + o.table + ": give --sweep ID or --job ID, not both");
    if (!sweep && !job) throw UsageError("table " + o.table + ": --sweep ID or --job ID is required");
  }
  Client client(c);
  const double timeout = std::max(c.timeout_s, 300.0);
  const TextTable t = from_pb(client.get_table(o.table, sweep, job, timeout));
  if (t.rows.empty() && fmt == Format::kText) {
    std::cout << format_text(humanize(t));
    std::cerr << "(no rows yet" << (o.table == "mohr" || o.table == "bulk" ? ": no job of the sweep has finished" : "")
              << ")\n";
    return kExitOk;
  }
  emit(render(t, fmt), o.out, std::to_string(t.rows.size()) + " rows");
  return kExitOk;
}

// ------------------------------------------------------------------ export

int run_export(const Connection& c, const ExportOptions& o) {
  if (!o.vtk_dir.empty() || !o.lammps_dir.empty()) return run_export_snapshots(c, o);
  if (!o.job.empty() || !o.run_file.empty())
    throw UsageError("export --job/--run: exports snapshots; give --vtk DIR and/or --lammps DIR");
  if (!o.states.empty()) throw UsageError("export --states: chooses snapshots; give --vtk DIR and/or --lammps DIR");
  if (o.sweep.empty()) throw UsageError("export: give --sweep ID (rows), or --job ID / --run FILE with --vtk or --lammps");
  const std::int64_t sweep = parse_id("--sweep", o.sweep);
  const Format fmt = parse_format("--format", o.format);
  if (fmt == Format::kText) throw UsageError("--format: export writes csv or json");
  Client client(c);
  const double timeout = std::max(c.timeout_s, 600.0);
  const TextTable states = from_pb(client.get_table("states", sweep, 0, timeout));
  const TextTable cycles = from_pb(client.get_table("cycles", sweep, 0, timeout));
  const std::string what = std::to_string(states.rows.size()) + " state rows and " +
                           std::to_string(cycles.rows.size()) + " cycle rows";
  if (fmt == Format::kJson) {
    json j = json::object();
    j["sweep_id"] = sweep;
    j["states"] = format_json(states);
    j["cycles"] = format_json(cycles);
    emit(j.dump(1) + "\n", o.out, what);
    return kExitOk;
  }
  // CSV: one long table, "row" = state | cycle, over the union of both column sets.
  TextTable all;
  all.columns = {"row"};
  std::map<std::string, std::size_t> at;
  for (const TextTable* t : {&states, &cycles})
    for (const auto& col : t->columns)
      if (!at.count(col)) at[col] = all.columns.size(), all.columns.push_back(col);
  auto add = [&](const TextTable& t, const char* kind) {
    for (const auto& r : t.rows) {
      std::vector<std::string> row(all.columns.size());
      row[0] = kind;
      for (std::size_t i = 0; i < t.columns.size() && i < r.size(); ++i) row[at[t.columns[i]]] = r[i];
      all.rows.push_back(std::move(row));
    }
  };
  add(states, "state");
  add(cycles, "cycle");
  emit(format_csv(all), o.out, what);
  return kExitOk;
}

std::string client_version() { return granlab::version_text("granlab"); }

std::string scene_fields_help() { return Scene::help(); }

}  // namespace granlab::cli
