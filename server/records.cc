#include "server/records.h"

#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "dem/json_guard.h"
#include "dem/row_fields.h"
#include "dem/snapshot_json.h"

namespace granlab::server {
namespace {

using nlohmann::json;
using rows::cycle_key;
using rows::job_key;
using rows::state_key;

Status bad(const std::string& key, const std::string& why) {
  return Status::InvalidArgument("key '" + key + "' " + why);
}

Result<json> parse_object(std::string_view text, const char* type) {
  // nlohmann ends the input at a NUL byte: "{row}\0garbage" would pass and
  // be stored whole. Also bound the nesting (a row nests 2 levels).
  if (const auto nul = text.find('\0'); nul != std::string_view::npos)
    return Status::InvalidArgument("not valid JSON: a NUL byte at offset " + std::to_string(nul));
  if (json_too_deep_at(text, 16) != std::string_view::npos)
    return Status::InvalidArgument("JSON nested deeper than 16 levels");
  json j;
  try {
    j = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    // Truncated rows land here: nlohmann names the byte where parsing stopped.
    std::string what = e.what();
    if (what.size() > 300) what = what.substr(0, 300) + "...";
    return Status::InvalidArgument("not valid JSON: " + what);
  }
  if (!j.is_object()) return Status::InvalidArgument("must be a JSON object");
  auto t = j.find("type");
  if (t == j.end() || !t->is_string() || t->get<std::string>() != type)
    return bad("type", std::string("must be \"") + type + "\"");
  return j;
}

// A number, or null for a non-finite value (records_json writes NaN as null).
Status get_num(const json& j, const char* key, std::optional<double>& out) {
  auto it = j.find(key);
  if (it == j.end()) return bad(key, "is missing");
  if (it->is_null()) {
    out.reset();
    return Status::Ok();
  }
  if (!it->is_number()) return bad(key, "must be a number or null, got " + std::string(it->type_name()));
  const double v = it->get<double>();
  if (!std::isfinite(v)) return bad(key, "must be finite");
  out = v;
  return Status::Ok();
}

Status get_req_num(const json& j, const char* key, double& out) {
  std::optional<double> v;
  if (Status s = get_num(j, key, v); !s.ok()) return s;
  if (!v) return bad(key, "must be a number, got null");
  out = *v;
  return Status::Ok();
}

Status get_int(const json& j, const char* key, std::int64_t& out, std::int64_t lo, std::int64_t hi) {
  auto it = j.find(key);
  if (it == j.end()) return bad(key, "is missing");
  if (!it->is_number_integer()) return bad(key, "must be an integer, got " + std::string(it->type_name()));
  if (it->is_number_unsigned() && it->get<std::uint64_t>() > static_cast<std::uint64_t>(hi))
    return bad(key, "= " + it->dump() + " is out of range");
  const std::int64_t v = it->get<std::int64_t>();
  if (v < lo || v > hi)
    return bad(key, "= " + std::to_string(v) + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  out = v;
  return Status::Ok();
}

Status get_bool(const json& j, const char* key, bool& out) {
  auto it = j.find(key);
  if (it == j.end()) return bad(key, "is missing");
  if (!it->is_boolean()) return bad(key, "must be true or false, got " + std::string(it->type_name()));
  out = it->get<bool>();
  return Status::Ok();
}

Status get_counts(const json& j, const char* key, std::string& out) {
  auto it = j.find(key);
  if (it == j.end()) return bad(key, "is missing");
  if (!it->is_array()) return bad(key, "must be an array of counts");
  for (const auto& v : *it)
    if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<std::int64_t>() >= 0))
      return bad(key, "must hold non-negative integers only");
  out = it->dump();
  return Status::Ok();
}

constexpr std::int64_t kMaxIndex = 1'000'000'000;

// An integer field that must also be the index the request names.
Status get_index(const json& j, const char* key, std::int64_t& v, std::int64_t lo, std::int64_t hi,
                 std::int64_t expected_index) {
  if (Status s = get_int(j, key, v, lo, hi); !s.ok()) return s;
  if (v != expected_index)
    return bad(key, "= " + std::to_string(v) + " does not match the request's index " + std::to_string(expected_index));
  return Status::Ok();
}

}  // namespace

// A state row's measured numbers: the parser reads them, and
// state_columns_json writes them back, from this one list.
const struct {
  const char* key;
  std::optional<double> StateColumns::*m;
} kStateNums[] = {{state_key("eps_yy"), &StateColumns::eps_yy},
                  {state_key("sigma_yy_mpa"), &StateColumns::sigma_yy_mpa},
                  {state_key("sigma_xx_mpa"), &StateColumns::sigma_xx_mpa},
                  {state_key("sigma_xx_lw_mpa"), &StateColumns::sigma_xx_lw_mpa},
                  {state_key("coordination"), &StateColumns::coordination},
                  {state_key("coordination_no_rattlers"), &StateColumns::coordination_no_rattlers},
                  {state_key("porosity"), &StateColumns::porosity},
                  {state_key("entropy"), &StateColumns::entropy},
                  {state_key("mean_overlap"), &StateColumns::mean_overlap},
                  {state_key("max_overlap"), &StateColumns::max_overlap}};

