#include "client/sweep_input.h"

#include <fstream>
#include <set>
#include <sstream>

#include "dem/scene.h"

namespace granlab::cli {
namespace {

using nlohmann::json;

const std::map<std::string, std::string> kDefaultOption = {
    {"mu", "--mu"},         {"polydispersity", "--delta"}, {"angularity", "--angularity"},
    {"rotation", "--rotation"}, {"seeds", "--seeds"},       {"first_seed", "--first-seed"},
    {"cycles", "--cycles"}, {"name", "--name"},
};

std::vector<double> axis_from_json(const json& v, const std::string& label) {
  if (v.is_number()) return {v.get<double>()};
  if (v.is_string()) return parse_values(label, v.get<std::string>());
  if (v.is_array()) {
    std::vector<double> out;
    std::set<double> seen;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_number())
        throw UsageError(label + "[" + std::to_string(i) + "]: " + v[i].dump() + " is not a number");
      const double d = v[i].get<double>();
      if (!seen.insert(d).second) throw UsageError(label + ": value " + format_double(d) + " is given twice");
      out.push_back(d);
    }
    return out;
  }
  throw UsageError(label + ": expected a number, an array of numbers or a range string \"a:b:step\", got " +
                   std::string(v.type_name()));
}

std::vector<bool> rotation_from_json(const json& v, const std::string& label) {
  if (v.is_boolean()) return {v.get<bool>()};
  if (v.is_string()) return parse_rotation(label, v.get<std::string>());
  if (v.is_array()) {
    std::vector<bool> out;
    for (std::size_t i = 0; i < v.size(); ++i) {
      const std::string item = label + "[" + std::to_string(i) + "]";
      if (v[i].is_boolean()) out.push_back(v[i].get<bool>());
      else if (v[i] == "on") out.push_back(true);
      else if (v[i] == "off") out.push_back(false);
      else throw UsageError(item + ": " + v[i].dump() + " is not true/false or \"on\"/\"off\"");
    }
    if (out.size() == 2 && out[0] == out[1]) throw UsageError(label + ": the same value is given twice");
    if (out.size() > 2) throw UsageError(label + ": at most two values (on and off)");
    return out;
  }
  throw UsageError(label + ": expected true/false, \"on\", \"off\", \"both\" or an array, got " +
                   std::string(v.type_name()));
}

std::int64_t int_from_json(const json& v, const std::string& label) {
  if (v.is_number_integer()) return v.get<std::int64_t>();
  if (v.is_number_float()) {
    const double d = v.get<double>();
    if (d == static_cast<double>(static_cast<std::int64_t>(d))) return static_cast<std::int64_t>(d);
  }
  throw UsageError(label + ": " + v.dump() + " is not an integer");
}

// The key a core message is about: "scene field 'mu' = ..." -> "mu".
std::string field_in_message(const std::string& msg) {
  for (const char* marker : {"field '", "scene field '"}) {
    const auto p = msg.find(marker);
    if (p == std::string::npos) continue;
    const auto start = p + std::string(marker).size();
    const auto end = msg.find('\'', start);
    if (end != std::string::npos) return msg.substr(start, end - start);
  }
  return {};
}

// The core points at `granlab-worker fields`; this CLI has `granlab fields`.
std::string for_cli(std::string msg) {
  const std::string from = "granlab-worker fields", to = "granlab fields";
  if (auto p = msg.find(from); p != std::string::npos) msg.replace(p, from.size(), to);
  return msg;
}

std::string summarize(const std::vector<double>& v) {
  std::string s;
  const std::size_t n = v.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (n > 6 && i == 3) {
      s += ", ...";
      i = n - 2;
      continue;
    }
    s += (i ? ", " : "") + format_double(v[i]);
  }
  return s;
}

}  // namespace

std::string SweepInput::label(const std::string& field) const {
  if (auto it = source.find(field); it != source.end()) return it->second;
  if (auto it = kDefaultOption.find(field); it != kDefaultOption.end()) return it->second;
  return field;
}

json read_json_file(std::string_view option, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError(std::string(option) + ": cannot open '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return json::parse(ss.str());
  } catch (const json::exception& e) {
    throw UsageError(std::string(option) + ": '" + path + "' is not valid JSON: " + e.what());
  }
}

void merge_scene(json& base, const json& overrides) {
  for (auto it = overrides.begin(); it != overrides.end(); ++it) base[it.key()] = it.value();
}

