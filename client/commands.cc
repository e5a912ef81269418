#include "core/version.h"
#include "client/commands.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <chrono>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <thread>

#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "client/args.h"
#include "client/plot_kinds.h"
#include "client/progress.h"
#include "client/status_map.h"
#include "client/sweep_input.h"
#include "client/table_format.h"
#include "core/scene.h"
#include "granlab.grpc.pb.h"

namespace granlab::cli {
namespace {

namespace pb = granlab::v1;
using nlohmann::json;

// ------------------------------------------------------------------ client

bool is_loopback(const std::string& addr) {
  std::string host = addr;
  if (host.rfind("ipv4:", 0) == 0) host = host.substr(5);
  if (host.rfind("ipv6:", 0) == 0) host = host.substr(5);
  if (!host.empty() && host.front() == '[') host = host.substr(1, host.find(']') - 1);
  else if (auto p = host.rfind(':'); p != std::string::npos && host.find(':') == p) host = host.substr(0, p);
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

std::string read_text_file(const std::string& option, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError(option + ": cannot read '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class Client {
 public:
  explicit Client(const Connection& c) : conn_(c) {
    // gRPC's own log lines (handshake errors, ...) would duplicate our
    // messages; GRPC_VERBOSITY set by the user still wins.
    setenv("GRPC_VERBOSITY", "NONE", 0);
    std::shared_ptr<grpc::ChannelCredentials> creds;
    if (c.tls) {
      grpc::SslCredentialsOptions opts;
      if (!c.ca_cert_path.empty()) opts.pem_root_certs = read_text_file("--ca-cert", c.ca_cert_path);
      creds = grpc::SslCredentials(opts);
    } else {
      creds = grpc::InsecureChannelCredentials();
      if (!c.token.empty() && !is_loopback(c.server))
        std::cerr << "granlab: warning: sending the token to " << c.server
                  << " without TLS; use --tls (and --ca-cert FILE) for a remote server\n";
    }
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(INT_MAX);  // tables and exports can be large
    channel_ = grpc::CreateCustomChannel(c.server, creds, args);
    stub_ = pb::Granlab::NewStub(channel_);
  }

  // A context with the token and, for unary calls, the deadline.
  std::unique_ptr<grpc::ClientContext> context(double timeout_s) const {
    auto ctx = std::make_unique<grpc::ClientContext>();
    if (timeout_s > 0)
      ctx->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000)));
    if (!conn_.token.empty()) ctx->AddMetadata("authorization", "Bearer " + conn_.token);
    return ctx;
  }
  std::unique_ptr<grpc::ClientContext> unary() const { return context(conn_.timeout_s); }

  // Throws CommandError with the documented exit code unless st is OK.
  void check(const grpc::Status& st) const {
    if (!st.ok())
      throw CommandError(exit_code_for_grpc(static_cast<int>(st.error_code())),
                         describe_failure(st, conn_.server, conn_.tls));
  }

  pb::Granlab::Stub& stub() { return *stub_; }
  const Connection& conn() const { return conn_; }

  pb::Sweep get_sweep(std::int64_t id) {
    pb::GetSweepRequest req;
    req.set_sweep_id(id);
    pb::Sweep out;
    check(stub_->GetSweep(unary().get(), req, &out));
    return out;
  }
  std::vector<pb::Job> list_jobs(std::int64_t sweep_id) {
    pb::ListJobsRequest req;
    req.set_sweep_id(sweep_id);
    pb::ListJobsResponse out;
    check(stub_->ListJobs(unary().get(), req, &out));
    return {out.jobs().begin(), out.jobs().end()};
  }
  pb::Table get_table(const std::string& table, std::int64_t sweep, std::int64_t job, double timeout_s) {
    pb::GetTableRequest req;
    req.set_table(table);
    req.set_sweep_id(sweep);
    req.set_job_id(job);
    pb::Table out;
    check(stub_->GetTable(context(timeout_s).get(), req, &out));
    return out;
  }
  std::vector<pb::Row> get_rows(std::int64_t job, const std::string& kind, std::int64_t index, double timeout_s) {
    pb::GetRowsRequest req;
    req.set_job_id(job);
    req.set_kind(kind);
    req.set_index(index);
    pb::GetRowsResponse out;
    check(stub_->GetRows(context(timeout_s).get(), req, &out));
    return {out.rows().begin(), out.rows().end()};
  }

