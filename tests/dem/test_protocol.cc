// The study's protocol end to end (docs/physics.md, Protocol, Measurements):
// loading/unloading cycles on small deposited packings, the JSON output
// contract, the two sigma_xx methods, determinism and continuous loading
// (checkpoint round trips: test_protocol_checkpoint.cc). Scenes are small
// (<= ~900 grains) so the whole file runs in well under a minute in Release.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dem/protocol.h"
#include "dem/records_json.h"
#include "dem/rng.h"
#include "dem/scene.h"
#include "protocol_fixture.h"

namespace granlab {
namespace {

using namespace protocol_test;

// Spearman rank correlation (ties by average rank).
double spearman(const std::vector<double>& a, const std::vector<double>& b) {
  auto ranks = [](const std::vector<double>& v) {
    std::vector<std::size_t> idx(v.size());
    std::iota(idx.begin(), idx.end(), 0);
    std::sort(idx.begin(), idx.end(), [&](std::size_t i, std::size_t j) { return v[i] < v[j]; });
    std::vector<double> r(v.size());
    for (std::size_t k = 0; k < idx.size();) {
      std::size_t e = k;
      while (e + 1 < idx.size() && v[idx[e + 1]] == v[idx[k]]) ++e;
      for (std::size_t q = k; q <= e; ++q) r[idx[q]] = 0.5 * static_cast<double>(k + e);
      k = e + 1;
    }
    return r;
  };
  const auto ra = ranks(a), rb = ranks(b);
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / n, mb = std::accumulate(rb.begin(), rb.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

// A finite JSON number, or null accompanied by a non-empty reason string.
void expect_number_or_null_with_reason(const json& row, const std::string& key, const std::string& reason_key) {
  ASSERT_TRUE(row.contains(key)) << key << " missing in " << row.dump().substr(0, 300);
  const json& v = row[key];
  if (v.is_null()) {
    ASSERT_TRUE(row.contains(reason_key)) << key << " is null without " << reason_key;
    ASSERT_TRUE(row[reason_key].is_string());
    EXPECT_FALSE(row[reason_key].get<std::string>().empty()) << reason_key << " is empty";
  } else {
    ASSERT_TRUE(v.is_number()) << key << " = " << v.dump();
    EXPECT_TRUE(std::isfinite(v.get<double>())) << key;
  }
}

// Output-contract and bookkeeping checks common to every complete job.
void check_contract(const Collector& c, const Scene& sc) {
  ASSERT_FALSE(c.rows.empty());
  ASSERT_EQ(c.jobs.size(), 1u);
  EXPECT_EQ(c.rows.back()["type"], "job");
  std::int64_t expect_index = 0;
  int cycle = 1;
  std::size_t cycles_seen = 0;
  for (const json& r : c.rows) {
    ASSERT_TRUE(r.contains("type"));
    const std::string type = r["type"];
    if (type == "state") {
      for (const char* k : {"type", "cycle", "phase", "index", "eps_yy", "sigma_yy_mpa", "sigma_xx_mpa", "sigma_xx_lw_mpa",
                            "coordination", "porosity", "entropy", "max_overlap", "steps", "converged"})
        ASSERT_TRUE(r.contains(k)) << "state row lacks " << k << ": " << r.dump().substr(0, 300);
      for (const char* k : {"eps_yy", "sigma_yy_mpa", "sigma_xx_mpa", "sigma_xx_lw_mpa", "coordination", "porosity",
                            "entropy", "max_overlap"})
        ASSERT_TRUE(r[k].is_number()) << k << " is not a number at state " << r["index"];
      EXPECT_TRUE(r["converged"].is_boolean());
      EXPECT_TRUE(r["steps"].is_number_integer());
      EXPECT_TRUE(r["phase"] == "load" || r["phase"] == "unload");
      // Indices 0, 1, 2, ... without gaps; cycles in order.
      EXPECT_EQ(r["index"].get<std::int64_t>(), expect_index) << "state indices must have no gaps";
      ++expect_index;
      EXPECT_EQ(r["cycle"].get<int>(), cycle);
    } else if (type == "cycle") {
      for (const char* k : {"mu_m", "cohesion_mpa", "k_final_mpa", "k0_mpa", "a_mpa", "alpha", "coordination",
                            "porosity", "entropy"})
        ASSERT_TRUE(r.contains(k)) << "cycle row lacks " << k;
      expect_number_or_null_with_reason(r, "mu_m", "mohr_error");
      expect_number_or_null_with_reason(r, "cohesion_mpa", "mohr_error");
      expect_number_or_null_with_reason(r, "k_final_mpa", "k_fit_error");
      for (const char* k : {"k0_mpa", "a_mpa", "alpha"}) expect_number_or_null_with_reason(r, k, "k_fit_error");
      EXPECT_EQ(r["cycle"].get<int>(), cycle);
      ++cycle;
      ++cycles_seen;
    } else {
      EXPECT_EQ(type, "job");
      for (const char* k : {"cycles", "limit_cycle", "phi_min_deg", "wall_s"}) ASSERT_TRUE(r.contains(k)) << k;
      EXPECT_TRUE(r["limit_cycle"].is_null() || r["limit_cycle"].is_number_integer());
      if (r["phi_min_deg"].is_null()) {
        ASSERT_TRUE(r.contains("phi_min_reason"));
        EXPECT_FALSE(r["phi_min_reason"].get<std::string>().empty());
      } else {
        EXPECT_TRUE(std::isfinite(r["phi_min_deg"].get<double>()));
      }
      EXPECT_EQ(r["cycles"].get<std::int64_t>(), sc.cycles);
      EXPECT_EQ(r["states"].get<std::int64_t>(), expect_index);
    }
  }
  EXPECT_EQ(cycles_seen, static_cast<std::size_t>(sc.cycles));
  // The last state of a cycle is the first of the next and is reported
  // once: the next cycle starts one strain step further, at cycle_index 1.
  for (std::size_t k = 1; k < c.states.size(); ++k) {
    const StateRecord &a = c.states[k - 1], &b = c.states[k];
    if (b.cycle == a.cycle) {
      EXPECT_EQ(b.cycle_index, a.cycle_index + 1);
      continue;
    }
    EXPECT_EQ(b.cycle, a.cycle + 1);
    EXPECT_EQ(a.phase, Phase::kUnload);
    EXPECT_EQ(b.phase, Phase::kLoad);
    EXPECT_EQ(b.cycle_index, 1) << "cycle " << b.cycle << " re-reported the shared state";
    EXPECT_NEAR(b.m.eps_yy - a.m.eps_yy, sc.strain_step, 1e-9) << "cycle " << b.cycle << " must start one step on";
  }
  // docs/physics.md, Protocol: a state is flagged converged iff its criterion
  // met the tolerance; one that hit the step cap says so.
  for (std::size_t k = 0; k < c.states.size(); ++k) {
    const StateRecord& s = c.states[k];
    EXPECT_EQ(s.converged, s.criterion < sc.relax_tol) << "state " << s.index << " criterion " << s.criterion;
    EXPECT_LE(s.steps, sc.relax_max_steps);
    if (sc.loading == LoadingMode::kStepwise && !s.converged) {
      EXPECT_EQ(s.steps, sc.relax_max_steps) << "state " << s.index << " stopped early without converging";
    }
  }
}

struct Branch {
  std::vector<double> eps, sigma;
};
Branch branch(const Collector& c, int cycle, Phase phase) {
  Branch b;
  for (const auto& s : c.states)
    if (s.cycle == cycle && s.phase == phase) {
      b.eps.push_back(s.m.eps_yy);
      b.sigma.push_back(s.m.sigma_yy);
    }
  return b;
}

// --- 1. A small scene end to end ----------------------------------------------

// Cycle cyc's loading branch rises to eps_max and its unloading branch closes
// a hysteresis loop below it.
void expect_hysteresis_loop(const Collector& c, const Scene& sc, int cyc) {
  const Branch load = branch(c, cyc, Phase::kLoad), unload = branch(c, cyc, Phase::kUnload);
  ASSERT_GE(load.eps.size(), 20u);
  ASSERT_GE(unload.eps.size(), 5u);
  // Loading reaches eps_max and sigma_yy grows with eps_yy. Slip events
  // may drop the stress now and then: require a strong rank correlation
  // (0.98), rare drops (<= 10% of the steps, each < 10% of the stress)
  // and the final stress far above the first states' (x10).
  EXPECT_NEAR(load.eps.back(), sc.eps_max, 1e-9) << "cycle " << cyc;
  EXPECT_GT(spearman(load.eps, load.sigma), 0.98) << "cycle " << cyc;
  int drops = 0;
  for (std::size_t k = 1; k < load.sigma.size(); ++k)
    if (load.sigma[k] < load.sigma[k - 1]) {
      ++drops;
      EXPECT_GT(load.sigma[k], 0.9 * load.sigma[k - 1]) << "cycle " << cyc << " loading state " << k;
    }
  EXPECT_LE(drops, static_cast<int>(load.sigma.size() / 10)) << "cycle " << cyc;
  const double early = *std::max_element(load.sigma.begin(), load.sigma.begin() + 3);
  EXPECT_GT(load.sigma.back(), 10.0 * early) << "cycle " << cyc;
  // Unloading ends below sigma_unload, complete.
  EXPECT_LT(unload.sigma.back(), sc.sigma_unload_mpa * 1e6);
  EXPECT_TRUE(c.cycles[cyc - 1].complete);
  // Hysteresis: at equal strain (the same strain grid, 1e-6), unloading
  // lies below loading: each pair below loading + 1% (room for a slip
  // event), and the loop has an area: the mean gap is > 5% of the mean
  // loading stress (friction locks in strain; the study's loops are wide).
  double gap = 0, ref = 0;
  int matched = 0;
  for (std::size_t u = 0; u < unload.eps.size(); ++u)
    for (std::size_t l = 0; l < load.eps.size(); ++l)
      if (std::fabs(unload.eps[u] - load.eps[l]) < 1e-6) {
        ++matched;
        EXPECT_LT(unload.sigma[u], 1.01 * load.sigma[l]) << "cycle " << cyc << " eps " << unload.eps[u];
        gap += load.sigma[l] - unload.sigma[u];
        ref += load.sigma[l];
      }
  EXPECT_GE(matched, static_cast<int>(unload.eps.size()) - 2) << "the branches share the strain grid";
  EXPECT_GT(gap, 0.05 * ref) << "cycle " << cyc << ": no hysteresis loop";
}

void expect_relaxed_states(const Collector& c, const Scene& sc) {
  // A relaxed state is in force balance: the two pistons carry the same
  // load (2%: the relaxation tolerance KE/EE < 1e-6 leaves ~0.5% at most).
  for (const auto& s : c.states)
    if (s.converged && s.m.sigma_yy > 10e6) {
      EXPECT_NEAR(s.m.sigma_yy_top, s.m.sigma_yy_bottom, 0.02 * s.m.sigma_yy) << "state " << s.index;
    }

  // Converged everywhere except, possibly, at the unloaded end: stepwise
  // relaxation is slowest near zero stress (docs/benchmarks.md, The protocol:
  // where the steps go), and there a non-converged state is allowed, flagged
  // (checked in check_contract).
  for (const auto& s : c.states)
    if (!s.converged) {
      EXPECT_EQ(s.phase, Phase::kUnload) << "state " << s.index;
      EXPECT_LT(s.m.sigma_yy, 2.0 * sc.sigma_unload_mpa * 1e6) << "state " << s.index;
    }
}

void expect_cycle_analysis(const Collector& c, const Scene& sc) {
  // Per-cycle analysis.
  for (std::size_t k = 0; k < c.cycles.size(); ++k) {
    const CycleRecord& cy = c.cycles[k];
    ASSERT_TRUE(cy.bulk.has_value()) << cy.bulk_error;
    EXPECT_GT(cy.bulk->k_final, 0.0);
    EXPECT_TRUE(std::isfinite(cy.bulk->k_final));
    EXPECT_GE(cy.entropy, 0.0);
    EXPECT_LE(cy.entropy, std::log(static_cast<double>(sc.angle_bins)));
    EXPECT_GT(cy.coordination, 2.0);
    EXPECT_LT(cy.coordination, 6.0);
    EXPECT_GT(cy.porosity, 0.0);
    EXPECT_LT(cy.porosity, 0.3);
    // The cycle's values are those of its final loading state.
    const StateRecord* last_load = nullptr;
    for (const auto& s : c.states)
      if (s.cycle == cy.cycle && s.phase == Phase::kLoad) last_load = &s;
    ASSERT_NE(last_load, nullptr);
    EXPECT_EQ(cy.coordination, last_load->m.coordination);
    EXPECT_EQ(cy.porosity, last_load->m.porosity);
    EXPECT_EQ(cy.entropy, last_load->m.entropy);
    EXPECT_NEAR(last_load->m.eps_yy, sc.eps_max, 1e-9);
  }
  const CycleRecord& last = c.cycles.back();
  ASSERT_TRUE(last.mohr.has_value()) << last.mohr_error;
  EXPECT_TRUE(std::isfinite(last.mohr->mu));
  EXPECT_GT(last.mohr->mu, 0.0);
  // Final loading states: coordination, porosity in range in every state row.
  for (const auto& s : c.states)
    if (s.phase == Phase::kLoad && s.m.eps_yy > sc.eps_max - 0.02) {
      EXPECT_GT(s.m.coordination, 2.0);
      EXPECT_LT(s.m.coordination, 6.0);
      EXPECT_GT(s.m.porosity, 0.0);
      EXPECT_LT(s.m.porosity, 0.3);
      EXPECT_GE(s.m.entropy, 0.0);
      EXPECT_LE(s.m.entropy, std::log(static_cast<double>(sc.angle_bins)));
    }
}

TEST(ProtocolSmallScene, CyclesShowLoadingHysteresisAndTheContract) {
  const Scene sc = parse_or_die(
      R"({"width_rmax": 20, "height_rmax": 40, "polydispersity": 0.5, "mu": 0.3, "rotation": true, "cycles": 2})");
  auto p = Protocol::create(sc);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  Collector c;
  const Status st = p->run(c);
  ASSERT_TRUE(st.ok()) << st.ToString();
  ASSERT_TRUE(p->finished());
  check_contract(c, sc);
  ASSERT_EQ(c.cycles.size(), 2u);
  for (int cyc = 1; cyc <= 2; ++cyc) ASSERT_NO_FATAL_FAILURE(expect_hysteresis_loop(c, sc, cyc));
  expect_relaxed_states(c, sc);
  expect_cycle_analysis(c, sc);
}

// A failed fit is null with a reason in JSON, never a number.
TEST(ProtocolJson, FailedFitsAreNullWithAReason) {
  CycleRecord c;
  c.cycle = 3;
  c.mohr_error = "needs at least 2 states";
  c.mohr_c0_error = "needs at least 1 state";
  c.bulk_error = "needs at least 2 loading states";
  const json j = to_json(c);
  for (const char* k : {"mu_m", "cohesion_mpa", "k_final_mpa", "k0_mpa", "a_mpa", "alpha"}) {
    ASSERT_TRUE(j.contains(k)) << k;
    EXPECT_TRUE(j[k].is_null()) << k;
  }
  EXPECT_EQ(j["mohr_error"], c.mohr_error);
  EXPECT_EQ(j["k_fit_error"], c.bulk_error);
  EXPECT_TRUE(j["mu_m_c0"].is_null());
  EXPECT_EQ(j["mohr_c0_error"], c.mohr_c0_error);
  // A curve without a power-law fit: K_final is a number, the fit is null
  // with the fit's reason.
  BulkModulusAnalysis b;
  b.k_final = 1e9;
  b.fit_status = Status::FailedPrecondition("alpha on the edge of its range");
  c.bulk = b;
  const json k = to_json(c);
  EXPECT_EQ(k["k_final_mpa"], 1000.0);
  for (const char* key : {"k0_mpa", "a_mpa", "alpha"}) EXPECT_TRUE(k[key].is_null()) << key;
  EXPECT_EQ(k["k_fit_error"], "alpha on the edge of its range");
}

// --- 2. sigma_xx: the study's line vs Love–Weber ---------------------------------

// In a relaxed packing under load both measure the same horizontal stress
// (docs/physics.md, Measurements). They differ by the fluctuation of the
// force across one line (piston friction varies along x) and by how the
// contacts with piston grains are counted (a boundary term of relative size
// ~ R / h); in a 40 x 60 Rmax box both are a few %, so 5% (the brief's bound)
// must hold.
TEST(ProtocolStress, LineMethodAndLoveWeberAgreeUnderLoad) {
  const Scene sc = parse_or_die(
      R"({"width_rmax": 40, "height_rmax": 60, "polydispersity": 0.5, "mu": 0.3, "rotation": true,
          "cycles": 1, "strain_step": 0.01})");
  auto p = Protocol::create(sc);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  Collector c;
  c.stop = [](const Collector& o) { return o.states.back().m.eps_yy >= 0.10 - 1e-9; };
  ASSERT_TRUE(p->run(c).ok());
  int compared = 0;
  for (const auto& s : c.states) {
    if (s.m.eps_yy < 0.05 - 1e-9) continue;
    ASSERT_TRUE(s.converged) << "state " << s.index;
    const double line = s.m.sigma_xx_line, lw = s.m.lw_xx;
    EXPECT_GT(lw, 0.0);
    EXPECT_LT(lw, s.m.sigma_yy) << "uniaxial loading: sigma_xx < sigma_yy";
    EXPECT_NEAR(line, lw, 0.05 * lw) << "eps " << s.m.eps_yy << ": line " << line << " Pa, Love-Weber " << lw << " Pa";
    // Love–Weber's yy agrees with the pistons' stress the same way.
    EXPECT_NEAR(s.m.lw_yy, s.m.sigma_yy, 0.05 * s.m.sigma_yy) << "eps " << s.m.eps_yy;
    ++compared;
  }
  EXPECT_GE(compared, 5);
}

// --- 4. determinism ----------------------------------------------------------------

TEST(ProtocolDeterminism, TwoRunsGiveIdenticalRows) {
  const Collector& ref = tiny_reference();
  auto p = Protocol::create(parse_or_die(kTiny));
  ASSERT_TRUE(p.ok());
  Collector c;
  ASSERT_TRUE(p->run(c).ok());
  EXPECT_EQ(dumps_without_wall(c.rows), dumps_without_wall(ref.rows));
  check_contract(c, parse_or_die(kTiny));
  // Not vacuous: the rows carry real numbers and wall_s was the only field
  // dropped.
  ASSERT_FALSE(c.rows.empty());
  EXPECT_GT(c.states.back().steps, 0);
  for (const json& r : c.rows) EXPECT_TRUE(r.contains("wall_s"));
}

// The bulk-modulus fit's reference stress sigma0 (docs/physics.md, Fits;
// Eq. 7) is the cycle's smallest loading stress. The deposited packing
// (state 0) has touching contacts and zero stress by construction, so its
// measured sigma_yy is rounding (~1e-13 Pa); taking that as sigma0 makes
// (sigma/sigma0 - 1) ~ 1e21 and the fitted prefactor a meaningless number
// of rounding. A physical sigma0 in a packing of GPa-modulus grains is at
// least ~1 kPa (1 kPa corresponds to overlaps of ~3e-6 R): the first loaded
// state of the tiny scene carries ~30 MPa.
TEST(ProtocolAnalysis, BulkFitReferenceStressIsAPhysicalStress) {
  const Collector& ref = tiny_reference();
  ASSERT_FALSE(ref.cycles.empty());
  for (const CycleRecord& cy : ref.cycles) {
    ASSERT_TRUE(cy.bulk.has_value()) << cy.bulk_error;
    EXPECT_GT(cy.bulk->sigma0, 1e3) << "cycle " << cy.cycle << ": sigma0 = " << cy.bulk->sigma0 << " Pa";
  }
}

// --- 5. continuous loading --------------------------------------------------------

// Pistons move at the speed of the target inertial number, a state sampled
// every strain_step (docs/physics.md, Continuous loading; protocol.h): finite
// values, sigma_yy increasing, the strain advancing by one step per state, and
// the time per state following I = eps_dot (2 R_av) sqrt(rho / P) with P the
// previous state's sigma_yy floored at sigma_unload.
TEST(ProtocolContinuous, ShortLoadingRunIsFiniteAndLoads) {
  const Scene sc = parse_or_die(
      R"({"width_rmax": 20, "height_rmax": 40, "polydispersity": 0.5, "mu": 0.3, "rotation": true,
          "cycles": 1, "loading": "continuous"})");
  auto p = Protocol::create(sc);
  ASSERT_TRUE(p.ok());
  Collector c;
  c.stop = [](const Collector& o) { return o.states.size() >= 25; };
  ASSERT_TRUE(p->run(c).ok());
  ASSERT_EQ(c.states.size(), 25u);
  std::vector<double> eps, sigma;
  for (std::size_t k = 0; k < c.states.size(); ++k) {
    const StateRecord& s = c.states[k];
    const json j = to_json(s);
    for (const char* key : {"eps_yy", "sigma_yy_mpa", "sigma_xx_mpa", "sigma_xx_lw_mpa", "coordination", "porosity",
                            "entropy", "max_overlap", "kinetic_j", "elastic_j", "criterion"})
      ASSERT_TRUE(j[key].is_number()) << key << " at state " << k << ": " << j[key].dump();
    EXPECT_EQ(s.phase, Phase::kLoad);
    EXPECT_EQ(s.converged, s.criterion < sc.relax_tol);
    eps.push_back(s.m.eps_yy);
    sigma.push_back(s.m.sigma_yy);
    if (k == 0) continue;
    // Each state advances the strain by one step (the step count is rounded
    // up, so by at most a little more: 2%).
    const double de = s.m.eps_yy - c.states[k - 1].m.eps_yy;
    EXPECT_GE(de, sc.strain_step * (1 - 1e-9)) << "state " << k;
    EXPECT_LE(de, sc.strain_step * 1.02) << "state " << k;
    // Time per state from the inertial number, within the one-step rounding.
    const double pressure = std::max(c.states[k - 1].m.sigma_yy, sc.sigma_unload_mpa * 1e6);
    const double rate = sc.inertial_number * std::sqrt(pressure / sc.rho) / (2 * sc.r_av);
    const double want = sc.strain_step / rate;
    const double got = s.sim_time - c.states[k - 1].sim_time;
    EXPECT_NEAR(got, want, 1.5 * s.dt + 1e-9 * want) << "state " << k;
  }
  EXPECT_GT(spearman(eps, sigma), 0.98);
  EXPECT_GT(sigma.back(), 10.0 * sigma[2]);
  EXPECT_GT(sigma.back(), 0.0);
}

}  // namespace
}  // namespace granlab
