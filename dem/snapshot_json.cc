#include "dem/snapshot_json.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace granlab {
namespace {

using nlohmann::json;

// Through decimal text, so the JSON writer's shortest round-trip form is the
// short decimal ("10.2387", not "10.238700000000001").
double decimal(const char* format, double v) {
  if (!std::isfinite(v)) return v;
  char buf[40];
  std::snprintf(buf, sizeof buf, format, v);
  return std::strtod(buf, nullptr);
}
double round_to_1e4(double v) { return decimal("%.4f", v); }
double round_sig4(double v) { return decimal("%.4g", v); }
double round_sig7(double v) { return decimal("%.7g", v); }
double round_sig9(double v) { return decimal("%.9g", v); }

Status bad(const std::string& key, const std::string& why) {
  return Status::InvalidArgument("snapshot key '" + key + "' " + why);
}

Status get_number(const json& j, const char* key, double& out) {
  auto it = j.find(key);
  if (it == j.end()) return bad(key, "is missing");
  if (!it->is_number()) return bad(key, "must be a number, got " + std::string(it->type_name()));
  out = it->get<double>();
  if (!std::isfinite(out)) return bad(key, "must be finite");
  return Status::Ok();
}

template <class T>
Status get_array(const json& j, const char* key, std::vector<T>& out, double scale = 1.0) {
  auto it = j.find(key);
  if (it == j.end()) return bad(key, "is missing");
  if (!it->is_array()) return bad(key, "must be an array, got " + std::string(it->type_name()));
  out.clear();
  out.reserve(it->size());
  for (std::size_t k = 0; k < it->size(); ++k) {
    const json& v = (*it)[k];
    if constexpr (std::is_floating_point_v<T>) {
      if (!v.is_number()) return bad(std::string(key) + "[" + std::to_string(k) + "]", "must be a number");
      out.push_back(v.get<double>() * scale);
    } else {
      if (!v.is_number_integer()) return bad(std::string(key) + "[" + std::to_string(k) + "]", "must be an integer");
      out.push_back(static_cast<T>(v.get<std::int64_t>()));
    }
  }
  return Status::Ok();
}

}  // namespace

json to_json(const SnapshotRecord& s) {
  const double L = s.r_max > 0 ? s.r_max : 1.0;
  double fsum = 0;
  for (double f : s.fn) fsum += std::fabs(f);
  const double F = (!s.fn.empty() && fsum > 0) ? fsum / static_cast<double>(s.fn.size()) : 1.0;
  const bool full = s.format >= 2;
  auto scaled = [](const std::vector<double>& v, double unit, double (*round)(double)) {
    json a = json::array();
    for (double x : v) a.push_back(round(x / unit));
    return a;
  };
  auto lengths = [&](const std::vector<double>& v) { return scaled(v, L, full ? round_sig9 : round_to_1e4); };
  auto forces = [&](const std::vector<double>& v) { return scaled(v, F, full ? round_sig9 : round_sig4); };
  json j{{"type", "snapshot"},
         {"cycle", s.cycle},
         {"index", s.index},
         {"phase", s.load ? "load" : "unload"},
         {"label", s.label},
         {"length_unit_m", L},
         {"width", s.width / L},
         {"face_bottom", s.face_bottom / L},
         {"face_top", s.face_top / L},
         {"particles_per_body", s.particles_per_body},
         {"x", lengths(s.x)},
         {"y", lengths(s.y)},
         {"r", lengths(s.r)},
         {"group", s.group},
         {"force_unit_n", F},
         {"ci", s.ci},
         {"cj", s.cj},
         {"fn", forces(s.fn)},
         {"ft", forces(s.ft)}};
  if (full) {
    j["format"] = 2;
    j["vx"] = scaled(s.vx, 1.0, round_sig7);
    j["vy"] = scaled(s.vy, 1.0, round_sig7);
    j["spin"] = scaled(s.spin, 1.0, round_sig7);
    j["grain_contacts"] = s.grain_contacts;
    j["grain_rattler"] = s.grain_rattler;
    j["overlap"] = lengths(s.overlap);
    j["sliding"] = s.sliding;
  }
  return j;
}