 private:
  Connection conn_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<pb::Granlab::Stub> stub_;
};

// ------------------------------------------------------------------ helpers

JobState state_of(pb::JobStatus s) {
  switch (s) {
    case pb::QUEUED: return JobState::kQueued;
    case pb::RUNNING: return JobState::kRunning;
    case pb::DONE: return JobState::kDone;
    case pb::FAILED: return JobState::kFailed;
    case pb::CANCELLED: return JobState::kCancelled;
    default: return JobState::kUnknown;
  }
}

SweepView view_of(const pb::Sweep& s) {
  SweepView v;
  v.id = s.id();
  v.name = s.name();
  v.jobs = s.jobs();
  v.queued = s.queued();
  v.running = s.running();
  v.done = s.done();
  v.failed = s.failed();
  v.cancelled = s.cancelled();
  return v;
}

JobView view_of(const pb::Job& j) {
  JobView v;
  v.id = j.id();
  v.state = state_of(j.status());
  v.cycle = j.cycle();
  v.cycles_planned = j.cycles_planned();
  v.states_done = j.states_done();
  v.eta_s = j.eta_s();
  v.wall_s = j.wall_s();
  v.param_list = job_params(j.scene_json());
  v.params = job_params_label(j.scene_json());
  v.error = j.error();
  return v;
}

TextTable from_pb(const pb::Table& t) {
  TextTable out;
  out.columns.assign(t.columns().begin(), t.columns().end());
  for (const auto& r : t.rows()) out.rows.emplace_back(r.cells().begin(), r.cells().end());
  return out;
}

std::string first_line(const std::string& s, std::size_t max_len = 80) {
  std::string l = s.substr(0, s.find('\n'));
  if (l.size() > max_len) l = l.substr(0, max_len - 3) + "...";
  return l;
}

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

// JSON of a message with proto field names, int64 as numbers (not the
// proto3 mapping's strings) and embedded JSON strings (scene_json,
// base_scene_json) as objects.
json to_plain_json(const google::protobuf::Message& m) {
  std::string s;
  google::protobuf::util::JsonPrintOptions o;
  o.always_print_primitive_fields = true;
  o.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(m, &s, o);
  json j = json::parse(s, nullptr, false);
  static const std::set<std::string> kInt64 = {"id", "sweep_id", "seed", "states_done", "first_seed"};
  static const std::set<std::string> kEmbedded = {"scene_json", "base_scene_json"};
  std::function<void(json&)> fix = [&](json& x) {
    if (!x.is_object()) return;
    for (auto it = x.begin(); it != x.end(); ++it) {
      if (kInt64.count(it.key()) && it->is_string()) {
        std::int64_t v = 0;
        if (parse_int64(it->get<std::string>(), v)) *it = v;
      } else if (kEmbedded.count(it.key()) && it->is_string()) {
        json inner = json::parse(it->get<std::string>(), nullptr, false);
        if (!inner.is_discarded()) *it = inner;
      } else if (it->is_object()) {
        fix(*it);
      }
    }
  };
  fix(j);
  return j;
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

// -------------------------------------------------------------------- watch

struct Terminal {
  bool tty = false;
  int rows = 24, cols = 100;
  void probe() {
    winsize ws{};
    if (tty && ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_row > 0) {
      rows = ws.ws_row;
      cols = ws.ws_col;
    }
  }
};

std::string clock_now() {
  const std::time_t t = std::time(nullptr);
  char buf[16];
  std::strftime(buf, sizeof buf, "%H:%M:%S", std::localtime(&t));
  return buf;
}

class WatchDisplay {
 public:
  explicit WatchDisplay(bool tty) { term_.tty = tty; }

  void set_sweep(const pb::Sweep& s) {
    const SweepView v = view_of(s);
    const std::string name = v.name.empty() ? sweep_.name : v.name;  // keep a name once known
    sweep_ = v;
    sweep_.name = name;
  }
  void set_job(const pb::Job& j) {
    JobView v = view_of(j);
    auto it = jobs_.find(v.id);
    if (it != jobs_.end() && v.param_list.empty()) v.param_list = it->second.param_list, v.params = it->second.params;
    jobs_[v.id] = v;
  }
  void set_note(std::string note) { note_ = std::move(note); }

  void draw() {
    std::vector<JobView> jobs;
    for (const auto& [id, j] : jobs_) jobs.push_back(j);
    label_varying_params(jobs);
    if (term_.tty) draw_tty(jobs);
    else draw_plain(jobs);
  }

  // Final lines (after the last frame).
  void finish() {
    if (!term_.tty) {
      std::vector<JobView> jobs;
      for (const auto& [id, j] : jobs_) jobs.push_back(j);
      label_varying_params(jobs);
      draw_plain(jobs);
    }
  }

  const SweepView& sweep() const { return sweep_; }
  const std::map<std::int64_t, JobView>& jobs() const { return jobs_; }

 private:
  void draw_tty(const std::vector<JobView>& jobs) {
    term_.probe();
    std::vector<std::string> lines = render_watch_frame(sweep_, jobs, std::max(term_.rows - 3, 3), term_.cols - 1);
    if (!note_.empty()) lines.push_back(fit_width(note_, term_.cols - 1));
    std::string out;
    if (last_lines_ > 0) out += "\r\x1b[" + std::to_string(last_lines_) + "A";
    for (const auto& l : lines) out += l + "\x1b[K\n";
    out += "\x1b[J";
    std::fwrite(out.data(), 1, out.size(), stdout);
    std::fflush(stdout);
    last_lines_ = static_cast<int>(lines.size());
  }

  // One line per change of a job's state or cycle, and per change of the totals.
  void draw_plain(const std::vector<JobView>& jobs) {
    int params_width = 0;
    for (const JobView& j : jobs) params_width = std::max(params_width, static_cast<int>(display_width(j.params)));
    for (const JobView& j : jobs) {
      const auto key = std::make_pair(static_cast<int>(j.state), j.cycle);
      auto it = printed_.find(j.id);
      if (it != printed_.end() && it->second == key) continue;
      // A queued job that was never shown is not news (the sweep line counts it).
      if (it == printed_.end() && j.state == JobState::kQueued) continue;
      printed_[j.id] = key;
      std::cout << clock_now() << render_job_line(j, 20, params_width) << "\n";
    }
    const std::string totals = render_sweep_line(sweep_, jobs, 20);
    // Only counts matter for "changed"; the ETA moves constantly.
    const std::string key = std::to_string(sweep_.queued) + "/" + std::to_string(sweep_.running) + "/" +
                            std::to_string(sweep_.done) + "/" + std::to_string(sweep_.failed) + "/" +
                            std::to_string(sweep_.cancelled);
    if (key != printed_totals_) {
      printed_totals_ = key;
      std::cout << clock_now() << " " << totals << "\n";
    }
    if (!note_.empty() && note_ != printed_note_) {
      std::cerr << clock_now() << " " << note_ << "\n";
      printed_note_ = note_;
    }
    if (note_.empty()) printed_note_.clear();
    std::cout << std::flush;
  }

  Terminal term_;
  SweepView sweep_;
  std::map<std::int64_t, JobView> jobs_;
  std::string note_;
  int last_lines_ = 0;
  std::map<std::int64_t, std::pair<int, int>> printed_;
  std::string printed_totals_, printed_note_;
};

bool transient(grpc::StatusCode c) {
  return c == grpc::StatusCode::UNAVAILABLE || c == grpc::StatusCode::DEADLINE_EXCEEDED ||
         c == grpc::StatusCode::INTERNAL || c == grpc::StatusCode::UNKNOWN || c == grpc::StatusCode::ABORTED ||
         c == grpc::StatusCode::CANCELLED || c == grpc::StatusCode::RESOURCE_EXHAUSTED;
}

int watch_sweep(Client& client, std::int64_t sweep_id, bool plain) {
  const bool tty = !plain && isatty(STDOUT_FILENO) && [] {
    const char* t = std::getenv("TERM");
    return !(t && std::string(t) == "dumb");
  }();
  WatchDisplay display(tty);
  double backoff = 0.5;
  bool use_polling = false;
  bool finished = false;
  bool ever_connected = false;
  auto wait_and_grow = [&](const std::string& why) {
    char note[512];
    std::snprintf(note, sizeof note, "connection lost (%s); reconnecting in %s ...", why.c_str(),
                  format_duration(backoff).c_str());
    display.set_note(note);
    display.draw();
    std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<long long>(backoff * 1000)));
    backoff = std::min(backoff * 2, 5.0);
  };

