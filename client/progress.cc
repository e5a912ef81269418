#include "client/progress.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include <nlohmann/json.hpp>

#include "client/args.h"
#include "client/table_format.h"

namespace granlab::cli {

std::vector<std::pair<std::string, std::string>> job_params(const std::string& scene_json) {
  std::vector<std::pair<std::string, std::string>> out;
  const nlohmann::json j = nlohmann::json::parse(scene_json, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return out;
  auto num = [&](const char* key, const char* label) {
    if (j.contains(key) && j[key].is_number()) out.emplace_back(label, format_double(j[key].get<double>()));
  };
  num("mu", "mu");
  num("polydispersity", "delta");
  num("angularity", "beta");
  if (j.contains("rotation") && j["rotation"].is_boolean())
    out.emplace_back("rot", j["rotation"].get<bool>() ? "on" : "off");
  if (j.contains("seed") && j["seed"].is_number_integer())
    out.emplace_back("seed", std::to_string(j["seed"].get<std::int64_t>()));
  return out;
}

namespace {
std::string join_params(const std::vector<std::pair<std::string, std::string>>& p,
                        const std::vector<std::string>* only = nullptr) {
  std::string out;
  for (const auto& [k, v] : p) {
    if (only && std::find(only->begin(), only->end(), k) == only->end()) continue;
    if (!out.empty()) out += ' ';
    out += k;
    out += '=';
    out += v;
  }
  return out;
}
}  // namespace

std::string job_kind(const std::string& scene_json) {
  const nlohmann::json j = nlohmann::json::parse(scene_json, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return "";
  auto num = [&](const char* key) { return j.contains(key) && j[key].is_number() ? j[key].get<double>() : 0.0; };
  const bool rot = j.contains("rotation") && j["rotation"].is_boolean() && j["rotation"].get<bool>();
  return std::string("rot=") + (rot ? "on" : "off") + " clumps=" + (num("angularity") > 0 ? "yes" : "no") +
         " box=" + format_double(num("width_rmax")) + "x" + format_double(num("height_rmax"));
}

std::string job_params_label(const std::string& scene_json) { return join_params(job_params(scene_json)); }

void label_varying_params(std::vector<JobView>& jobs) {
  std::vector<std::string> varying;
  std::map<std::string, std::string> first;
  std::vector<std::string> order;
  for (const JobView& j : jobs)
    for (const auto& [k, v] : j.param_list) {
      auto it = first.find(k);
      if (it == first.end()) first[k] = v, order.push_back(k);
      else if (it->second != v && std::find(varying.begin(), varying.end(), k) == varying.end()) varying.push_back(k);
    }
  for (JobView& j : jobs) {
    if (j.param_list.empty()) continue;
    j.params = varying.empty() ? join_params(j.param_list) : join_params(j.param_list, &varying);
  }
}

std::string render_bar(double fraction, int width) {
  if (!(fraction >= 0)) fraction = 0;
  fraction = std::min(fraction, 1.0);
  width = std::max(width, 1);
  const int full = static_cast<int>(std::floor(fraction * width + 1e-9));
  std::string out(1, '[');
  out.append(static_cast<std::size_t>(full), '#');
  out.append(static_cast<std::size_t>(width - full), '-');
  out += ']';
  return out;
}

std::string format_duration(double s) {
  if (!(s >= 0) || !std::isfinite(s)) return "?";
  const auto t = static_cast<long long>(std::llround(s));
  char buf[32];
  if (s > 0 && s < 0.5) return "<1s";
  if (t < 60) std::snprintf(buf, sizeof buf, "%llds", t);
  else if (t < 3600) std::snprintf(buf, sizeof buf, "%lldm%02llds", t / 60, t % 60);
  else if (t < 86400) std::snprintf(buf, sizeof buf, "%lldh%02lldm", t / 3600, (t / 60) % 60);
  else std::snprintf(buf, sizeof buf, "%lldd%02lldh", t / 86400, (t / 3600) % 24);
  return buf;
}

std::string eta_text(double seconds) { return seconds < 0 ? "estimating" : "ETA " + format_duration(seconds); }

double job_fraction(const JobView& j) {
  switch (j.state) {
    case JobState::kDone: return 1.0;
    case JobState::kQueued:
    case JobState::kUnknown: return 0.0;
    default: break;
  }
  if (j.state == JobState::kRunning && j.eta_s >= 0 && j.wall_s > 0) return j.wall_s / (j.wall_s + j.eta_s);
  if (j.cycles_planned > 0) return std::clamp((std::max(j.cycle, 1) - 1.0) / j.cycles_planned, 0.0, 1.0);
  return 0.0;
}

double sweep_fraction(const SweepView& s, const std::vector<JobView>& jobs) {
  if (s.jobs <= 0) return 0.0;
  double f = s.done + s.failed + s.cancelled;
  for (const JobView& j : jobs)
    if (j.state == JobState::kRunning) f += job_fraction(j);
  return std::min(1.0, f / s.jobs);
}

namespace {
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
}  // namespace

double sweep_eta(const SweepView& s, const std::vector<JobView>& jobs) {
  if (s.finished()) return 0.0;
  // What finished jobs of each kind took, and of any kind.
  std::map<std::string, std::vector<double>> by_kind;
  std::vector<double> all;
  for (const JobView& j : jobs)
    if (j.state == JobState::kDone && j.wall_s > 0) by_kind[j.kind].push_back(j.wall_s), all.push_back(j.wall_s);
  auto cost_of = [&](const JobView& j) {
    auto it = by_kind.find(j.kind);
    return it != by_kind.end() ? median(it->second) : all.empty() ? -1.0 : median(all);
  };
  // A running job ends when a finished job of its kind would have; past that,
  // or with none of its kind finished, the server's estimate, but not in its
  // first cycle: there the server has only state times, and the first states
  // (the deposit, the states below jamming) are the slowest, so that figure
  // overestimates several times ("estimating" until a cycle or a job is done).
  std::vector<double> free_at;
  int running = 0;
  for (const JobView& j : jobs) {
    if (j.state != JobState::kRunning) continue;
    ++running;
    double left = by_kind.count(j.kind) ? cost_of(j) - j.wall_s : -1.0;
    if (left <= 0) left = j.cycle > 1 ? j.eta_s : -1.0;
    if (left < 0) return -1.0;
    free_at.push_back(left);
  }
  if (s.queued == 0) return running > 0 ? *std::max_element(free_at.begin(), free_at.end()) : -1.0;
  if (all.empty()) return -1.0;
  // Queued jobs (the ones this client sees, priced by their kind; the rest at
  // the median of all finished ones) go to the earliest free worker, longest
  // first, so a long job at the tail is not averaged away.
  std::vector<double> queued;
  for (const JobView& j : jobs)
    if (j.state == JobState::kQueued) queued.push_back(cost_of(j));
  while (static_cast<int>(queued.size()) < s.queued) queued.push_back(median(all));
  std::sort(queued.rbegin(), queued.rend());
  if (free_at.empty()) free_at.push_back(0.0);
  double end = *std::max_element(free_at.begin(), free_at.end());
  for (double c : queued) {
    auto first = std::min_element(free_at.begin(), free_at.end());
    *first += c;
    end = std::max(end, *first);
  }
  return end;
}

std::string render_job_line(const JobView& j, int bar_width, int params_width) {
  char head[96];
  std::snprintf(head, sizeof head, "  job %-4lld %-9s ", static_cast<long long>(j.id), job_state_name(j.state));
  std::string line = head;
  // The parameters come first: on a narrow terminal the end of a line is cut.
  if (!j.params.empty() || params_width > 0) {
    line += j.params;
    const auto w = display_width(j.params);
    if (params_width > 0 && w < static_cast<std::size_t>(params_width)) line.append(params_width - w, ' ');
    line += "  ";
  }
  line += render_bar(job_fraction(j), bar_width);
  char mid[96];
  const bool started = j.cycle > 0 || j.states_done > 0;
  if (started) {
    if (j.cycles_planned > 0) std::snprintf(mid, sizeof mid, " cycle %2d/%-2d", j.cycle, j.cycles_planned);
    else std::snprintf(mid, sizeof mid, " cycle %2d   ", j.cycle);
    line += mid;
    std::snprintf(mid, sizeof mid, " %4lld states", static_cast<long long>(j.states_done));
    line += mid;
  }
  std::string tail;
  if (j.state == JobState::kRunning) tail = eta_text(j.eta_s);
  else if (j.state == JobState::kDone) tail = "took " + format_duration(j.wall_s);
  if (!tail.empty()) line += "  " + tail;
  if (j.state == JobState::kFailed && !j.error.empty()) {
    std::string e = j.error.substr(0, j.error.find('\n'));
    line += "  error: " + e;
  }
  while (!line.empty() && line.back() == ' ') line.pop_back();
  return line;
}

std::string render_sweep_line(const SweepView& s, const std::vector<JobView>& jobs, int bar_width) {
  std::string line = "sweep " + std::to_string(s.id);
  if (!s.name.empty()) line += " \"" + s.name + "\"";
  char pct[16];
  const double f = sweep_fraction(s, jobs);
  std::snprintf(pct, sizeof pct, " %3d%%", static_cast<int>(std::floor(f * 100 + 1e-9)));
  line += "  " + render_bar(f, bar_width) + pct;
  line += "  " + std::to_string(s.done) + "/" + std::to_string(s.jobs) + " done";
  line += ", " + std::to_string(s.running) + " running";
  line += ", " + std::to_string(s.queued) + " queued";
  if (s.failed) line += ", " + std::to_string(s.failed) + " failed";
  if (s.cancelled) line += ", " + std::to_string(s.cancelled) + " cancelled";
  if (s.finished()) line += "  finished";
  else line += "  " + eta_text(sweep_eta(s, jobs));
  return line;
}

std::string fit_width(const std::string& line, int columns) {
  if (columns <= 0 || display_width(line) <= static_cast<std::size_t>(columns)) return line;
  std::string out;
  std::size_t n = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const auto c = static_cast<unsigned char>(line[i]);
    if ((c & 0xC0) != 0x80) {
      if (n + 1 >= static_cast<std::size_t>(columns)) break;
      ++n;
    }
    out += line[i];
  }
  return out + "\u2026";
}

std::vector<std::string> render_watch_frame(const SweepView& s, const std::vector<JobView>& jobs, int max_job_lines,
                                            int columns) {
  std::vector<std::string> lines;
  lines.push_back(fit_width(render_sweep_line(s, jobs, 20), columns));
  std::vector<const JobView*> order;
  for (const JobView& j : jobs) order.push_back(&j);
  std::sort(order.begin(), order.end(), [](const JobView* a, const JobView* b) { return a->id < b->id; });
  std::vector<const JobView*> shown = order;
  if (max_job_lines >= 0 && static_cast<int>(order.size()) > max_job_lines) {
    // Running and failed jobs first, then the rest in id order; one line is
    // kept for the "... more" note.
    const int room = std::max(max_job_lines - 1, 0);
    std::vector<const JobView*> pick;
    for (const JobView* j : order)
      if (static_cast<int>(pick.size()) < room && (j->state == JobState::kRunning || j->state == JobState::kFailed))
        pick.push_back(j);
    for (const JobView* j : order)
      if (static_cast<int>(pick.size()) < room && std::find(pick.begin(), pick.end(), j) == pick.end() &&
          j->state == JobState::kQueued)
        pick.push_back(j);
    for (const JobView* j : order)
      if (static_cast<int>(pick.size()) < room && std::find(pick.begin(), pick.end(), j) == pick.end())
        pick.push_back(j);
    std::sort(pick.begin(), pick.end(), [](const JobView* a, const JobView* b) { return a->id < b->id; });
    shown = pick;
  }
  int params_width = 0;
  for (const JobView* j : shown) params_width = std::max(params_width, static_cast<int>(display_width(j->params)));
  // Fixed parts of a job line: head 21, gap 2, brackets 2, cycle 12, states 12, ETA ~11.
  const int fixed = 21 + params_width + 2 + 2 + 12 + 12 + 11;
  const int bar = columns > 0 ? std::clamp(columns - fixed, 6, 20) : 20;
  for (const JobView* j : shown) lines.push_back(fit_width(render_job_line(*j, bar, params_width), columns));
  if (shown.size() < order.size()) {
    int counts[6] = {0, 0, 0, 0, 0, 0};
    for (const JobView* j : order)
      if (std::find(shown.begin(), shown.end(), j) == shown.end()) ++counts[static_cast<int>(j->state)];
    std::string more = "  ... " + std::to_string(order.size() - shown.size()) + " more jobs (";
    bool first = true;
    for (JobState st : {JobState::kRunning, JobState::kQueued, JobState::kDone, JobState::kFailed,
                        JobState::kCancelled, JobState::kUnknown}) {
      const int n = counts[static_cast<int>(st)];
      if (!n) continue;
      more += std::string(first ? "" : ", ") + std::to_string(n) + " " + job_state_name(st);
      first = false;
    }
    lines.push_back(fit_width(more + ")", columns));
  }
  return lines;
}

}  // namespace granlab::cli
