#include "dem/records_json.h"

#include <cmath>

#include "dem/math_constants.h"

namespace granlab {
namespace {

constexpr double kMPa = 1e-6;
constexpr double kDeg = 180.0 / kPi;

// Non-finite numbers cannot be JSON numbers; they become null.
nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
template <class T>
nlohmann::json opt(const std::optional<T>& v, double scale = 1.0) {
  return v ? num(*v * scale) : nlohmann::json(nullptr);
}

}  // namespace

nlohmann::json to_json(const StateRecord& r) {
  const StateMeasure& m = r.m;
  nlohmann::json j = {
      {"type", "state"},
      {"cycle", r.cycle},
      {"phase", phase_name(r.phase)},
      {"index", r.index},
      {"cycle_index", r.cycle_index},
      {"eps_yy", num(m.eps_yy)},
      {"sigma_yy_mpa", num(m.sigma_yy * kMPa)},
      {"sigma_yy_top_mpa", num(m.sigma_yy_top * kMPa)},
      {"sigma_yy_bottom_mpa", num(m.sigma_yy_bottom * kMPa)},
      {"sigma_xx_mpa", num(m.sigma_xx_line * kMPa)},
      {"sigma_xx_err_mpa", num(m.sigma_xx_line_err * kMPa)},
      {"line_cuts", m.line_cuts},
      {"sigma_xx_lw_mpa", num(m.lw_xx * kMPa)},
      {"sigma_yy_lw_mpa", num(m.lw_yy * kMPa)},
      {"sigma_xy_lw_mpa", num(m.lw_xy * kMPa)},
      {"coordination", num(m.coordination)},
      {"coordination_no_rattlers", num(m.coordination_no_rattlers)},
      {"rattlers", m.rattlers},
      {"porosity", num(m.porosity)},
      {"entropy", num(m.entropy)},
      {"contacts", m.contacts},
      {"grains", m.n_grains},
      {"mean_overlap", num(m.overlap_mean)},
      {"max_overlap", num(m.overlap_max)},
      {"height_m", num(m.height)},
      {"kinetic_j", num(m.kinetic)},
      {"elastic_j", num(m.elastic)},
      {"steps", r.steps},
      {"sim_time_s", num(r.sim_time)},
      {"dt_s", num(r.dt)},
      {"criterion", num(r.criterion)},
      {"converged", r.converged},
      {"angle_counts", m.angle_counts},
      {"overlap_counts", m.overlap_counts},
      {"overlap_overflow", m.overlap_overflow},
      {"wall_s", r.wall_s},
  };
  // Why mu_M is what it is: the sample-sample contacts' anisotropies
  // (fabric.h) and the measures granular mechanics reads beside them.
  const Fabric& f = m.fabric;
  const double lw_sum = m.lw_yy + m.lw_xx;
  j["mechanical_coordination"] = num(m.mechanical_coordination);
  j["rattler_fraction"] = num(m.rattler_fraction);
  j["k0"] = m.sigma_yy > 0 ? num(m.sigma_xx_line / m.sigma_yy) : nlohmann::json(nullptr);
  j["fabric_contacts"] = num(f.contacts);
  j["a_c"] = num(f.contact.a);
  j["theta_c_deg"] = num(f.contact.theta * kDeg);
  j["a_n"] = num(f.normal_force.a);
  j["theta_n_deg"] = num(f.normal_force.theta * kDeg);
  j["a_t"] = num(f.tangential_force.a);
  j["theta_t_deg"] = num(f.tangential_force.theta * kDeg);
  j["a_l"] = num(f.branch.a);
  j["theta_l_deg"] = num(f.branch.theta * kDeg);
  j["q_over_p_sff"] = num(f.sff_q_over_p);
  j["q_over_p_lw"] = lw_sum != 0 ? num((m.lw_yy - m.lw_xx) / lw_sum) : nlohmann::json(nullptr);
  j["sliding_fraction"] = num(f.sliding_fraction);
  j["strong_share"] = num(f.strong_share);
  j["mean_fn_n"] = num(f.mean_fn);
  j["fn_hist"] = f.fn_hist;  // P(fn/<fn>) in bins of 0.2 from 0, weighted counts
  j["fn_overflow"] = num(f.fn_overflow);
  return j;
}

nlohmann::json to_json(const CycleRecord& c) {
  nlohmann::json j = {{"type", "cycle"},
                      {"cycle", c.cycle},
                      {"complete", c.complete},
                      {"load_states", c.load_states},
                      {"unload_states", c.unload_states},
                      {"coordination", num(c.coordination)},
                      {"porosity", num(c.porosity)},
                      {"entropy", num(c.entropy)},
                      {"stationary", c.stationary},
                      {"mu_m_drift", opt(c.drift.mu_m)},
                      {"porosity_drift", opt(c.drift.porosity)},
                      {"coordination_drift", opt(c.drift.coordination)},
                      {"steps", c.steps},
                      {"wall_s", c.wall_s}};
  if (c.mohr) {
    j["mu_m"] = num(c.mohr->mu);
    j["mu_m_stderr"] = opt(c.mohr->mu_stderr);
    j["phi_m_deg"] = num(c.mohr->phi * kDeg);
    j["cohesion_mpa"] = num(c.mohr->cohesion * kMPa);
    j["cohesion_stderr_mpa"] = opt(c.mohr->cohesion_stderr, kMPa);
    j["mohr_r2"] = opt(c.mohr->r_squared);
    j["mohr_rms_mpa"] = num(c.mohr->residual_rms * kMPa);
  } else {
    for (const char* k : {"mu_m", "mu_m_stderr", "phi_m_deg", "cohesion_mpa", "cohesion_stderr_mpa", "mohr_r2",
                          "mohr_rms_mpa"})
      j[k] = nullptr;
    j["mohr_error"] = c.mohr_error;
  }
  if (c.mohr_lw) {
    j["mu_m_lw"] = num(c.mohr_lw->mu);
    j["mu_m_lw_stderr"] = opt(c.mohr_lw->mu_stderr);
    j["cohesion_lw_mpa"] = num(c.mohr_lw->cohesion * kMPa);
  } else {
    j["mu_m_lw"] = j["mu_m_lw_stderr"] = j["cohesion_lw_mpa"] = nullptr;
    j["mohr_lw_error"] = c.mohr_lw_error;
  }
  if (c.mohr_c0) {
    j["mu_m_c0"] = num(c.mohr_c0->mu);
    j["mohr_c0_rms_mpa"] = num(c.mohr_c0->residual_rms * kMPa);
  } else {
    j["mu_m_c0"] = nullptr;
    j["mohr_c0_error"] = c.mohr_c0_error;
  }
  if (c.bulk) {
    j["k_final_mpa"] = num(c.bulk->k_final * kMPa);
    j["sigma0_mpa"] = num(c.bulk->sigma0 * kMPa);
    nlohmann::json curve = nlohmann::json::array();
    for (const auto& pnt : c.bulk->curve) curve.push_back({num(pnt.sigma_yy * kMPa), num(pnt.k * kMPa)});
    j["k_curve_mpa"] = curve;  // [[sigma_yy, K], ...] at increment midpoints
    if (c.bulk->fit) {
      j["k0_mpa"] = num(c.bulk->fit->k0 * kMPa);
      j["a_mpa"] = num(c.bulk->fit->a * kMPa);
      j["alpha"] = num(c.bulk->fit->alpha);
      j["k_fit_rms_mpa"] = num(c.bulk->fit->residual_rms * kMPa);
      j["k_fit_converged"] = c.bulk->fit->converged;
    } else {
      j["k0_mpa"] = j["a_mpa"] = j["alpha"] = nullptr;
      j["k_fit_error"] = c.bulk->fit_status.message();
    }
  } else {
    j["k_final_mpa"] = j["k0_mpa"] = j["a_mpa"] = j["alpha"] = nullptr;
    j["k_fit_error"] = c.bulk_error;
  }
  j["a_c"] = num(c.a_c);
  j["a_n"] = num(c.a_n);
  j["a_t"] = num(c.a_t);
  j["q_over_p_sff"] = num(c.q_over_p_sff);
  j["loop_work_mj_m3"] = opt(c.loop_work, kMPa);  // J/m^3 -> MJ/m^3 (MPa times strain)
  j["strain_ratchet"] = opt(c.strain_ratchet);
  j["angle_counts"] = c.angle_counts;
  return j;
}

nlohmann::json to_json(const JobRecord& r) {
  nlohmann::json j = {{"type", "job"},
                      {"cycles", r.cycles},
                      {"limit_cycle", r.limit_cycle ? nlohmann::json(*r.limit_cycle) : nlohmann::json(nullptr)},  // an integer: opt() would make it a double
                      {"phi_min_deg", opt(r.phi_min_deg)},
                      {"theory_mu_m", opt(r.theory_mu_m)},
                      {"states", r.states},
                      {"steps", r.steps},
                      {"wall_s", r.wall_s}};
  if (!r.phi_min_deg) j["phi_min_reason"] = r.phi_min_reason;
  return j;
}

nlohmann::json scene_row(const Scene& sc) {
  return {{"type", "scene"}, {"scene_hash", sc.hash()}, {"scene", sc.to_json()}};
}

}  // namespace granlab