  while (!finished) {
    // A snapshot first: the stream may carry only changes.
    pb::Sweep sweep;
    std::vector<pb::Job> jobs;
    {
      pb::GetSweepRequest req;
      req.set_sweep_id(sweep_id);
      grpc::Status st = client.stub().GetSweep(client.unary().get(), req, &sweep);
      if (st.ok()) {
        pb::ListJobsRequest lreq;
        lreq.set_sweep_id(sweep_id);
        pb::ListJobsResponse lresp;
        st = client.stub().ListJobs(client.unary().get(), lreq, &lresp);
        jobs.assign(lresp.jobs().begin(), lresp.jobs().end());
      }
      if (!st.ok()) {
        // Before the first contact a dead server is an error; later it is a restart.
        if (!ever_connected || !transient(st.error_code())) client.check(st);
        wait_and_grow(first_line(st.error_message(), 60));
        continue;
      }
    }
    ever_connected = true;
    display.set_note("");
    display.set_sweep(sweep);
    for (const auto& j : jobs) display.set_job(j);
    display.draw();
    if (display.sweep().finished()) break;

    if (use_polling) {
      std::this_thread::sleep_for(std::chrono::seconds(2));
      continue;
    }
    auto ctx = client.context(0);  // a stream: no deadline
    pb::WatchRequest req;
    req.set_sweep_id(sweep_id);
    auto reader = client.stub().Watch(ctx.get(), req);
    pb::WatchEvent ev;
    while (reader->Read(&ev)) {
      backoff = 0.5;
      if (ev.has_sweep()) display.set_sweep(ev.sweep());
      for (const auto& j : ev.jobs()) display.set_job(j);
      display.draw();
      // Trust the event's flag, not the totals: a large sweep's final state
      // may arrive in several events, the last one marked finished.
      if (ev.finished()) {
        finished = true;
        ctx->TryCancel();
        break;
      }
    }
    const grpc::Status st = reader->Finish();
    if (finished) break;
    if (st.ok()) continue;  // the server closed the stream: take a new snapshot and resubscribe
    if (st.error_code() == grpc::StatusCode::UNIMPLEMENTED) {
      use_polling = true;  // an older server: poll instead
      continue;
    }
    if (!transient(st.error_code())) client.check(st);
    wait_and_grow(first_line(st.error_message(), 60));
  }
  display.set_note("");
  display.draw();
  display.finish();