SweepInput sweep_from_json(const json& j, std::string_view source) {
  const std::string src(source);
  if (!j.is_object()) throw UsageError(src + ": a sweep file must be a JSON object, got " + std::string(j.type_name()));
  SweepInput in;
  auto lab = [&](const std::string& key) { return src + ": " + key; };
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const json& v = it.value();
    if (k == "name") {
      if (!v.is_string()) throw UsageError(lab(k) + ": must be a string");
      in.name = v.get<std::string>();
    } else if (k == "mu" || k == "polydispersity" || k == "angularity") {
      auto vals = axis_from_json(v, lab(k));
      (k == "mu" ? in.mu : k == "polydispersity" ? in.polydispersity : in.angularity) = std::move(vals);
    } else if (k == "rotation") {
      in.rotation = rotation_from_json(v, lab(k));
    } else if (k == "seeds") {
      in.seeds = int_from_json(v, lab(k));
    } else if (k == "first_seed") {
      in.first_seed = int_from_json(v, lab(k));
    } else if (k == "cycles") {
      if (v.is_string()) in.cycles = parse_cycles(lab(k), v.get<std::string>());
      else if (v.is_number()) {
        const auto n = int_from_json(v, lab(k));
        if (n == 0) continue;  // SweepSpec's "0 with until_stationary"
        if (n < 0) throw UsageError(lab(k) + ": " + v.dump() + " is not a positive number of cycles");
        in.cycles.count = n;
      } else throw UsageError(lab(k) + ": expected a number or \"until_stationary\"");
    } else if (k == "until_stationary") {
      if (!v.is_boolean()) throw UsageError(lab(k) + ": must be true or false");
      if (v.get<bool>()) in.cycles = Cycles{0, true};
    } else if (k == "base_scene_json" || k == "base_scene") {
      json scene = v;
      if (v.is_string()) {
        const std::string& text = v.get_ref<const std::string&>();
        scene = json::parse(text, nullptr, false);
        if (scene.is_discarded()) throw UsageError(lab(k) + ": the string is not valid JSON");
      }
      if (!scene.is_object()) throw UsageError(lab(k) + ": must be a JSON object of scene keys");
      merge_scene(in.base_scene, scene);
      for (auto s = scene.begin(); s != scene.end(); ++s) in.source["scene:" + s.key()] = lab(k) + "." + s.key();
    } else {
      throw UsageError(src + ": unknown field '" + k +
                       "' (allowed: name, mu, polydispersity, angularity, rotation, seeds, first_seed, cycles, "
                       "until_stationary, base_scene_json)");
    }
    if (k != "base_scene_json" && k != "base_scene") in.source[k] = lab(k);
  }
  return in;
}

json sweep_to_json(const SweepInput& in) {
  json j = json::object();
  if (!in.name.empty()) j["name"] = in.name;
  if (!in.mu.empty()) j["mu"] = in.mu;
  if (!in.polydispersity.empty()) j["polydispersity"] = in.polydispersity;
  if (!in.angularity.empty()) j["angularity"] = in.angularity;
  if (!in.rotation.empty()) {
    json r = json::array();
    for (bool b : in.rotation) r.push_back(b);
    j["rotation"] = r;
  }
  j["seeds"] = in.effective_seeds();
  j["first_seed"] = in.effective_first_seed();
  const granlab::v1::SweepSpec spec = to_spec(in);
  if (spec.until_stationary()) j["cycles"] = "until_stationary";
  else j["cycles"] = spec.cycles();
  j["base_scene_json"] = in.base_scene;
  return j;
}

void validate_locally(const SweepInput& in) {
  if (in.seeds != 0 && (in.seeds < 1 || in.seeds > 1000))
    throw UsageError(in.label("seeds") + ": " + std::to_string(in.seeds) + " is not in [1, 1000]");
  if (in.first_seed != 0 && in.first_seed < 1)
    throw UsageError(in.label("first_seed") + ": " + std::to_string(in.first_seed) + " must be >= 1");
  if (!in.base_scene.is_object()) throw UsageError("base scene: must be a JSON object");

  json base = in.base_scene;
  base["seed"] = in.effective_first_seed();
  if (in.cycles.until_stationary) base["cycles"] = "until_stationary";
  else if (in.cycles.count > 0) base["cycles"] = in.cycles.count;

  if (auto r = Scene::from_json(base); !r.ok()) {
    const std::string& msg = r.status().message();
    const std::string key = field_in_message(msg);
    std::string where = "base scene";
    if (auto it = in.source.find("scene:" + key); !key.empty() && it != in.source.end()) where = it->second;
    else if (key == "cycles" && in.cycles.set()) where = in.label("cycles");
    else if (key == "seed") where = in.label("first_seed");
    throw UsageError(where + ": " + for_cli(msg));
  }
  auto check_axis = [&](const std::string& key, const auto& values) {
    for (std::size_t i = 0; i < values.size(); ++i) {
      json scene = base;
      scene[key] = static_cast<typename std::decay_t<decltype(values)>::value_type>(values[i]);
      if (auto r = Scene::from_json(scene); !r.ok())
        throw UsageError(in.label(key) + ": " + for_cli(r.status().message()));
    }
  };
  check_axis("mu", in.mu);
  check_axis("polydispersity", in.polydispersity);
  check_axis("angularity", in.angularity);
  check_axis("rotation", in.rotation);
  // The largest seed too (its range is checked by the scene).
  if (in.seeds > 1) {
    json scene = base;
    scene["seed"] = in.effective_first_seed() + in.seeds - 1;
    if (auto r = Scene::from_json(scene); !r.ok()) throw UsageError(in.label("seeds") + ": " + r.status().message());
  }
}

