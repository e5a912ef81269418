#include "client/plot_rows.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include "dem/snapshot_json.h"

namespace granlab::plot {

using nlohmann::json;

double num(const json& row, const char* key) {
  auto it = row.find(key);
  if (it == row.end() || !it->is_number()) return NAN;
  return it->get<double>();
}

Status add_row(JobRows& rows, const json& row, const std::string& where) {
  if (!row.is_object()) return Status::InvalidArgument(where + ": not a JSON object");
  auto t = row.find("type");
  if (t == row.end() || !t->is_string()) return Status::InvalidArgument(where + ": key 'type' is missing");
  const std::string type = t->get<std::string>();
  if (type == "state") {
    if (!row.contains("index")) return Status::InvalidArgument(where + ": state row without 'index'");
    rows.states.push_back(row);
  } else if (type == "cycle") {
    if (!row.contains("cycle")) return Status::InvalidArgument(where + ": cycle row without 'cycle'");
    rows.cycles.push_back(row);
  } else if (type == "job") {
    rows.job = row;
  } else if (type == "scene") {
    auto sc = row.find("scene");
    if (sc == row.end() || !sc->is_object()) return Status::InvalidArgument(where + ": scene row without a 'scene' object");
    rows.scene = *sc;
  } else if (type == "snapshot") {
    auto s = snapshot_from_json(row);
    if (!s.ok()) return Status::InvalidArgument(where + ": " + s.status().message());
    rows.snapshots.push_back(std::move(s).value());
  } else {
    return Status::InvalidArgument(where + ": key 'type' = '" + type.substr(0, 32) +
                                   "': must be scene, state, cycle, snapshot or job");
  }
  return Status::Ok();
}

void sort_rows(JobRows& rows) {
  auto by = [](const char* key) {
    return [key](const json& a, const json& b) { return a.value(key, 0LL) < b.value(key, 0LL); };
  };
  std::stable_sort(rows.states.begin(), rows.states.end(), by("index"));
  std::stable_sort(rows.cycles.begin(), rows.cycles.end(), by("cycle"));
  std::stable_sort(rows.snapshots.begin(), rows.snapshots.end(),
                   [](const SnapshotRecord& a, const SnapshotRecord& b) { return a.index < b.index; });
}

Result<JobRows> read_run_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::Io("cannot read '" + path + "'");
  JobRows rows;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(n);
    json row;
    try {
      row = json::parse(line);
    } catch (const json::exception& e) {
      return Status::InvalidArgument(where + ": not valid JSON (" + e.what() + ")");
    }
    if (Status st = add_row(rows, row, where); !st.ok()) return st;
  }
  if (rows.states.empty()) return Status::InvalidArgument(path + ": no state rows (is it `granlab-worker run --json` output?)");
  sort_rows(rows);
  return rows;
}

const json* summary_cycle(const JobRows& rows) {
  if (rows.cycles.empty()) return nullptr;
  if (rows.job) {
    auto it = rows.job->find("limit_cycle");
    if (it != rows.job->end() && it->is_number_integer())
      for (const auto& c : rows.cycles)
        if (c.value("cycle", 0) == it->get<int>()) return &c;
  }
  for (const auto& c : rows.cycles)  // a running job: the first stationary cycle is its limit
    if (c.value("stationary", false)) return &c;
  return &rows.cycles.back();
}

}  // namespace granlab::plot