  const SweepView& s = display.sweep();
  std::cout << "sweep " << s.id << " finished: " << s.done << " done, " << s.failed << " failed, " << s.cancelled
            << " cancelled (of " << s.jobs << " jobs)\n";
  if (s.done > 0) std::cout << "results: granlab table mohr --sweep " << s.id << "\n";
  if (s.failed > 0) {
    for (const auto& [id, j] : display.jobs())
      if (j.state == JobState::kFailed) {
        std::cout << "failed: job " << id << (j.error.empty() ? "" : ": " + first_line(j.error)) << "\n";
        break;
      }
    std::cout << "details: granlab show sweep " << s.id << "\n";
    return kExitServerError;
  }
  return kExitOk;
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
  if (v.state == JobState::kRunning) prog << ", ETA " << format_duration(j.eta_s());
  std::cout << "  progress     " << prog.str() << "\n";
  std::cout << "  wall time    " << (j.wall_s() > 0 ? format_duration(j.wall_s()) : "-") << "\n";
  std::cout << "  attempts     " << j.attempts() << "\n";
  std::cout << "  worker       " << (j.worker_host().empty() ? "-" : j.worker_host()) << "\n";
  std::cout << "  code version " << (j.code_version().empty() ? "-" : j.code_version()) << "\n";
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
  pb::ListSweepsResponse resp;
  client.check(client.stub().ListSweeps(client.unary().get(), req, &resp));
  TextTable t;
  t.columns = {"id", "name", "owner", "jobs", "queued", "running", "done", "failed", "cancelled", "created"};
  for (const auto& s : resp.sweeps())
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
      json j = to_plain_json(sweep);
      json jobs = json::array();
      for (const auto& jb : client.list_jobs(id)) jobs.push_back(to_plain_json(jb));
      j["job_list"] = jobs;
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << to_plain_json(job).dump(2) << "\n";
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

// ------------------------------------------------------------------- watch

int run_watch(const Connection& c, const WatchOptions& o) {
  const std::int64_t id = parse_id("watch SWEEP", o.sweep);
  Client client(c);
  return watch_sweep(client, id, o.plain);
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

// ------------------------------------------------------------------ plot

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

std::vector<long long> parse_index_list(const std::string& option, const std::string& text) {
  std::vector<long long> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    long long v = -1;
    try {
      v = std::stoll(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || v < 0) throw UsageError(option + ": '" + item + "' is not a state index (0, 1, 2, ...)");
    out.push_back(v);
  }
  if (out.empty()) throw UsageError(option + ": give at least one state index");
  return out;
}

}  // namespace

int run_plot(const Connection& c, const PlotOptions& o) {
  const plot::KindInfo* kind = plot::find_kind(o.kind);
  if (!kind) throw UsageError("plot KIND: '" + o.kind + "' is not one of " + plot::kind_list());
  const int sources = !o.sweep.empty() + !o.job.empty() + !o.run_file.empty();
  if (sources != 1) throw UsageError("plot: give exactly one of --sweep ID, --job ID, --run FILE");
  if (kind->sweep && o.sweep.empty()) throw UsageError("plot " + o.kind + ": pictures a sweep; give --sweep ID");
  if (!kind->sweep && !o.sweep.empty())
    throw UsageError("plot " + o.kind + ": pictures one job; give --job ID or --run FILE");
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
  {
    std::stringstream ss(o.format);
    std::string f;
    while (std::getline(ss, f, ',')) {
      if (f == "png") req.formats.push_back(plot::Format::kPng);
      else if (f == "svg") req.formats.push_back(plot::Format::kSvg);
      else throw UsageError("--format: '" + f + "' must be png, svg or png,svg");
    }
    if (req.formats.empty()) throw UsageError("--format: give png, svg or png,svg");
  }
  std::string base = o.out;
  Result<std::vector<std::string>> files = std::vector<std::string>{};
  const double timeout = std::max(c.timeout_s, 300.0);
  if (!o.run_file.empty()) {
    auto rows = plot::read_run_file(o.run_file);
    if (!rows.ok()) throw UsageError("--run: " + rows.status().message());
    if (base.empty()) base = o.kind + "-" + std::filesystem::path(o.run_file).stem().string();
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
    std::vector<plot::SweepJob> jobs;
    int skipped = 0;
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

std::string client_version() { return std::string(granlab::kVersion) + " (" + granlab::kGitDescribe + ")"; }

std::string scene_fields_help() { return Scene::help(); }

}  // namespace granlab::cli
