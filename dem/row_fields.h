// The output contract (docs/architecture.md) as one table: every key of every
// row `granlab-worker run --json` writes and a worker reports, with its JSON
// type, when it is written, what the store keeps of it, its unit and meaning.
//
// The rows' keys are spelled here and nowhere else: dem/records_json.cc and
// server/records.cc name a key through row_key(), which does not compile for a
// key this table lacks. What a key cannot check by compiling is tested: the
// rows a run writes against the table and the docs' contract against it
// (tests/dem/test_row_contract.cc, which also reads python/granlab/records.py's
// ROW_KEYS); the store's columns, its views' JSON columns and what the parser
// requires against `kept` (tests/server/test_rows_rpc.cc).
//
// The snapshot row is written by dem/snapshot_json.cc, with its own keys;
// the test holds them to this table too.
//
// The views' JSON columns stay spelled in server/schema.cc: a released
// migration must not change when this table grows.
#pragma once

#include <cstddef>
#include <span>
#include <string_view>

namespace granlab::rows {

enum class Json {
  kString,
  kInteger,
  kIntegerOrNull,
  kNumber,
  kNumberOrNull,  // null for a non-finite value or a fit that failed
  kBoolean,
  kCounts,        // an array of non-negative integers
  kArray,
  kObject,
};

enum class Written {
  kAlways,
  kIfComputed,  // only when its fit (or, for a snapshot, its format) produced it
  kReason,      // only when a fit failed: why, beside its null numbers
};

// What the server and the store do with the key of a reported row.
enum class Kept {
  // server/records.cc requires and parses it: a column of the row's table
  // (the counts: of the histograms table; the job row's: checks on completion)
  kColumn,
  kView,     // the views read it from the row's JSON (server/schema.cc); NULL for rows without it
  kJson,     // only in the row, which the store keeps whole
  kNotSent,  // the scene row's: a worker does not report it, the server holds the scene
};

struct Field {
  std::string_view row;  // the row's "type"
  std::string_view key;
  Json json;
  Written written;
  Kept kept;
  std::string_view unit;  // empty: none
  std::string_view meaning;
};

using enum Json;
using enum Written;
using enum Kept;

inline constexpr Field kFields[] = {
    {"scene", "type", kString, kAlways, kNotSent, "", "\"scene\": the first row of a standalone run"},
    {"scene", "scene_hash", kString, kAlways, kNotSent, "", "SHA-256 of the canonical scene"},
    {"scene", "scene", kObject, kAlways, kNotSent, "", "the canonical scene, every key"},
    {"state", "type", kString, kAlways, kColumn, "", "\"state\""},
    {"state", "cycle", kInteger, kAlways, kColumn, "", "the cycle, from 1"},
    {"state", "phase", kString, kAlways, kColumn, "", "\"load\" or \"unload\""},
    {"state", "index", kInteger, kAlways, kColumn, "", "across the job from 0 without gaps (the store's idx)"},
    {"state", "cycle_index", kInteger, kAlways, kJson, "", "within the cycle's own states"},
    {"state", "eps_yy", kNumberOrNull, kAlways, kColumn, "", "vertical strain since the deposit"},
    {"state", "sigma_yy_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "vertical stress, the pistons' mean"},
    {"state", "sigma_yy_top_mpa", kNumberOrNull, kAlways, kJson, "MPa", "the top piston's stress"},
    {"state", "sigma_yy_bottom_mpa", kNumberOrNull, kAlways, kJson, "MPa", "the bottom piston's stress"},
    {"state", "sigma_xx_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "horizontal stress, mean over line_cuts cuts"},
    {"state", "sigma_xx_err_mpa", kNumberOrNull, kAlways, kJson, "MPa", "standard error of sigma_xx_mpa over the cuts"},
    {"state", "line_cuts", kInteger, kAlways, kJson, "", "vertical cuts spaced 2 Rmax"},
    {"state", "sigma_xx_lw_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "sigma_xx of the Love-Weber tensor"},
    {"state", "sigma_yy_lw_mpa", kNumberOrNull, kAlways, kJson, "MPa", "sigma_yy of the Love-Weber tensor"},
    {"state", "sigma_xy_lw_mpa", kNumberOrNull, kAlways, kView, "MPa", "sigma_xy of the Love-Weber tensor"},
    {"state", "coordination", kNumberOrNull, kAlways, kColumn, "", "Z, piston contacts included, pistons not grains"},
    {"state", "coordination_no_rattlers", kNumberOrNull, kAlways, kColumn, "", "Z without the rattlers"},
    {"state", "rattlers", kInteger, kAlways, kJson, "", "grains the rattler removal took out"},
    {"state", "porosity", kNumberOrNull, kAlways, kColumn, "", "void fraction between the piston faces"},
    {"state", "entropy", kNumberOrNull, kAlways, kColumn, "nats", "entropy of angle_counts"},
    {"state", "contacts", kInteger, kAlways, kJson, "", "contacts involving a sample grain"},
    {"state", "grains", kInteger, kAlways, kJson, "", "sample grains (bodies)"},
    {"state", "mean_overlap", kNumberOrNull, kAlways, kColumn, "", "mean overlap xi / (R_i + R_j)"},
    {"state", "max_overlap", kNumberOrNull, kAlways, kColumn, "", "largest overlap xi / (R_i + R_j)"},
    {"state", "height_m", kNumberOrNull, kAlways, kJson, "m", "sample height between the piston faces"},
    {"state", "kinetic_j", kNumberOrNull, kAlways, kJson, "J", "kinetic energy"},
    {"state", "elastic_j", kNumberOrNull, kAlways, kJson, "J", "elastic energy of the contacts"},
    {"state", "steps", kInteger, kAlways, kColumn, "", "relaxation steps of this state"},
    {"state", "sim_time_s", kNumberOrNull, kAlways, kJson, "s", "simulated time at this state"},
    {"state", "dt_s", kNumberOrNull, kAlways, kJson, "s", "time step"},
    {"state", "criterion", kNumberOrNull, kAlways, kJson, "", "final value of the relaxation criterion"},
    {"state", "converged", kBoolean, kAlways, kColumn, "", "false: the relaxation hit relax_max_steps"},
    {"state", "angle_counts", kCounts, kAlways, kColumn, "", "contact angles from the vertical, [-90, 90) deg"},
    {"state", "overlap_counts", kCounts, kAlways, kColumn, "", "overlaps xi / (R_i + R_j), [0, 0.3)"},
    {"state", "overlap_overflow", kInteger, kAlways, kJson, "", "overlaps beyond overlap_counts' last bin"},
    {"state", "wall_s", kNumber, kAlways, kColumn, "s", "wall time of the relaxation: differs between runs"},
    {"state", "mechanical_coordination", kNumberOrNull, kAlways, kView, "", "Z_m: no rattlers, no one-contact grains"},
    {"state", "rattler_fraction", kNumberOrNull, kAlways, kView, "", "rattlers / grains"},
    {"state", "k0", kNumberOrNull, kAlways, kView, "", "sigma_xx_mpa / sigma_yy_mpa; null unless sigma_yy > 0"},
    {"state", "fabric_contacts", kNumberOrNull, kAlways, kJson, "", "force-carrying sample-sample contacts, weighted"},
    {"state", "a_c", kNumberOrNull, kAlways, kView, "", "anisotropy of the contact normals"},
    {"state", "theta_c_deg", kNumberOrNull, kAlways, kView, "deg", "its principal direction"},
    {"state", "a_n", kNumberOrNull, kAlways, kView, "", "anisotropy of the normal forces"},
    {"state", "theta_n_deg", kNumberOrNull, kAlways, kView, "deg", "its principal direction"},
    {"state", "a_t", kNumberOrNull, kAlways, kView, "", "anisotropy of the tangential forces"},
    {"state", "theta_t_deg", kNumberOrNull, kAlways, kView, "deg", "its principal direction"},
    {"state", "a_l", kNumberOrNull, kAlways, kView, "", "anisotropy of the branch lengths"},
    {"state", "theta_l_deg", kNumberOrNull, kAlways, kView, "deg", "its principal direction"},
    {"state", "q_over_p_sff", kNumberOrNull, kAlways, kView, "", "q/p of the stress-force-fabric relation"},
    {"state", "q_over_p_lw", kNumberOrNull, kAlways, kView, "", "q/p of the Love-Weber tensor; null at trace 0"},
    {"state", "sliding_fraction", kNumberOrNull, kAlways, kView, "", "share of the contacts at the Coulomb limit"},
    {"state", "strong_share", kNumberOrNull, kAlways, kView, "", "share of sum fn l carried by fn > <fn>"},
    {"state", "mean_fn_n", kNumberOrNull, kAlways, kJson, "N", "<fn>, the mean normal force"},
    {"state", "fn_hist", kArray, kAlways, kJson, "", "P(fn / <fn>) in bins of 0.2 from 0, weighted counts"},
    {"state", "fn_overflow", kNumberOrNull, kAlways, kJson, "", "weight beyond fn_hist's last bin"},
    {"cycle", "type", kString, kAlways, kColumn, "", "\"cycle\""},
    {"cycle", "cycle", kInteger, kAlways, kColumn, "", "the cycle, from 1"},
    {"cycle", "complete", kBoolean, kAlways, kColumn, "", "false: unloading hit eps_min before sigma_unload"},
    {"cycle", "load_states", kInteger, kAlways, kJson, "", "loading states of the cycle"},
    {"cycle", "unload_states", kInteger, kAlways, kJson, "", "unloading states of the cycle"},
    {"cycle", "coordination", kNumberOrNull, kAlways, kColumn, "", "Z at the final loading state"},
    {"cycle", "porosity", kNumberOrNull, kAlways, kColumn, "", "porosity at the final loading state"},
    {"cycle", "entropy", kNumberOrNull, kAlways, kColumn, "nats", "entropy at the final loading state"},
    {"cycle", "stationary", kBoolean, kAlways, kColumn, "", "the last cycles met the stationarity rule"},
    {"cycle", "mu_m_drift", kNumberOrNull, kAlways, kJson, "", "mu_M's trend per cycle over its mean; null at 1"},
    {"cycle", "porosity_drift", kNumberOrNull, kAlways, kJson, "", "the same of the porosity"},
    {"cycle", "coordination_drift", kNumberOrNull, kAlways, kJson, "", "the same of Z"},
    {"cycle", "steps", kInteger, kAlways, kJson, "", "relaxation steps of the cycle"},
    {"cycle", "wall_s", kNumber, kAlways, kJson, "s", "wall time of the cycle: differs between runs"},
    {"cycle", "mu_m", kNumberOrNull, kAlways, kColumn, "", "mu_M, the slope of the Mohr-Coulomb envelope"},
    {"cycle", "mu_m_stderr", kNumberOrNull, kAlways, kJson, "", "its standard error"},
    {"cycle", "phi_m_deg", kNumberOrNull, kAlways, kJson, "deg", "the envelope's friction angle"},
    {"cycle", "cohesion_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "the envelope's intercept c"},
    {"cycle", "cohesion_stderr_mpa", kNumberOrNull, kAlways, kJson, "MPa", "its standard error"},
    {"cycle", "mohr_r2", kNumberOrNull, kAlways, kJson, "", "R^2 of the envelope"},
    {"cycle", "mohr_rms_mpa", kNumberOrNull, kAlways, kJson, "MPa", "rms residual of the envelope"},
    {"cycle", "mohr_error", kString, kReason, kJson, "", "why there is no envelope"},
    {"cycle", "mu_m_lw", kNumberOrNull, kAlways, kJson, "", "mu_M with sigma_xx by Love-Weber"},
    {"cycle", "mu_m_lw_stderr", kNumberOrNull, kAlways, kJson, "", "its standard error"},
    {"cycle", "cohesion_lw_mpa", kNumberOrNull, kAlways, kJson, "MPa", "c with sigma_xx by Love-Weber"},
    {"cycle", "mohr_lw_error", kString, kReason, kJson, "", "why there is no Love-Weber envelope"},
    {"cycle", "mu_m_c0", kNumberOrNull, kAlways, kColumn, "", "mu_M of the envelope through the origin (c = 0)"},
    {"cycle", "mohr_c0_rms_mpa", kNumberOrNull, kIfComputed, kJson, "MPa", "its rms residual"},
    {"cycle", "mohr_c0_error", kString, kReason, kJson, "", "why there is no envelope through the origin"},
    {"cycle", "k_final_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "bulk modulus K of the last loading increment"},
    {"cycle", "sigma0_mpa", kNumberOrNull, kIfComputed, kJson, "MPa", "smallest sigma_yy of the loading states"},
    {"cycle", "k_curve_mpa", kArray, kIfComputed, kJson, "MPa", "[[sigma_yy, K], ...] at the increments' midpoints"},
    {"cycle", "k0_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "K0 of the Eq. 7 fit of K(sigma_yy)"},
    {"cycle", "a_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "A of the Eq. 7 fit"},
    {"cycle", "alpha", kNumberOrNull, kAlways, kColumn, "", "alpha of the Eq. 7 fit"},
    {"cycle", "k_fit_rms_mpa", kNumberOrNull, kIfComputed, kJson, "MPa", "rms residual of the Eq. 7 fit"},
    {"cycle", "k_fit_converged", kBoolean, kIfComputed, kJson, "", "the fit's optimality condition holds"},
    {"cycle", "k_fit_error", kString, kReason, kJson, "", "why there is no Eq. 7 fit (or no K)"},
    {"cycle", "a_c", kNumberOrNull, kAlways, kView, "", "a_c at the final loading state"},
    {"cycle", "a_n", kNumberOrNull, kAlways, kView, "", "a_n at the final loading state"},
    {"cycle", "a_t", kNumberOrNull, kAlways, kView, "", "a_t at the final loading state"},
    {"cycle", "q_over_p_sff", kNumberOrNull, kAlways, kView, "", "q_over_p_sff at the final loading state"},
    {"cycle", "loop_work_mj_m3", kNumberOrNull, kAlways, kView, "MJ/m^3", "pistons' work on the sample over the cycle"},
    {"cycle", "strain_ratchet", kNumberOrNull, kAlways, kView, "", "eps_yy at the cycle's end minus at its start"},
    {"cycle", "angle_counts", kCounts, kAlways, kJson, "", "contact angles at the final loading state"},
    {"snapshot", "type", kString, kAlways, kColumn, "", "\"snapshot\""},
    {"snapshot", "format", kInteger, kIfComputed, kJson, "", "2 (format 1 rows, of older workers, have no key)"},
    {"snapshot", "cycle", kInteger, kAlways, kColumn, "", "the pictured state's cycle"},
    {"snapshot", "index", kInteger, kAlways, kColumn, "", "the pictured state's index (the store's idx)"},
    {"snapshot", "phase", kString, kAlways, kJson, "", "\"load\" or \"unload\""},
    {"snapshot", "label", kString, kAlways, kColumn, "", "\"start\", \"final_load\" or \"end\""},
    {"snapshot", "length_unit_m", kNumber, kAlways, kJson, "m", "Rmax, the unit of the lengths"},
    {"snapshot", "width", kNumber, kAlways, kJson, "Rmax", "box width"},
    {"snapshot", "face_bottom", kNumber, kAlways, kJson, "Rmax", "the bottom piston's face"},
    {"snapshot", "face_top", kNumber, kAlways, kJson, "Rmax", "the top piston's face"},
    {"snapshot", "particles_per_body", kInteger, kAlways, kJson, "", "1 (disks) or 3 (clumps)"},
    {"snapshot", "x", kArray, kAlways, kJson, "Rmax", "particle positions"},
    {"snapshot", "y", kArray, kAlways, kJson, "Rmax", "particle positions"},
    {"snapshot", "r", kArray, kAlways, kJson, "Rmax", "particle radii"},
    {"snapshot", "group", kArray, kAlways, kJson, "", "0 sample, 1 bottom piston, 2 top piston"},
    {"snapshot", "vx", kArray, kIfComputed, kJson, "m/s", "particle velocities"},
    {"snapshot", "vy", kArray, kIfComputed, kJson, "m/s", "particle velocities"},
    {"snapshot", "spin", kArray, kIfComputed, kJson, "rad/s", "angular velocities"},
    {"snapshot", "grain_contacts", kArray, kIfComputed, kJson, "", "contacts per sample grain, as in Z"},
    {"snapshot", "grain_rattler", kArray, kIfComputed, kJson, "", "1 where the rattler removal took the grain out"},
    {"snapshot", "force_unit_n", kNumber, kAlways, kJson, "N", "the mean |F_n|, the unit of the forces"},
    {"snapshot", "ci", kArray, kAlways, kJson, "", "contacts' first particle"},
    {"snapshot", "cj", kArray, kAlways, kJson, "", "contacts' second particle"},
    {"snapshot", "fn", kArray, kAlways, kJson, "force_unit_n", "normal forces"},
    {"snapshot", "ft", kArray, kAlways, kJson, "force_unit_n", "tangential forces"},
    {"snapshot", "overlap", kArray, kIfComputed, kJson, "Rmax", "contacts' overlaps"},
    {"snapshot", "sliding", kArray, kIfComputed, kJson, "", "1 where the contact is at the Coulomb limit"},
    {"job", "type", kString, kAlways, kColumn, "", "\"job\": the last row"},
    {"job", "cycles", kInteger, kAlways, kColumn, "", "cycles run"},
    {"job", "limit_cycle", kIntegerOrNull, kAlways, kColumn, "", "the cycle the rows turned stationary at, or null"},
    {"job", "phi_min_deg", kNumberOrNull, kAlways, kJson, "deg", "theory's phi_min matching the simulated mu_M"},
    {"job", "phi_min_reason", kString, kReason, kJson, "", "why there is no phi_min"},
    {"job", "theory_mu_m", kNumberOrNull, kAlways, kJson, "", "theory's mu_M at the scene's theory_phi_min_deg"},
    {"job", "states", kInteger, kAlways, kColumn, "", "states of the job: the store must hold as many"},
    {"job", "steps", kInteger, kAlways, kJson, "", "relaxation steps of the job"},
    {"job", "wall_s", kNumber, kAlways, kColumn, "s", "wall time of the job: differs between runs"},
};

// The fields of one row type, in the table's order.
constexpr std::span<const Field> row_fields(std::string_view type) {
  std::size_t first = 0;
  while (first < std::size(kFields) && kFields[first].row != type) ++first;
  std::size_t last = first;
  while (last < std::size(kFields) && kFields[last].row == type) ++last;
  return std::span<const Field>(kFields).subspan(first, last - first);
}

inline constexpr std::string_view kRowTypes[] = {"scene", "state", "cycle", "snapshot", "job"};

// A key the table lacks is not a constant expression here: a compile error
// where it is named, instead of a row that no reader knows.
consteval const char* row_key(std::string_view type, std::string_view key) {
  for (const Field& f : row_fields(type))
    if (f.key == key) return f.key.data();
  throw "dem/row_fields.h lists no such key for this row";
}
consteval const char* scene_key(std::string_view key) { return row_key("scene", key); }
consteval const char* state_key(std::string_view key) { return row_key("state", key); }
consteval const char* cycle_key(std::string_view key) { return row_key("cycle", key); }
consteval const char* job_key(std::string_view key) { return row_key("job", key); }

// Each row type's fields stand together, "type" first, each key once: what
// row_fields() and the readers of the table rely on.
consteval bool well_formed() {
  std::size_t grouped = 0;
  for (std::string_view type : kRowTypes) {
    const auto row = row_fields(type);
    if (row.empty() || row[0].key != "type") return false;
    for (std::size_t i = 0; i < row.size(); ++i)
      for (std::size_t k = i + 1; k < row.size(); ++k)
        if (row[i].key == row[k].key) return false;
    grouped += row.size();
  }
  return grouped == std::size(kFields);
}
static_assert(well_formed());

}  // namespace granlab::rows