namespace {

// The scalar fields: cycle, index, particles per body, phase, label, the
// units (into L and F) and the box in metres.
Status read_snapshot_header(const json& j, SnapshotRecord& s, double& L, double& F) {
  auto t = j.find("type");
  if (t == j.end() || !t->is_string() || t->get<std::string>() != "snapshot")
    return bad("type", "must be \"snapshot\"");
  s.format = 1;
  if (auto f = j.find("format"); f != j.end()) {
    if (!f->is_number_integer() || (f->get<std::int64_t>() != 1 && f->get<std::int64_t>() != 2))
      return bad("format", "must be 1 or 2");
    s.format = static_cast<int>(f->get<std::int64_t>());
  }
  auto ints = [&](const char* key, std::int64_t& out) -> Status {
    auto it = j.find(key);
    if (it == j.end()) return bad(key, "is missing");
    if (!it->is_number_integer()) return bad(key, "must be an integer");
    out = it->get<std::int64_t>();
    return Status::Ok();
  };
  std::int64_t cycle = 0, ppb = 0;
  if (Status st = ints("cycle", cycle); !st.ok()) return st;
  if (Status st = ints("index", s.index); !st.ok()) return st;
  if (Status st = ints("particles_per_body", ppb); !st.ok()) return st;
  if (cycle < 1) return bad("cycle", "= " + std::to_string(cycle) + ": must be >= 1");
  if (s.index < 0) return bad("index", "= " + std::to_string(s.index) + ": must be >= 0");
  if (ppb != 1 && ppb != 3) return bad("particles_per_body", "= " + std::to_string(ppb) + ": must be 1 or 3");
  s.cycle = static_cast<int>(cycle);
  s.particles_per_body = static_cast<int>(ppb);
  auto ph = j.find("phase");
  if (ph == j.end() || !ph->is_string() || (*ph != "load" && *ph != "unload"))
    return bad("phase", "must be \"load\" or \"unload\"");
  s.load = *ph == "load";
  auto lb = j.find("label");
  if (lb == j.end() || !lb->is_string()) return bad("label", "must be a string");
  s.label = lb->get<std::string>();
  if (s.label != "start" && s.label != "final_load" && s.label != "end")
    return bad("label", "= '" + s.label.substr(0, 32) + "': must be start, final_load or end");
  if (Status st = get_number(j, "length_unit_m", L); !st.ok()) return st;
  if (!(L > 0)) return bad("length_unit_m", "must be > 0");
  if (Status st = get_number(j, "force_unit_n", F); !st.ok()) return st;
  if (!(F > 0)) return bad("force_unit_n", "must be > 0");
  s.r_max = L;
  if (Status st = get_number(j, "width", s.width); !st.ok()) return st;
  if (!(s.width > 0)) return bad("width", "must be > 0");
  if (Status st = get_number(j, "face_bottom", s.face_bottom); !st.ok()) return st;
  if (Status st = get_number(j, "face_top", s.face_top); !st.ok()) return st;
  s.width *= L;
  s.face_bottom *= L;
  s.face_top *= L;
  return Status::Ok();
}

// x, y, r (metres) and group: one entry per particle, whole bodies.
Status read_snapshot_particles(const json& j, SnapshotRecord& s, double L) {
  std::vector<std::int64_t> group;
  for (auto [key, vec] : {std::pair{"x", &s.x}, std::pair{"y", &s.y}, std::pair{"r", &s.r}})
    if (Status st = get_array(j, key, *vec, L); !st.ok()) return st;
  if (Status st = get_array(j, "group", group); !st.ok()) return st;
  const std::size_t n = s.x.size();
  for (auto [key, size] : {std::pair{"y", s.y.size()}, std::pair{"r", s.r.size()}, std::pair{"group", group.size()}})
    if (size != n) return bad(key, "has " + std::to_string(size) + " entries, x has " + std::to_string(n));
  if (n % static_cast<std::size_t>(s.particles_per_body) != 0)
    return bad("x", "has " + std::to_string(n) + " entries, not a multiple of particles_per_body");
  s.group.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (group[i] < 0 || group[i] > 2) return bad("group[" + std::to_string(i) + "]", "must be 0, 1 or 2");
    s.group[i] = static_cast<std::uint8_t>(group[i]);
    if (!(s.r[i] > 0)) return bad("r[" + std::to_string(i) + "]", "must be > 0");
  }
  return Status::Ok();
}

