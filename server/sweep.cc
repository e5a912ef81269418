#include "server/sweep.h"

#include <cmath>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "dem/scene.h"

namespace granlab::server {
namespace {

using nlohmann::json;

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

Status bad(const std::string& field, const std::string& value, const std::string& why) {
  return Status::InvalidArgument("spec." + field + " = " + value + ": " + why);
}

size_t utf8_chars(const std::string& s) {
  size_t n = 0;
  for (unsigned char c : s)
    if ((c & 0xC0) != 0x80) ++n;
  return n;
}

// One axis of doubles: finite, no duplicates, and valid as that scene key on
// top of the base scene (so the range is the core's, and the message too).
Status check_axis(const google::protobuf::RepeatedField<double>& axis, const char* key, const json& base) {
  for (int i = 0; i < axis.size(); ++i) {
    const std::string field = std::string(key) + "[" + std::to_string(i) + "]";
    const double v = axis[i];
    if (!std::isfinite(v)) return bad(field, num(v), "must be a finite number");
    for (int k = 0; k < i; ++k)
      if (axis[k] == v) return bad(field, num(v), "duplicate of " + std::string(key) + "[" + std::to_string(k) + "]");
    json j = base;
    j[key] = v;
    auto sc = Scene::from_json(j);
    if (!sc.ok()) return bad(field, num(v), sc.status().message());
  }
  return Status::Ok();
}

// 0 in a count or seed field means 1.
std::int64_t or_one(std::int64_t v) { return v == 0 ? 1 : v; }

// The name, the base scene's size, seeds, first_seed and cycles: cheap, and
// they bound the work below.
Status check_scalars(const granlab::v1::SweepSpec& spec, const SweepLimits& lim) {
  if (utf8_chars(spec.name()) > lim.max_name_chars)
    return bad("name", "(" + std::to_string(utf8_chars(spec.name())) + " characters)",
               "at most " + std::to_string(lim.max_name_chars) + " characters");
  if (spec.base_scene_json().size() > lim.max_base_scene_bytes)
    return bad("base_scene_json", "(" + std::to_string(spec.base_scene_json().size()) + " bytes)",
               "at most " + std::to_string(lim.max_base_scene_bytes) + " bytes");
  if (spec.seeds() < 0 || spec.seeds() > lim.max_seeds)
    return bad("seeds", std::to_string(spec.seeds()),
               "must be in [1, " + std::to_string(lim.max_seeds) + "] (0 means 1)");
  const std::int64_t seeds = or_one(spec.seeds());
  if (spec.first_seed() < 0) return bad("first_seed", std::to_string(spec.first_seed()), "must be >= 1 (0 means 1)");
  const std::int64_t first_seed = or_one(spec.first_seed());
  constexpr std::int64_t kMaxSeed = 9007199254740991;  // the scene's seed range: exact in a double
  if (first_seed > kMaxSeed - seeds + 1)
    return bad("first_seed", std::to_string(first_seed),
               "first_seed + seeds - 1 must not exceed " + std::to_string(kMaxSeed));
  if (spec.cycles() < 0)
    return bad("cycles", std::to_string(spec.cycles()), "must be >= 1 (0 means the base scene's cycles)");
  if (spec.until_stationary() && spec.cycles() != 0)
    return bad("cycles", std::to_string(spec.cycles()), "must be 0 with until_stationary (max_cycles caps it)");
  return Status::Ok();
}

// The number of jobs, before any per-job work: over lim.max_jobs is an error.
Result<std::int64_t> sweep_size(const granlab::v1::SweepSpec& spec, std::int64_t seeds, const SweepLimits& lim) {
  const std::int64_t axes[] = {std::max(1, spec.mu_size()), std::max(1, spec.polydispersity_size()),
                               std::max(1, spec.angularity_size()), std::max(1, spec.rotation_size()), seeds};
  std::int64_t total = 1;
  for (std::int64_t n : axes) {
    total *= n;
    if (total > lim.max_jobs) break;  // stop before it can overflow
  }
  if (total > lim.max_jobs) {
    std::string shape = std::to_string(axes[0]) + " mu x " + std::to_string(axes[1]) + " polydispersity x " +
                        std::to_string(axes[2]) + " angularity x " + std::to_string(axes[3]) + " rotation x " +
                        std::to_string(axes[4]) + " seeds";
    return Status::InvalidArgument("spec: the sweep has more than " + std::to_string(lim.max_jobs) + " jobs (" +
                                   shape + "), over the server's --max-jobs-per-sweep limit of " +
                                   std::to_string(lim.max_jobs));
  }
  return total;
}

// The base scene: valid JSON, an object, and a valid scene by itself (with
// the sweep's cycles).
Result<json> base_scene(const granlab::v1::SweepSpec& spec) {
  json base = json::object();
  if (!spec.base_scene_json().empty()) {
    if (Status g = Scene::check_json_text(spec.base_scene_json()); !g.ok())
      return bad("base_scene_json", "(text)", g.message());
    try {
      base = json::parse(spec.base_scene_json());
    } catch (const json::exception& e) {
      std::string what = e.what();
      if (what.size() > 300) what = what.substr(0, 300) + "...";  // "last read" may quote a long token
      return bad("base_scene_json", "(text)", "not valid JSON: " + what);
    }
    if (!base.is_object()) return bad("base_scene_json", "(text)", "must be a JSON object of scene keys");
  }
  if (spec.cycles() > 0) base["cycles"] = spec.cycles();
  if (spec.until_stationary()) base["cycles"] = "until_stationary";
  {
    auto sc = Scene::from_json(base);
    if (!sc.ok()) {
      // Name the sweep field that put the bad value there.
      if (spec.cycles() > 0 && sc.status().message().find("'cycles'") != std::string::npos)
        return bad("cycles", std::to_string(spec.cycles()), sc.status().message());
      return bad("base_scene_json", "(text)", sc.status().message());
    }
  }
  return base;
}

// Each axis value on its own.
Status check_axes(const granlab::v1::SweepSpec& spec, const json& base) {
  if (Status s = check_axis(spec.mu(), "mu", base); !s.ok()) return s;
  if (Status s = check_axis(spec.polydispersity(), "polydispersity", base); !s.ok()) return s;
  if (Status s = check_axis(spec.angularity(), "angularity", base); !s.ok()) return s;
  for (int i = 0; i < spec.rotation_size(); ++i)
    for (int k = 0; k < i; ++k)
      if (spec.rotation(k) == spec.rotation(i))
        return bad("rotation[" + std::to_string(i) + "]", spec.rotation(i) ? "true" : "false",
                   "duplicate of rotation[" + std::to_string(k) + "]");
  return Status::Ok();
}

// The job at axis indices (im, ip, ia, ir) with this seed, its scene built
// and validated by the core (cross-field rules such as angularity vs width
// apply only here).
Result<NewJob> job_at(const granlab::v1::SweepSpec& spec, const json& base, int im, int ip, int ia, int ir,
                      std::int64_t seed) {
  json j = base;
  std::string where;
  if (spec.mu_size()) {
    j["mu"] = spec.mu(im);
    where += " mu=" + num(spec.mu(im));
  }
  if (spec.polydispersity_size()) {
    j["polydispersity"] = spec.polydispersity(ip);
    where += " polydispersity=" + num(spec.polydispersity(ip));
  }
  if (spec.angularity_size()) {
    j["angularity"] = spec.angularity(ia);
    where += " angularity=" + num(spec.angularity(ia));
  }
  if (spec.rotation_size()) {
    j["rotation"] = spec.rotation(ir);
    where += std::string(" rotation=") + (spec.rotation(ir) ? "true" : "false");
  }
  j["seed"] = seed;
  where += " seed=" + std::to_string(seed);
  auto sc = Scene::from_json(j);
  if (!sc.ok())
    return Status::InvalidArgument("spec: the job with" + where + " is not a valid scene: " +
                                   sc.status().message());
  const Scene& s = *sc;
  NewJob nj;
  nj.scene_json = s.canonical();
  nj.scene_hash = s.hash();
  nj.seed = s.seed;
  nj.mu = s.mu;
  nj.polydispersity = s.polydispersity;
  nj.angularity = s.angularity;
  nj.rotation = s.rotation;
  nj.until_stationary = s.until_stationary;
  nj.cycles_planned = static_cast<int>(s.until_stationary ? s.max_cycles : s.cycles);
  // Loading to eps_max and unloading about as far back: an estimate
  // for the ETA only.
  nj.states_per_cycle = 2.0 * std::ceil(s.eps_max / s.strain_step);
  return nj;
}

}  // namespace

Result<std::vector<NewJob>> expand_sweep(const granlab::v1::SweepSpec& spec, const SweepLimits& lim) {
  if (Status s = check_scalars(spec, lim); !s.ok()) return s;
  const std::int64_t seeds = or_one(spec.seeds()), first_seed = or_one(spec.first_seed());
  GL_ASSIGN(const std::int64_t total, sweep_size(spec, seeds, lim));
  GL_ASSIGN(const json base, base_scene(spec));
  if (Status s = check_axes(spec, base); !s.ok()) return s;

  // The product, in the order of the axes.
  std::vector<NewJob> jobs;
  jobs.reserve(static_cast<size_t>(total));
  const int nm = std::max(1, spec.mu_size()), np = std::max(1, spec.polydispersity_size()),
            na = std::max(1, spec.angularity_size()), nr = std::max(1, spec.rotation_size());
  for (int im = 0; im < nm; ++im)
    for (int ip = 0; ip < np; ++ip)
      for (int ia = 0; ia < na; ++ia)
        for (int ir = 0; ir < nr; ++ir)
          for (std::int64_t k = 0; k < seeds; ++k) {
            GL_ASSIGN(NewJob nj, job_at(spec, base, im, ip, ia, ir, first_seed + k));
            jobs.push_back(std::move(nj));
          }
  return jobs;
}

}  // namespace granlab::server
