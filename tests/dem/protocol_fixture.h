// The protocol tests' observer, scene parser and the tiny reference run,
// shared by test_protocol.cc and test_protocol_checkpoint.cc.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dem/protocol.h"
#include "dem/records_json.h"
#include "dem/scene.h"

namespace granlab::protocol_test {

using nlohmann::json;

// Collects every record as JSON (in order) plus the typed state records;
// stops when `stop` says so (after a state, or after a cycle record when
// stop_after_cycle is set).
class Collector : public ProtocolObserver {
 public:
  std::vector<json> rows;
  std::vector<StateRecord> states;
  std::vector<CycleRecord> cycles;
  std::vector<JobRecord> jobs;
  std::function<bool(const Collector&)> stop;
  bool cycle_just_ended = false;

  void on_state(const StateRecord& r) override {
    cycle_just_ended = false;
    states.push_back(r);
    rows.push_back(to_json(r));
  }
  void on_cycle(const CycleRecord& c) override {
    cycle_just_ended = true;
    cycles.push_back(c);
    rows.push_back(to_json(c));
  }
  void on_job(const JobRecord& j) override {
    jobs.push_back(j);
    rows.push_back(to_json(j));
  }
  bool should_stop() override { return stop && stop(*this); }
};

// Rows without their wall-time fields (the only nondeterministic ones),
// dumped: the byte-for-byte comparison form.
inline std::vector<std::string> dumps_without_wall(const std::vector<json>& rows) {
  std::vector<std::string> out;
  for (json r : rows) {
    r.erase("wall_s");
    out.push_back(r.dump());
  }
  return out;
}

inline Scene parse_or_die(const std::string& text) {
  auto s = Scene::parse(text);
  if (!s.ok()) ADD_FAILURE() << s.status().ToString();
  return std::move(s).value();
}

// A tiny scene (~50 sample grains, two short cycles; <1 s per run). It keeps
// the numerics it was written with (the defaults before the accuracy study:
// dt_safety 0.05, kinetic_ratio < 1e-6) explicitly: at the new defaults the
// smallest loading stress of a cycle is 554 Pa, below the 1 kPa that
// BulkFitReferenceStressIsAPhysicalStress takes as physical.
inline constexpr const char* kTiny =
    R"({"width_rmax": 10, "height_rmax": 30, "polydispersity": 0.5, "mu": 0.3, "rotation": true, "seed": 3,
        "cycles": 2, "strain_step": 0.01, "eps_max": 0.05, "relax_max_steps": 40000,
        "dt_safety": 0.05, "relax_criterion": "kinetic_ratio", "relax_tol": 1e-6})";

inline const Collector& tiny_reference() {
  static const std::unique_ptr<Collector> ref = [] {
    auto c = std::make_unique<Collector>();
    auto p = Protocol::create(parse_or_die(kTiny));
    EXPECT_TRUE(p.ok()) << p.status().ToString();
    if (p.ok()) {
      const Status st = p->run(*c);
      EXPECT_TRUE(st.ok()) << st.ToString();
      EXPECT_TRUE(p->finished());
    }
    return c;
  }();
  return *ref;
}

}  // namespace granlab::protocol_test