// ci, cj (particle indices), fn and ft (newtons): one entry per contact.
Status read_snapshot_contacts(const json& j, SnapshotRecord& s, double F) {
  const std::size_t n = s.x.size();
  std::vector<std::int64_t> ci, cj;
  if (Status st = get_array(j, "ci", ci); !st.ok()) return st;
  if (Status st = get_array(j, "cj", cj); !st.ok()) return st;
  if (Status st = get_array(j, "fn", s.fn, F); !st.ok()) return st;
  if (Status st = get_array(j, "ft", s.ft, F); !st.ok()) return st;
  const std::size_t m = ci.size();
  for (auto [key, size] : {std::pair{"cj", cj.size()}, std::pair{"fn", s.fn.size()}, std::pair{"ft", s.ft.size()}})
    if (size != m) return bad(key, "has " + std::to_string(size) + " entries, ci has " + std::to_string(m));
  s.ci.resize(m);
  s.cj.resize(m);
  for (std::size_t k = 0; k < m; ++k) {
    const auto nn = static_cast<std::int64_t>(n);
    if (ci[k] < 0 || ci[k] >= nn) return bad("ci[" + std::to_string(k) + "]", "is not a particle index");
    if (cj[k] < 0 || cj[k] >= nn) return bad("cj[" + std::to_string(k) + "]", "is not a particle index");
    s.ci[k] = static_cast<std::int32_t>(ci[k]);
    s.cj[k] = static_cast<std::int32_t>(cj[k]);
  }
  return Status::Ok();
}

// A 0/1 flag array of `size` entries.
Status get_flags(const json& j, const char* key, std::size_t size, std::vector<std::uint8_t>& out) {
  std::vector<std::int64_t> v;
  if (Status st = get_array(j, key, v); !st.ok()) return st;
  if (v.size() != size) return bad(key, "has " + std::to_string(v.size()) + " entries, expected " + std::to_string(size));
  out.resize(size);
  for (std::size_t k = 0; k < size; ++k) {
    if (v[k] != 0 && v[k] != 1) return bad(std::string(key) + "[" + std::to_string(k) + "]", "must be 0 or 1");
    out[k] = static_cast<std::uint8_t>(v[k]);
  }
  return Status::Ok();
}

// Format 2's velocities, spins, overlaps, sliding flags and grain counts.
Status read_snapshot_export_fields(const json& j, SnapshotRecord& s, double L) {
  const std::size_t n = s.x.size(), m = s.ci.size();
  std::size_t grains = 0;
  for (auto g : s.group) grains += g == 0;
  grains /= static_cast<std::size_t>(s.particles_per_body);
  auto sized = [&](const char* key, std::vector<double>& v, std::size_t size, double scale) -> Status {
    if (Status st = get_array(j, key, v, scale); !st.ok()) return st;
    if (v.size() != size) return bad(key, "has " + std::to_string(v.size()) + " entries, expected " + std::to_string(size));
    for (double x : v) if (!std::isfinite(x)) return bad(key, "holds a non-finite number");
    return Status::Ok();
  };
  for (auto [key, vec] : {std::pair{"vx", &s.vx}, std::pair{"vy", &s.vy}, std::pair{"spin", &s.spin}})
    if (Status st = sized(key, *vec, n, 1.0); !st.ok()) return st;
  if (Status st = sized("overlap", s.overlap, m, L); !st.ok()) return st;
  if (Status st = get_flags(j, "sliding", m, s.sliding); !st.ok()) return st;
  if (Status st = get_flags(j, "grain_rattler", grains, s.grain_rattler); !st.ok()) return st;
  if (Status st = get_array(j, "grain_contacts", s.grain_contacts); !st.ok()) return st;
  if (s.grain_contacts.size() != grains)
    return bad("grain_contacts", "has " + std::to_string(s.grain_contacts.size()) + " entries, expected " +
                                     std::to_string(grains) + " (one per sample grain)");
  for (std::size_t g = 0; g < grains; ++g)
    if (s.grain_contacts[g] < 0) return bad("grain_contacts[" + std::to_string(g) + "]", "must be >= 0");
  return Status::Ok();
}

}  // namespace

Result<SnapshotRecord> snapshot_from_json(const json& j) {
  if (!j.is_object()) return Status::InvalidArgument("snapshot: must be a JSON object");
  SnapshotRecord s;
  double L = 0, F = 0;
  if (Status st = read_snapshot_header(j, s, L, F); !st.ok()) return st;
  if (Status st = read_snapshot_particles(j, s, L); !st.ok()) return st;
  if (Status st = read_snapshot_contacts(j, s, F); !st.ok()) return st;
  if (s.format >= 2)
    if (Status st = read_snapshot_export_fields(j, s, L); !st.ok()) return st;
  for (double v : s.x) if (!std::isfinite(v)) return bad("x", "holds a non-finite number");
  for (double v : s.y) if (!std::isfinite(v)) return bad("y", "holds a non-finite number");
  for (double v : s.fn) if (!std::isfinite(v)) return bad("fn", "holds a non-finite number");
  for (double v : s.ft) if (!std::isfinite(v)) return bad("ft", "holds a non-finite number");
  return s;
}

}  // namespace granlab