// The cycles table's numbers.
const struct {
  const char* key;
  std::optional<double> CycleColumns::*m;
} kCycleNums[] = {
    {cycle_key("mu_m"), &CycleColumns::mu_m},       {cycle_key("cohesion_mpa"), &CycleColumns::cohesion_mpa},
    {cycle_key("mu_m_c0"), &CycleColumns::mu_m_c0}, {cycle_key("k_final_mpa"), &CycleColumns::k_final_mpa},
    {cycle_key("k0_mpa"), &CycleColumns::k0_mpa},   {cycle_key("a_mpa"), &CycleColumns::a_mpa},
    {cycle_key("alpha"), &CycleColumns::alpha},     {cycle_key("coordination"), &CycleColumns::coordination},
    {cycle_key("porosity"), &CycleColumns::porosity}, {cycle_key("entropy"), &CycleColumns::entropy}};

Result<StateColumns> parse_state_row(std::string_view text, std::int64_t expected_index) {
  GL_ASSIGN(const json j, parse_object(text, "state"));
  StateColumns c;
  std::int64_t v = 0;
  if (Status s = get_index(j, state_key("index"), c.idx, 0, kMaxIndex, expected_index); !s.ok()) return s;
  if (Status s = get_int(j, state_key("cycle"), v, 1, 100000); !s.ok()) return s;
  c.cycle = static_cast<int>(v);
  auto ph = j.find(state_key("phase"));
  if (ph == j.end() || !ph->is_string() || (*ph != "load" && *ph != "unload"))
    return bad(state_key("phase"), "must be \"load\" or \"unload\"");
  c.phase = ph->get<std::string>();
  for (const auto& n : kStateNums)
    if (Status s = get_num(j, n.key, c.*(n.m)); !s.ok()) return s;
  constexpr auto kMaxSteps = std::numeric_limits<std::int64_t>::max();
  if (Status s = get_int(j, state_key("steps"), c.steps, 0, kMaxSteps); !s.ok()) return s;
  if (Status s = get_bool(j, state_key("converged"), c.converged); !s.ok()) return s;
  if (Status s = get_req_num(j, state_key("wall_s"), c.wall_s); !s.ok()) return s;
  if (c.wall_s < 0) return bad(state_key("wall_s"), "must be >= 0");
  if (Status s = get_counts(j, state_key("angle_counts"), c.angle_counts_json); !s.ok()) return s;
  if (Status s = get_counts(j, state_key("overlap_counts"), c.overlap_counts_json); !s.ok()) return s;
  return c;
}

Result<CycleColumns> parse_cycle_row(std::string_view text, std::int64_t expected_index) {
  GL_ASSIGN(const json j, parse_object(text, "cycle"));
  CycleColumns c;
  std::int64_t v = 0;
  if (Status s = get_index(j, cycle_key("cycle"), v, 1, 100000, expected_index); !s.ok()) return s;
  c.cycle = static_cast<int>(v);
  for (const auto& n : kCycleNums)
    if (Status s = get_num(j, n.key, c.*(n.m)); !s.ok()) return s;
  if (Status s = get_bool(j, cycle_key("complete"), c.complete); !s.ok()) return s;
  if (Status s = get_bool(j, cycle_key("stationary"), c.stationary); !s.ok()) return s;
  return c;
}

Result<JobColumns> parse_job_row(std::string_view text) {
  GL_ASSIGN(const json j, parse_object(text, "job"));
  JobColumns c;
  std::int64_t v = 0;
  if (Status s = get_int(j, job_key("cycles"), v, 0, 100000); !s.ok()) return s;
  c.cycles = static_cast<int>(v);
  auto lc = j.find(job_key("limit_cycle"));
  if (lc == j.end()) return bad(job_key("limit_cycle"), "is missing");
  if (!lc->is_null()) {
    if (Status s = get_int(j, job_key("limit_cycle"), v, 1, 100000); !s.ok()) return s;
    c.limit_cycle = v;
  }
  if (Status s = get_int(j, job_key("states"), c.states, 0, kMaxIndex); !s.ok()) return s;
  if (Status s = get_req_num(j, job_key("wall_s"), c.wall_s); !s.ok()) return s;
  return c;
}

std::string state_columns_json(const StateColumns& c) {
  auto opt = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  json j = {{state_key("type"), "state"},
            {state_key("index"), c.idx},
            {state_key("cycle"), c.cycle},
            {state_key("phase"), c.phase},
            {state_key("steps"), c.steps},
            {state_key("converged"), c.converged},
            {state_key("wall_s"), c.wall_s},
            {state_key("angle_counts"), json::parse(c.angle_counts_json.empty() ? "[]" : c.angle_counts_json)},
            {state_key("overlap_counts"), json::parse(c.overlap_counts_json.empty() ? "[]" : c.overlap_counts_json)}};
  for (const auto& n : kStateNums) j[n.key] = opt(c.*(n.m));
  return j.dump();
}

Result<SnapshotColumns> parse_snapshot_row(std::string_view text, std::int64_t expected_index) {
  auto j = parse_object(text, "snapshot");
  if (!j.ok()) return j.status();
  auto s = snapshot_from_json(*j);
  if (!s.ok()) return s.status();
  if (s->index != expected_index)
    return bad("index", "= " + std::to_string(s->index) + " does not match the request's index " +
                            std::to_string(expected_index));
  return SnapshotColumns{s->index, s->cycle, s->label};
}

}  // namespace granlab::server
