// Snapshots: which states get one, what they hold, their JSON row
// and its checks, and that a resumed run takes the same snapshots.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dem/protocol.h"
#include "dem/records_json.h"
#include "dem/snapshot_json.h"

namespace granlab {
namespace {

using nlohmann::json;

const char* kTiny =
    R"({"width_rmax": 10, "height_rmax": 30, "polydispersity": 0.5, "mu": 0.3, "rotation": false, "seed": 5,
        "cycles": 2, "strain_step": 0.01, "eps_max": 0.05, "relax_max_steps": 40000})";

struct Rec : ProtocolObserver {
  std::vector<StateRecord> states;
  std::vector<SnapshotRecord> snaps;
  std::vector<std::string> order;  // "state 3", "snapshot 3", "cycle 1", ...
  std::int64_t stop_at = -1;
  void on_state(const StateRecord& r) override {
    states.push_back(r);
    order.push_back("state " + std::to_string(r.index));
  }
  std::vector<CycleRecord> cycles;
  void on_cycle(const CycleRecord& c) override {
    cycles.push_back(c);
    order.push_back("cycle " + std::to_string(c.cycle));
  }
  void on_snapshot(const SnapshotRecord& s) override {
    snaps.push_back(s);
    order.push_back("snapshot " + std::to_string(s.index));
  }
  bool should_stop() override { return stop_at >= 0 && !states.empty() && states.back().index == stop_at; }
};

Scene tiny() {
  auto s = Scene::from_json(json::parse(kTiny));
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.value();
}

const Rec& reference() {
  static const std::unique_ptr<Rec> r = [] {
    auto rec = std::make_unique<Rec>();
    auto p = Protocol::create(tiny());
    EXPECT_TRUE(p.ok());
    EXPECT_TRUE(p->run(*rec).ok());
    return rec;
  }();
  return *r;
}

TEST(Snapshot, TakenAtTheDepositEachFinalLoadingStateAndEachCycleEnd) {
  const Rec& r = reference();
  std::vector<std::string> labels;
  for (const auto& s : r.snaps) labels.push_back(std::to_string(s.cycle) + ":" + s.label);
  EXPECT_EQ(labels, (std::vector<std::string>{"1:start", "1:final_load", "1:end", "2:final_load", "2:end"}));
  for (const auto& s : r.snaps) {
    const StateRecord& st = r.states.at(static_cast<std::size_t>(s.index));
    ASSERT_EQ(st.index, s.index);
    EXPECT_EQ(st.cycle, s.cycle);
    if (s.label == "final_load") {
      EXPECT_EQ(st.phase, Phase::kLoad);
      // The next state is an unloading one.
      EXPECT_EQ(r.states.at(static_cast<std::size_t>(s.index) + 1).phase, Phase::kUnload);
    }
    if (s.label == "end") {
      EXPECT_EQ(st.phase, Phase::kUnload);
    }
  }
  // Each snapshot follows its state and precedes the cycle row.
  for (std::size_t k = 0; k + 1 < r.order.size(); ++k)
    if (r.order[k].rfind("snapshot ", 0) == 0) {
      EXPECT_EQ(r.order[k - 1], "state " + r.order[k].substr(9));
    }
}

TEST(Snapshot, HoldsEveryParticleInsideTheCellAndTheStatesContacts) {
  const Rec& r = reference();
  for (const auto& s : r.snaps) {
    const StateRecord& st = r.states.at(static_cast<std::size_t>(s.index));
    ASSERT_EQ(s.x.size(), s.y.size());
    ASSERT_EQ(s.x.size(), s.group.size());
    std::map<int, int> per_group;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      EXPECT_GE(s.x[i], 0.0);
      EXPECT_LT(s.x[i], s.width);
      EXPECT_GT(s.r[i], 0.0);
      EXPECT_LE(s.r[i], s.r_max * (1 + 1e-12));
      ++per_group[s.group[i]];
    }
    EXPECT_EQ(per_group[0], st.m.n_grains);
    EXPECT_GT(per_group[1], 0);
    EXPECT_GT(per_group[2], 0);
    EXPECT_DOUBLE_EQ(s.face_bottom, st.m.face_bottom);
    EXPECT_DOUBLE_EQ(s.face_top, st.m.face_top);
    // The state's contact count is of contacts that involve a sample grain.
    std::int64_t with_sample = 0;
    for (std::size_t k = 0; k < s.ci.size(); ++k) {
      EXPECT_GE(s.fn[k], 0.0);
      EXPECT_LE(std::fabs(s.ft[k]), 0.3 * s.fn[k] * (1 + 1e-9) + 1e-300) << "Coulomb limit, mu = 0.3";
      with_sample += s.group[s.ci[k]] == 0 || s.group[s.cj[k]] == 0;
    }
    EXPECT_EQ(with_sample, st.m.contacts) << s.label << " of cycle " << s.cycle;
  }
  // Loaded states carry force; the deposit touches without overlap.
  EXPECT_GT(r.snaps.at(1).ci.size(), 0u);
}

