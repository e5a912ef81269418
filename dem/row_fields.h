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
  kColumn,   // server/records.cc requires and parses it: a column of the row's table (the job row's: checks)
  kView,     // the views read it from the row's JSON (server/schema.cc); NULL for rows without it
  kJson,     // only in the row, which the store keeps whole
  kNotSent,  // the scene row's: a worker does not report it, the server holds the scene
};

struct Field {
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

inline constexpr Field kSceneRow[] = {
    {"type", kString, kAlways, kNotSent, "", "\"scene\": the first row of a standalone run"},
    {"scene_hash", kString, kAlways, kNotSent, "", "SHA-256 of the canonical scene"},
    {"scene", kObject, kAlways, kNotSent, "", "the canonical scene, every key"},
};

inline constexpr Field kStateRow[] = {
    {"type", kString, kAlways, kColumn, "", "\"state\""},
    {"cycle", kInteger, kAlways, kColumn, "", "the cycle, from 1"},
    {"phase", kString, kAlways, kColumn, "", "\"load\" or \"unload\""},
    {"index", kInteger, kAlways, kColumn, "", "across the job from 0 without gaps (the store's idx)"},
    {"cycle_index", kInteger, kAlways, kJson, "", "within the cycle's own states"},
    {"eps_yy", kNumberOrNull, kAlways, kColumn, "", "vertical strain since the deposit"},
    {"sigma_yy_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "vertical stress, the pistons' mean"},
    {"sigma_yy_top_mpa", kNumberOrNull, kAlways, kJson, "MPa", "the top piston's stress"},
    {"sigma_yy_bottom_mpa", kNumberOrNull, kAlways, kJson, "MPa", "the bottom piston's stress"},
    {"sigma_xx_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "horizontal stress, the study's mean over line_cuts cuts"},
    {"sigma_xx_err_mpa", kNumberOrNull, kAlways, kJson, "MPa", "standard error of sigma_xx_mpa over the cuts"},
    {"line_cuts", kInteger, kAlways, kJson, "", "vertical cuts spaced 2 Rmax"},
    {"sigma_xx_lw_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "sigma_xx of the Love-Weber tensor"},
    {"sigma_yy_lw_mpa", kNumberOrNull, kAlways, kJson, "MPa", "sigma_yy of the Love-Weber tensor"},
    {"sigma_xy_lw_mpa", kNumberOrNull, kAlways, kView, "MPa", "sigma_xy of the Love-Weber tensor"},
    {"coordination", kNumberOrNull, kAlways, kColumn, "", "Z, piston contacts included, pistons not grains"},
    {"coordination_no_rattlers", kNumberOrNull, kAlways, kColumn, "", "Z without the rattlers"},
    {"rattlers", kInteger, kAlways, kJson, "", "grains the rattler removal took out"},
    {"porosity", kNumberOrNull, kAlways, kColumn, "", "void fraction between the piston faces"},
    {"entropy", kNumberOrNull, kAlways, kColumn, "nats", "entropy of angle_counts"},
    {"contacts", kInteger, kAlways, kJson, "", "contacts involving a sample grain"},
    {"grains", kInteger, kAlways, kJson, "", "sample grains (bodies)"},
    {"mean_overlap", kNumberOrNull, kAlways, kColumn, "", "mean overlap xi / (R_i + R_j)"},
    {"max_overlap", kNumberOrNull, kAlways, kColumn, "", "largest overlap xi / (R_i + R_j)"},
    {"height_m", kNumberOrNull, kAlways, kJson, "m", "sample height between the piston faces"},
    {"kinetic_j", kNumberOrNull, kAlways, kJson, "J", "kinetic energy"},
    {"elastic_j", kNumberOrNull, kAlways, kJson, "J", "elastic energy of the contacts"},
    {"steps", kInteger, kAlways, kColumn, "", "relaxation steps of this state"},
    {"sim_time_s", kNumberOrNull, kAlways, kJson, "s", "simulated time at this state"},
    {"dt_s", kNumberOrNull, kAlways, kJson, "s", "time step"},
    {"criterion", kNumberOrNull, kAlways, kJson, "", "final value of the relaxation criterion"},
    {"converged", kBoolean, kAlways, kColumn, "", "false: the relaxation hit relax_max_steps"},
    {"angle_counts", kCounts, kAlways, kColumn, "", "contact angles from the vertical over [-90, 90) deg (histograms)"},
    {"overlap_counts", kCounts, kAlways, kColumn, "", "overlaps xi / (R_i + R_j) over [0, 0.3) (histograms)"},
    {"overlap_overflow", kInteger, kAlways, kJson, "", "overlaps beyond overlap_counts' last bin"},
    {"wall_s", kNumber, kAlways, kColumn, "s", "wall time of the relaxation: differs between runs"},
    {"mechanical_coordination", kNumberOrNull, kAlways, kView, "", "Z_m: rattlers and one-contact grains left out"},
    {"rattler_fraction", kNumberOrNull, kAlways, kView, "", "rattlers / grains"},
    {"k0", kNumberOrNull, kAlways, kView, "", "sigma_xx_mpa / sigma_yy_mpa; null unless sigma_yy > 0"},
    {"fabric_contacts", kNumberOrNull, kAlways, kJson, "", "weighted count of force-carrying sample-sample contacts"},
    {"a_c", kNumberOrNull, kAlways, kView, "", "anisotropy of the contact normals"},
    {"theta_c_deg", kNumberOrNull, kAlways, kView, "deg", "its principal direction"},
    {"a_n", kNumberOrNull, kAlways, kView, "", "anisotropy of the normal forces"},
    {"theta_n_deg", kNumberOrNull, kAlways, kView, "deg", "its principal direction"},
    {"a_t", kNumberOrNull, kAlways, kView, "", "anisotropy of the tangential forces"},
    {"theta_t_deg", kNumberOrNull, kAlways, kView, "deg", "its principal direction"},
    {"a_l", kNumberOrNull, kAlways, kView, "", "anisotropy of the branch lengths"},
    {"theta_l_deg", kNumberOrNull, kAlways, kView, "deg", "its principal direction"},
    {"q_over_p_sff", kNumberOrNull, kAlways, kView, "", "q/p of the stress-force-fabric relation"},
    {"q_over_p_lw", kNumberOrNull, kAlways, kView, "", "q/p of the Love-Weber tensor; null when its trace is 0"},
    {"sliding_fraction", kNumberOrNull, kAlways, kView, "", "share of the contacts at the Coulomb limit"},
    {"strong_share", kNumberOrNull, kAlways, kView, "", "share of sum fn l carried by fn > <fn>"},
    {"mean_fn_n", kNumberOrNull, kAlways, kJson, "N", "<fn>, the mean normal force"},
    {"fn_hist", kArray, kAlways, kJson, "", "P(fn / <fn>) in bins of 0.2 from 0, weighted counts"},
    {"fn_overflow", kNumberOrNull, kAlways, kJson, "", "weight beyond fn_hist's last bin"},
};

inline constexpr Field kCycleRow[] = {
    {"type", kString, kAlways, kColumn, "", "\"cycle\""},
    {"cycle", kInteger, kAlways, kColumn, "", "the cycle, from 1"},
    {"complete", kBoolean, kAlways, kColumn, "", "false: unloading hit eps_min before sigma_unload"},
    {"load_states", kInteger, kAlways, kJson, "", "loading states of the cycle"},
    {"unload_states", kInteger, kAlways, kJson, "", "unloading states of the cycle"},
    {"coordination", kNumberOrNull, kAlways, kColumn, "", "Z at the final loading state"},
    {"porosity", kNumberOrNull, kAlways, kColumn, "", "porosity at the final loading state"},
    {"entropy", kNumberOrNull, kAlways, kColumn, "nats", "entropy at the final loading state"},
    {"stationary", kBoolean, kAlways, kColumn, "", "the last cycles met the stationarity rule"},
    {"mu_m_drift", kNumberOrNull, kAlways, kJson, "", "trend of mu_M per cycle over its mean; null at cycle 1"},
    {"porosity_drift", kNumberOrNull, kAlways, kJson, "", "the same of the porosity"},
    {"coordination_drift", kNumberOrNull, kAlways, kJson, "", "the same of Z"},
    {"steps", kInteger, kAlways, kJson, "", "relaxation steps of the cycle"},
    {"wall_s", kNumber, kAlways, kJson, "s", "wall time of the cycle: differs between runs"},
    {"mu_m", kNumberOrNull, kAlways, kColumn, "", "mu_M, the slope of the Mohr-Coulomb envelope"},
    {"mu_m_stderr", kNumberOrNull, kAlways, kJson, "", "its standard error"},
    {"phi_m_deg", kNumberOrNull, kAlways, kJson, "deg", "the envelope's friction angle"},
    {"cohesion_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "the envelope's intercept c"},
    {"cohesion_stderr_mpa", kNumberOrNull, kAlways, kJson, "MPa", "its standard error"},
    {"mohr_r2", kNumberOrNull, kAlways, kJson, "", "R^2 of the envelope"},
    {"mohr_rms_mpa", kNumberOrNull, kAlways, kJson, "MPa", "rms residual of the envelope"},
    {"mohr_error", kString, kReason, kJson, "", "why there is no envelope"},
    {"mu_m_lw", kNumberOrNull, kAlways, kJson, "", "mu_M with sigma_xx by Love-Weber"},
    {"mu_m_lw_stderr", kNumberOrNull, kAlways, kJson, "", "its standard error"},
    {"cohesion_lw_mpa", kNumberOrNull, kAlways, kJson, "MPa", "c with sigma_xx by Love-Weber"},
    {"mohr_lw_error", kString, kReason, kJson, "", "why there is no Love-Weber envelope"},
    {"mu_m_c0", kNumberOrNull, kAlways, kColumn, "", "mu_M of the envelope through the origin (c = 0)"},
    {"mohr_c0_rms_mpa", kNumberOrNull, kIfComputed, kJson, "MPa", "its rms residual"},
    {"mohr_c0_error", kString, kReason, kJson, "", "why there is no envelope through the origin"},
    {"k_final_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "bulk modulus K of the last loading increment"},
    {"sigma0_mpa", kNumberOrNull, kIfComputed, kJson, "MPa", "smallest sigma_yy of the loading states"},
    {"k_curve_mpa", kArray, kIfComputed, kJson, "MPa", "[[sigma_yy, K], ...] at the increments' midpoints"},
    {"k0_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "K0 of the Eq. 7 fit of K(sigma_yy)"},
    {"a_mpa", kNumberOrNull, kAlways, kColumn, "MPa", "A of the Eq. 7 fit"},
    {"alpha", kNumberOrNull, kAlways, kColumn, "", "alpha of the Eq. 7 fit"},
    {"k_fit_rms_mpa", kNumberOrNull, kIfComputed, kJson, "MPa", "rms residual of the Eq. 7 fit"},
    {"k_fit_converged", kBoolean, kIfComputed, kJson, "", "the fit's optimality condition holds"},
    {"k_fit_error", kString, kReason, kJson, "", "why there is no Eq. 7 fit (or no K)"},
    {"a_c", kNumberOrNull, kAlways, kView, "", "a_c at the final loading state"},
    {"a_n", kNumberOrNull, kAlways, kView, "", "a_n at the final loading state"},
    {"a_t", kNumberOrNull, kAlways, kView, "", "a_t at the final loading state"},
    {"q_over_p_sff", kNumberOrNull, kAlways, kView, "", "q_over_p_sff at the final loading state"},
    {"loop_work_mj_m3", kNumberOrNull, kAlways, kView, "MJ/m^3", "pistons' work on the sample over the cycle"},
    {"strain_ratchet", kNumberOrNull, kAlways, kView, "", "eps_yy at the cycle's end minus at its start"},
    {"angle_counts", kCounts, kAlways, kJson, "", "contact angles at the final loading state"},
};

inline constexpr Field kSnapshotRow[] = {
    {"type", kString, kAlways, kColumn, "", "\"snapshot\""},
    {"format", kInteger, kIfComputed, kJson, "", "2 (format 1 rows, of older workers, have no key)"},
    {"cycle", kInteger, kAlways, kColumn, "", "the pictured state's cycle"},
    {"index", kInteger, kAlways, kColumn, "", "the pictured state's index (the store's idx)"},
    {"phase", kString, kAlways, kJson, "", "\"load\" or \"unload\""},
    {"label", kString, kAlways, kColumn, "", "\"start\", \"final_load\" or \"end\""},
    {"length_unit_m", kNumber, kAlways, kJson, "m", "Rmax, the unit of the lengths"},
    {"width", kNumber, kAlways, kJson, "Rmax", "box width"},
    {"face_bottom", kNumber, kAlways, kJson, "Rmax", "the bottom piston's face"},
    {"face_top", kNumber, kAlways, kJson, "Rmax", "the top piston's face"},
    {"particles_per_body", kInteger, kAlways, kJson, "", "1 (disks) or 3 (clumps)"},
    {"x", kArray, kAlways, kJson, "Rmax", "particle positions"},
    {"y", kArray, kAlways, kJson, "Rmax", "particle positions"},
    {"r", kArray, kAlways, kJson, "Rmax", "particle radii"},
    {"group", kArray, kAlways, kJson, "", "0 sample, 1 bottom piston, 2 top piston"},
    {"vx", kArray, kIfComputed, kJson, "m/s", "particle velocities"},
    {"vy", kArray, kIfComputed, kJson, "m/s", "particle velocities"},
    {"spin", kArray, kIfComputed, kJson, "rad/s", "angular velocities"},
    {"grain_contacts", kArray, kIfComputed, kJson, "", "contacts per sample grain, as in Z"},
    {"grain_rattler", kArray, kIfComputed, kJson, "", "1 where the rattler removal took the grain out"},
    {"force_unit_n", kNumber, kAlways, kJson, "N", "the mean |F_n|, the unit of the forces"},
    {"ci", kArray, kAlways, kJson, "", "contacts' first particle"},
    {"cj", kArray, kAlways, kJson, "", "contacts' second particle"},
    {"fn", kArray, kAlways, kJson, "force_unit_n", "normal forces"},
    {"ft", kArray, kAlways, kJson, "force_unit_n", "tangential forces"},
    {"overlap", kArray, kIfComputed, kJson, "Rmax", "contacts' overlaps"},
    {"sliding", kArray, kIfComputed, kJson, "", "1 where the contact is at the Coulomb limit"},
};

inline constexpr Field kJobRow[] = {
    {"type", kString, kAlways, kColumn, "", "\"job\": the last row"},
    {"cycles", kInteger, kAlways, kColumn, "", "cycles run"},
    {"limit_cycle", kIntegerOrNull, kAlways, kColumn, "", "the cycle the rows became stationary at; null if none"},
    {"phi_min_deg", kNumberOrNull, kAlways, kJson, "deg", "theory's phi_min matching the simulated mu_M"},
    {"phi_min_reason", kString, kReason, kJson, "", "why there is no phi_min"},
    {"theory_mu_m", kNumberOrNull, kAlways, kJson, "", "theory's mu_M at the scene's theory_phi_min_deg"},
    {"states", kInteger, kAlways, kColumn, "", "states of the job: the store must hold as many"},
    {"steps", kInteger, kAlways, kJson, "", "relaxation steps of the job"},
    {"wall_s", kNumber, kAlways, kColumn, "s", "wall time of the job: differs between runs"},
};

struct Row {
  std::string_view type;
  std::span<const Field> fields;
};

inline constexpr Row kRows[] = {
    {"scene", kSceneRow}, {"state", kStateRow}, {"cycle", kCycleRow}, {"snapshot", kSnapshotRow}, {"job", kJobRow},
};

// A key the table lacks is not a constant expression here: a compile error
// where it is named, instead of a row that no reader knows.
template <std::size_t N>
consteval const char* row_key(const Field (&row)[N], std::string_view key) {
  for (const Field& f : row)
    if (f.key == key) return f.key.data();
  throw "dem/row_fields.h lists no such key for this row";
}
consteval const char* scene_key(std::string_view key) { return row_key(kSceneRow, key); }
consteval const char* state_key(std::string_view key) { return row_key(kStateRow, key); }
consteval const char* cycle_key(std::string_view key) { return row_key(kCycleRow, key); }
consteval const char* job_key(std::string_view key) { return row_key(kJobRow, key); }

consteval bool keys_unique(std::span<const Field> row) {
  for (std::size_t i = 0; i < row.size(); ++i)
    for (std::size_t k = i + 1; k < row.size(); ++k)
      if (row[i].key == row[k].key) return false;
  return true;
}
static_assert(keys_unique(kSceneRow) && keys_unique(kStateRow) && keys_unique(kCycleRow) &&
              keys_unique(kSnapshotRow) && keys_unique(kJobRow));

}  // namespace granlab::rows
