#include "dem/records_json.h"

#include <cmath>

#include "dem/math_constants.h"
#include "dem/row_fields.h"

namespace granlab {
namespace {

using rows::cycle_key;
using rows::job_key;
using rows::scene_key;
using rows::state_key;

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
      {state_key("type"), "state"},
      {state_key("cycle"), r.cycle},
      {state_key("phase"), phase_name(r.phase)},
      {state_key("index"), r.index},
      {state_key("cycle_index"), r.cycle_index},
      {state_key("eps_yy"), num(m.eps_yy)},
      {state_key("sigma_yy_mpa"), num(m.sigma_yy * kMPa)},
      {state_key("sigma_yy_top_mpa"), num(m.sigma_yy_top * kMPa)},
      {state_key("sigma_yy_bottom_mpa"), num(m.sigma_yy_bottom * kMPa)},
      {state_key("sigma_xx_mpa"), num(m.sigma_xx_line * kMPa)},
      {state_key("sigma_xx_err_mpa"), num(m.sigma_xx_line_err * kMPa)},
      {state_key("line_cuts"), m.line_cuts},
      {state_key("sigma_xx_lw_mpa"), num(m.lw_xx * kMPa)},
      {state_key("sigma_yy_lw_mpa"), num(m.lw_yy * kMPa)},
      {state_key("sigma_xy_lw_mpa"), num(m.lw_xy * kMPa)},
      {state_key("coordination"), num(m.coordination)},
      {state_key("coordination_no_rattlers"), num(m.coordination_no_rattlers)},
      {state_key("rattlers"), m.rattlers},
      {state_key("porosity"), num(m.porosity)},
      {state_key("entropy"), num(m.entropy)},
      {state_key("contacts"), m.contacts},
      {state_key("grains"), m.n_grains},
      {state_key("mean_overlap"), num(m.overlap_mean)},
      {state_key("max_overlap"), num(m.overlap_max)},
      {state_key("height_m"), num(m.height)},
      {state_key("kinetic_j"), num(m.kinetic)},
      {state_key("elastic_j"), num(m.elastic)},
      {state_key("steps"), r.steps},
      {state_key("sim_time_s"), num(r.sim_time)},
      {state_key("dt_s"), num(r.dt)},
      {state_key("criterion"), num(r.criterion)},
      {state_key("converged"), r.converged},
      {state_key("angle_counts"), m.angle_counts},
      {state_key("overlap_counts"), m.overlap_counts},
      {state_key("overlap_overflow"), m.overlap_overflow},
      {state_key("wall_s"), r.wall_s},
  };
  // Why mu_M is what it is: the sample-sample contacts' anisotropies
  // (fabric.h) and the measures granular mechanics reads beside them.
  const Fabric& f = m.fabric;
  const double lw_sum = m.lw_yy + m.lw_xx;
  j[state_key("mechanical_coordination")] = num(m.mechanical_coordination);
  j[state_key("rattler_fraction")] = num(m.rattler_fraction);
  j[state_key("k0")] = m.sigma_yy > 0 ? num(m.sigma_xx_line / m.sigma_yy) : nlohmann::json(nullptr);
  j[state_key("fabric_contacts")] = num(f.contacts);
  j[state_key("a_c")] = num(f.contact.a);
  j[state_key("theta_c_deg")] = num(f.contact.theta * kDeg);
  j[state_key("a_n")] = num(f.normal_force.a);
  j[state_key("theta_n_deg")] = num(f.normal_force.theta * kDeg);
  j[state_key("a_t")] = num(f.tangential_force.a);
  j[state_key("theta_t_deg")] = num(f.tangential_force.theta * kDeg);
  j[state_key("a_l")] = num(f.branch.a);
  j[state_key("theta_l_deg")] = num(f.branch.theta * kDeg);
  j[state_key("q_over_p_sff")] = num(f.sff_q_over_p);
  j[state_key("q_over_p_lw")] = lw_sum != 0 ? num((m.lw_yy - m.lw_xx) / lw_sum) : nlohmann::json(nullptr);
  j[state_key("sliding_fraction")] = num(f.sliding_fraction);
  j[state_key("strong_share")] = num(f.strong_share);
  j[state_key("mean_fn_n")] = num(f.mean_fn);
  j[state_key("fn_hist")] = f.fn_hist;  // P(fn/<fn>) in bins of 0.2 from 0, weighted counts
  j[state_key("fn_overflow")] = num(f.fn_overflow);
  return j;
}