std::int64_t job_count(const SweepInput& in) {
  auto n = [](std::size_t s) { return static_cast<std::int64_t>(s == 0 ? 1 : s); };
  return n(in.mu.size()) * n(in.polydispersity.size()) * n(in.angularity.size()) * n(in.rotation.size()) *
         in.effective_seeds();
}

granlab::v1::SweepSpec to_spec(const SweepInput& in) {
  granlab::v1::SweepSpec s;
  s.set_name(in.name);
  for (double v : in.mu) s.add_mu(v);
  for (double v : in.polydispersity) s.add_polydispersity(v);
  for (double v : in.angularity) s.add_angularity(v);
  for (bool v : in.rotation) s.add_rotation(v);
  s.set_seeds(static_cast<std::int32_t>(in.effective_seeds()));
  s.set_first_seed(in.effective_first_seed());
  // Always send an explicit cycle setting: the one given, else the base
  // scene's, else the scene default.
  Cycles c = in.cycles;
  if (!c.set()) {
    const json& b = in.base_scene;
    if (b.contains("cycles") && b["cycles"].is_string() && b["cycles"] == "until_stationary") c.until_stationary = true;
    else if (b.contains("cycles") && b["cycles"].is_number_integer()) c.count = b["cycles"].get<std::int64_t>();
    else c.count = Scene{}.cycles;
  }
  s.set_until_stationary(c.until_stationary);
  s.set_cycles(c.until_stationary ? 0 : static_cast<std::int32_t>(c.count));
  json base = in.base_scene;
  base.erase("cycles");  // carried by the spec's cycles / until_stationary
  s.set_base_scene_json(base.empty() ? std::string() : base.dump());
  return s;
}

std::string describe(const SweepInput& in) {
  const json defaults = Scene{}.to_json();
  std::ostringstream o;
  auto axis = [&](const char* title, const std::string& key, const std::vector<double>& v) {
    o << "  " << title;
    if (v.empty()) {
      const json& x = in.base_scene.contains(key) ? in.base_scene[key] : defaults[key];
      o << "1 value (from the base scene): " << x.dump() << "\n";
    } else {
      o << v.size() << (v.size() == 1 ? " value:  " : " values: ") << summarize(v) << "\n";
    }
  };
  axis("mu           ", "mu", in.mu);
  axis("delta        ", "polydispersity", in.polydispersity);
  axis("angularity   ", "angularity", in.angularity);
  o << "  rotation     ";
  if (in.rotation.empty()) {
    const json& x = in.base_scene.contains("rotation") ? in.base_scene["rotation"] : defaults["rotation"];
    o << "1 value (from the base scene): " << x.dump() << "\n";
  } else {
    o << in.rotation.size() << (in.rotation.size() == 1 ? " value:  " : " values: ");
    for (std::size_t i = 0; i < in.rotation.size(); ++i) o << (i ? ", " : "") << (in.rotation[i] ? "on" : "off");
    o << "\n";
  }
  o << "  seeds        " << in.effective_seeds() << " (" << in.effective_first_seed() << ".."
    << in.effective_first_seed() + in.effective_seeds() - 1 << ")\n";
  const auto spec = to_spec(in);
  o << "  cycles       " << (spec.until_stationary() ? std::string("until stationary") : std::to_string(spec.cycles()))
    << "\n";
  o << "  base scene   " << (in.base_scene.empty() ? std::string("defaults") : in.base_scene.dump()) << "\n";
  o << "  jobs         " << job_count(in) << "\n";
  return o.str();
}

}  // namespace granlab::cli