// Format 2: lengths and forces to 9 significant digits, velocities and
// spins to 7, flags and grain counts exact.
TEST(SnapshotJson, RoundTripsToFloatPrecisionWithVelocitiesSpinsAndFlags) {
  const SnapshotRecord& s = reference().snaps.at(1);
  ASSERT_EQ(s.format, 2);
  const json j = to_json(s);
  EXPECT_EQ(j["type"], "snapshot");
  EXPECT_EQ(j["format"], 2);
  auto back = snapshot_from_json(json::parse(j.dump()));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->format, 2);
  ASSERT_EQ(back->x.size(), s.x.size());
  ASSERT_EQ(back->ci.size(), s.ci.size());
  EXPECT_EQ(back->label, s.label);
  EXPECT_EQ(back->cycle, s.cycle);
  EXPECT_EQ(back->index, s.index);
  auto near9 = [](double a, double b) { return std::fabs(a - b) <= 6e-9 * std::fabs(b) + 1e-300; };
  auto near7 = [](double a, double b) { return std::fabs(a - b) <= 6e-7 * std::fabs(b) + 1e-300; };
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    EXPECT_PRED2(near9, back->x[i], s.x[i]);
    EXPECT_PRED2(near9, back->y[i], s.y[i]);
    EXPECT_PRED2(near9, back->r[i], s.r[i]);
    EXPECT_PRED2(near7, back->vx[i], s.vx[i]);
    EXPECT_PRED2(near7, back->vy[i], s.vy[i]);
    EXPECT_PRED2(near7, back->spin[i], s.spin[i]);
    EXPECT_EQ(back->group[i], s.group[i]);
  }
  EXPECT_EQ(back->grain_contacts, s.grain_contacts);
  EXPECT_EQ(back->grain_rattler, s.grain_rattler);
  EXPECT_EQ(back->sliding, s.sliding);
  for (std::size_t k = 0; k < s.ci.size(); ++k) {
    EXPECT_EQ(back->ci[k], s.ci[k]);
    EXPECT_PRED2(near9, back->fn[k], s.fn[k]);
    EXPECT_PRED2(near9, back->ft[k], s.ft[k]);
    EXPECT_PRED2(near9, back->overlap[k], s.overlap[k]);
  }
  // Short decimals: a 10^4-grain row stays near 1.5 MB.
  EXPECT_LT(j.dump().size(), 110 * s.x.size() + 70 * s.ci.size()) << j["x"].dump().substr(0, 120);
}

// What the export reads beside the picture is the state's own: the grain
// counts and rattlers are measure()'s, the overlaps R_i + R_j - d, the
// sliding flags the Coulomb test, and a non-rotating scene has no spin.
TEST(Snapshot, CarriesTheStatesGrainCountsOverlapsAndSlidingFlags) {
  const Rec& r = reference();
  for (const auto& s : r.snaps) {
    const StateRecord& st = r.states.at(static_cast<std::size_t>(s.index));
    ASSERT_EQ(s.grain_contacts.size(), static_cast<std::size_t>(st.m.n_grains));
    std::int64_t rattlers = 0, zsum = 0;
    for (std::size_t g = 0; g < s.grain_contacts.size(); ++g) {
      rattlers += s.grain_rattler[g];
      zsum += s.grain_contacts[g];
    }
    EXPECT_EQ(rattlers, st.m.rattlers);
    EXPECT_NEAR(static_cast<double>(zsum) / st.m.n_grains, st.m.coordination, 1e-12);
    ASSERT_EQ(s.vx.size(), s.x.size());
    for (double w : s.spin) EXPECT_EQ(w, 0.0);
    for (std::size_t k = 0; k < s.ci.size(); ++k) {
      const double W = s.width;
      double dx = s.x[s.cj[k]] - s.x[s.ci[k]];
      dx -= W * std::round(dx / W);
      const double d = std::hypot(dx, s.y[s.cj[k]] - s.y[s.ci[k]]);
      // Tangencies (a gap within kTouchTolerance) count with overlap 0.
      const double sumr = s.r[s.ci[k]] + s.r[s.cj[k]];
      EXPECT_NEAR(s.overlap[k], std::max(0.0, sumr - d), kTouchTolerance * sumr);
      const bool at_limit = s.fn[k] > 0 && std::fabs(s.ft[k]) >= (1 - 1e-9) * 0.3 * s.fn[k];
      EXPECT_EQ(s.sliding[k] == 1, at_limit);
    }
  }
}

// Rows of older workers (format 1, no "format" key) still read, with the
// picture only; writing a format 1 record rounds as those rows were.
TEST(SnapshotJson, AFormat1RowReadsAsAPictureOnly) {
  SnapshotRecord s = reference().snaps.at(1);
  s.format = 1;
  json j = to_json(s);
  EXPECT_FALSE(j.contains("format"));
  EXPECT_FALSE(j.contains("vx"));
  auto back = snapshot_from_json(json::parse(j.dump()));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->format, 1);
  EXPECT_TRUE(back->vx.empty());
  EXPECT_TRUE(back->overlap.empty());
  EXPECT_TRUE(back->grain_rattler.empty());
  for (std::size_t i = 0; i < s.x.size(); ++i) EXPECT_NEAR(back->x[i], s.x[i], 0.6e-4 * s.r_max);
  for (std::size_t k = 0; k < s.ci.size(); ++k) EXPECT_NEAR(back->fn[k], s.fn[k], 5e-4 * std::fabs(s.fn[k]) + 1e-300);
  EXPECT_LT(j.dump().size(), 60 * s.x.size() + 40 * s.ci.size());
}