nlohmann::json to_json(const CycleRecord& c) {
  nlohmann::json j = {{cycle_key("type"), "cycle"},
                      {cycle_key("cycle"), c.cycle},
                      {cycle_key("complete"), c.complete},
                      {cycle_key("load_states"), c.load_states},
                      {cycle_key("unload_states"), c.unload_states},
                      {cycle_key("coordination"), num(c.coordination)},
                      {cycle_key("porosity"), num(c.porosity)},
                      {cycle_key("entropy"), num(c.entropy)},
                      {cycle_key("stationary"), c.stationary},
                      {cycle_key("mu_m_drift"), opt(c.drift.mu_m)},
                      {cycle_key("porosity_drift"), opt(c.drift.porosity)},
                      {cycle_key("coordination_drift"), opt(c.drift.coordination)},
                      {cycle_key("steps"), c.steps},
                      {cycle_key("wall_s"), c.wall_s}};
  if (c.mohr) {
    j[cycle_key("mu_m")] = num(c.mohr->mu);
    j[cycle_key("mu_m_stderr")] = opt(c.mohr->mu_stderr);
    j[cycle_key("phi_m_deg")] = num(c.mohr->phi * kDeg);
    j[cycle_key("cohesion_mpa")] = num(c.mohr->cohesion * kMPa);
    j[cycle_key("cohesion_stderr_mpa")] = opt(c.mohr->cohesion_stderr, kMPa);
    j[cycle_key("mohr_r2")] = opt(c.mohr->r_squared);
    j[cycle_key("mohr_rms_mpa")] = num(c.mohr->residual_rms * kMPa);
  } else {
    for (const char* k : {cycle_key("mu_m"), cycle_key("mu_m_stderr"), cycle_key("phi_m_deg"),
                          cycle_key("cohesion_mpa"), cycle_key("cohesion_stderr_mpa"), cycle_key("mohr_r2"),
                          cycle_key("mohr_rms_mpa")})
      j[k] = nullptr;
    j[cycle_key("mohr_error")] = c.mohr_error;
  }
  if (c.mohr_lw) {
    j[cycle_key("mu_m_lw")] = num(c.mohr_lw->mu);
    j[cycle_key("mu_m_lw_stderr")] = opt(c.mohr_lw->mu_stderr);
    j[cycle_key("cohesion_lw_mpa")] = num(c.mohr_lw->cohesion * kMPa);
  } else {
    j[cycle_key("mu_m_lw")] = j[cycle_key("mu_m_lw_stderr")] = j[cycle_key("cohesion_lw_mpa")] = nullptr;
    j[cycle_key("mohr_lw_error")] = c.mohr_lw_error;
  }
  if (c.mohr_c0) {
    j[cycle_key("mu_m_c0")] = num(c.mohr_c0->mu);
    j[cycle_key("mohr_c0_rms_mpa")] = num(c.mohr_c0->residual_rms * kMPa);
  } else {
    j[cycle_key("mu_m_c0")] = nullptr;
    j[cycle_key("mohr_c0_error")] = c.mohr_c0_error;
  }
  if (c.bulk) {
    j[cycle_key("k_final_mpa")] = num(c.bulk->k_final * kMPa);
    j[cycle_key("sigma0_mpa")] = num(c.bulk->sigma0 * kMPa);
    nlohmann::json curve = nlohmann::json::array();
    for (const auto& pnt : c.bulk->curve) curve.push_back({num(pnt.sigma_yy * kMPa), num(pnt.k * kMPa)});
    j[cycle_key("k_curve_mpa")] = curve;  // [[sigma_yy, K], ...] at increment midpoints
    if (c.bulk->fit) {
      j[cycle_key("k0_mpa")] = num(c.bulk->fit->k0 * kMPa);
      j[cycle_key("a_mpa")] = num(c.bulk->fit->a * kMPa);
      j[cycle_key("alpha")] = num(c.bulk->fit->alpha);
      j[cycle_key("k_fit_rms_mpa")] = num(c.bulk->fit->residual_rms * kMPa);
      j[cycle_key("k_fit_converged")] = c.bulk->fit->converged;
    } else {
      j[cycle_key("k0_mpa")] = j[cycle_key("a_mpa")] = j[cycle_key("alpha")] = nullptr;
      j[cycle_key("k_fit_error")] = c.bulk->fit_status.message();
    }
  } else {
    j[cycle_key("k_final_mpa")] = j[cycle_key("k0_mpa")] = j[cycle_key("a_mpa")] = j[cycle_key("alpha")] = nullptr;
    j[cycle_key("k_fit_error")] = c.bulk_error;
  }
  j[cycle_key("a_c")] = num(c.a_c);
  j[cycle_key("a_n")] = num(c.a_n);
  j[cycle_key("a_t")] = num(c.a_t);
  j[cycle_key("q_over_p_sff")] = num(c.q_over_p_sff);
  j[cycle_key("loop_work_mj_m3")] = opt(c.loop_work, kMPa);  // J/m^3 -> MJ/m^3 (MPa times strain)
  j[cycle_key("strain_ratchet")] = opt(c.strain_ratchet);
  j[cycle_key("angle_counts")] = c.angle_counts;
  return j;
}

nlohmann::json to_json(const JobRecord& r) {
  // limit_cycle is an integer: opt() would make it a double.
  const nlohmann::json limit_cycle = r.limit_cycle ? nlohmann::json(*r.limit_cycle) : nlohmann::json(nullptr);
  nlohmann::json j = {{job_key("type"), "job"},
                      {job_key("cycles"), r.cycles},
                      {job_key("limit_cycle"), limit_cycle},
                      {job_key("phi_min_deg"), opt(r.phi_min_deg)},
                      {job_key("theory_mu_m"), opt(r.theory_mu_m)},
                      {job_key("states"), r.states},
                      {job_key("steps"), r.steps},
                      {job_key("wall_s"), r.wall_s}};
  if (!r.phi_min_deg) j[job_key("phi_min_reason")] = r.phi_min_reason;
  return j;
}

nlohmann::json scene_row(const Scene& sc) {
  return {{scene_key("type"), "scene"}, {scene_key("scene_hash"), sc.hash()}, {scene_key("scene"), sc.to_json()}};
}

}  // namespace granlab