TEST(SnapshotJson, RejectsMalformedRowsNamingTheKey) {
  const json good = to_json(reference().snaps.at(1));
  auto expect_bad = [&](const std::function<void(json&)>& edit, const std::string& key) {
    json j = good;
    edit(j);
    auto r = snapshot_from_json(j);
    ASSERT_FALSE(r.ok()) << "accepted a row with a bad " << key;
    EXPECT_NE(r.status().message().find("'" + key), std::string::npos) << r.status().message();
  };
  expect_bad([](json& j) { j.erase("x"); }, "x");
  expect_bad([](json& j) { j["y"].erase(0); }, "y");
  expect_bad([](json& j) { j["group"][0] = 7; }, "group[0]");
  expect_bad([](json& j) { j["ci"][0] = 1 << 30; }, "ci[0]");
  expect_bad([](json& j) { j["fn"].push_back(1.0); }, "fn");
  expect_bad([](json& j) { j["label"] = "middle"; }, "label");
  expect_bad([](json& j) { j["width"] = -1; }, "width");
  expect_bad([](json& j) { j["type"] = "state"; }, "type");
  expect_bad([](json& j) { j["format"] = 3; }, "format");
  expect_bad([](json& j) { j["vx"].erase(0); }, "vx");
  expect_bad([](json& j) { j.erase("spin"); }, "spin");
  expect_bad([](json& j) { j["overlap"].push_back(0.1); }, "overlap");
  expect_bad([](json& j) { j["sliding"][0] = 2; }, "sliding[0]");
  expect_bad([](json& j) { j["grain_rattler"].erase(0); }, "grain_rattler");
  expect_bad([](json& j) { j["grain_contacts"][0] = -1; }, "grain_contacts[0]");
}

// The cycle row's loop work is the trapezoid sum of sigma_yy d eps_yy along
// the states, from the state the cycle starts at (the deposit for cycle 1,
// else the previous cycle's last) to its last; the ratchet is the strain
// between those two. Loading does positive work and unloading gives part
// of it back, so a loop dissipates: 0 < W < the loading branch's work.
TEST(ProtocolCycle, LoopWorkAndRatchetFollowTheStatesPath) {
  const Rec& r = reference();
  ASSERT_EQ(r.cycles.size(), 2u);
  std::size_t k = 0;
  double eps_start = r.states.at(0).m.eps_yy;
  for (const CycleRecord& c : r.cycles) {
    double work = 0, loading = 0;
    const StateMeasure* prev = k == 0 ? nullptr : &r.states.at(k - 1).m;
    for (; k < r.states.size() && r.states[k].cycle == c.cycle; ++k) {
      const StateMeasure& m = r.states[k].m;
      if (prev) {
        const double dw = 0.5 * (m.sigma_yy + prev->sigma_yy) * (m.eps_yy - prev->eps_yy);
        work += dw;
        if (r.states[k].phase == Phase::kLoad) loading += dw;
      }
      prev = &m;
    }
    ASSERT_TRUE(c.loop_work && c.strain_ratchet) << "cycle " << c.cycle;
    EXPECT_NEAR(*c.loop_work, work, 1e-9 * std::fabs(work));
    EXPECT_GT(*c.loop_work, 0.0);
    EXPECT_LT(*c.loop_work, loading);
    EXPECT_DOUBLE_EQ(*c.strain_ratchet, prev->eps_yy - eps_start);
    eps_start = prev->eps_yy;
  }
  const json row = to_json(r.cycles.at(1));
  EXPECT_NEAR(row["loop_work_mj_m3"].get<double>(), *r.cycles.at(1).loop_work * 1e-6, 1e-15);
}

TEST(Snapshot, AResumedRunTakesTheSameSnapshots) {
  const Rec& ref = reference();
  // Stop right after the first cycle's final loading state, checkpoint, resume.
  Rec first;
  first.stop_at = ref.snaps.at(1).index;
  auto p = Protocol::create(tiny());
  ASSERT_TRUE(p.ok());
  ASSERT_TRUE(p->run(first).ok());
  const std::string ck = p->checkpoint();
  auto q = Protocol::resume(tiny(), ck);
  ASSERT_TRUE(q.ok()) << q.status().ToString();
  Rec rest;
  ASSERT_TRUE(q->run(rest).ok());
  std::vector<SnapshotRecord> all = first.snaps;
  all.insert(all.end(), rest.snaps.begin(), rest.snaps.end());
  ASSERT_EQ(all.size(), ref.snaps.size());
  for (std::size_t k = 0; k < all.size(); ++k) EXPECT_EQ(to_json(all[k]).dump(), to_json(ref.snaps[k]).dump());
}

}  // namespace
}  // namespace granlab
