// A scene is every parameter of one run, as a value: parsed from JSON,
// validated field by field, hashed in canonical form. Its fields are defined
// once, in the table in scene.cc (kFields); JSON I/O, validation, defaults and
// the help text all come from that table, and the service transports scenes
// as their canonical JSON, so there is no second copy of the fields.
//
// Units: SI (m, kg, s, Pa) except where a name says otherwise (*_rmax: in
// units of the largest disk radius Rmax; *_mpa: MPa). Persisted enum names are
// part of the stored format: never rename them.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/status.h"

namespace granlab {

enum class Damping { kNone = 0, kRestitution = 1, kCundall = 2, kViscous = 3 };
enum class LoadingMode { kStepwise = 0, kContinuous = 1 };
enum class RelaxCriterion { kKineticRatio = 0, kForceRatio = 1 };
enum class Relaxation { kDamped = 0, kFire = 1 };

struct Scene {
  // --- material (docs/physics.md, Contact law; Table I: quartz) ---
  double rho = 2650.0;        // kg/m^3
  double kn = 191.30e9;       // Pa, normal Hertz constant
  double ks = 183.32e9;       // Pa, tangential Mindlin constant
  double nu = 0.08;           // Poisson ratio (recorded; k_n, k_s are given directly)
  double gamma_n = 2e-7;      // Pa s, study's normal viscous constant
  double gamma_s = 2e-7;      // Pa s, study's tangential viscous constant
  double mu = 0.5;            // Coulomb friction coefficient

  // --- grains (docs/physics.md, Grains) ---
  double r_av = 0.25e-3;      // m, mean disk radius
  double polydispersity = 0.5;  // delta = sigma / R_av, in [0, 0.7]
  double angularity = 0.0;    // beta in [0, 1); 0 = plain disks
  bool rotation = true;       // disks rotate (clumps always rotate)

  // --- box (docs/physics.md, Packing and pistons) ---
  double width_rmax = 100.0;   // periodic width W / Rmax
  double height_rmax = 200.0;  // deposition height H / Rmax
  double piston_rmax = 10.0;   // piston thickness / Rmax
  std::int64_t max_grains = 200000;  // refuse scenes larger than this

  // --- dissipation (docs/physics.md, Dissipation); one model, the others cost nothing ---
  Damping damping = Damping::kCundall;
  double restitution = 0.5;         // e of a normal impact (damping = restitution)
  double tangential_damping_ratio = 1.0;  // eta_s / eta_n (damping = restitution)
  double cundall_alpha = 0.7;       // local damping coefficient in [0, 1)
  double viscous_coeff = 0.05;      // drag eta = coeff / t_c, per unit mass

  // --- numerics (docs/physics.md, Time step and guards) ---
  // Defaults of dt_safety, relax_criterion, relax_tol and strain_step: the
  // cheapest values within tolerance of a converged reference in the
  // accuracy study (docs/accuracy.md, `granlab study accuracy`);
  // relax_tol from the check at full size (10,728 grains), where 1e-3 leaves
  // the pistons up to 5% out of balance and K_final 4% off; 3e-5 since FIRE,
  // the cheapest FIRE tolerance within every tolerance at W = 50 with and
  // without rotation and at mu = 1 (docs/accuracy.md, Relaxation methods).
  double dt_safety = 0.1;           // dt = dt_safety * t_c (t_c = 2 pi / omega_max); stable below 1/pi
  double dt_overlap = 0.10;         // xi/(R_i+R_j) the step is sized for
  bool dt_adapt = false;            // protocol: re-size dt before each relaxation from the overlaps present
  double dt_overlap_min = 0.005;    // dt_adapt: never size for less than this overlap
  double skin_rmax = 0.1;           // Verlet skin / Rmax
  double energy_growth_tol = 0.05;  // guard: relative growth of energy with no work

  // --- relaxation (docs/physics.md, Relaxation criteria) ---
  RelaxCriterion relax_criterion = RelaxCriterion::kForceRatio;
  double relax_tol = 3e-5;          // mean force ratio (or KE/elastic energy)
  std::int64_t relax_max_steps = 400000;
  std::int64_t relax_check_every = 50;
  // force_ratio: contacts whose mean force is below that of an overlap of
  // relax_floor_overlap R_av carry no load; such a state is static once the
  // grains are at rest (docs/physics.md, Relaxation criteria).
  double relax_floor_overlap = 1e-9;
  // fire: FIRE 2.0 with contact history (docs/physics.md, FIRE), steps up to
  // fire_dt_max t_c(present overlap); damped: the scene's damped dynamics at a fixed dt.
  // FIRE and a check every 50 steps: the accuracy study's choice
  // (docs/accuracy.md, Relaxation methods).
  Relaxation relaxation = Relaxation::kFire;
  double fire_dt_max = 0.15;  // of t_c at the present overlap

  // --- protocol (docs/physics.md, Protocol) ---
  LoadingMode loading = LoadingMode::kStepwise;
  bool affine_strain = true;        // stepwise: strain the sample affinely with the pistons
  double strain_step = 0.00125;     // delta eps per stress state
  double eps_max = 0.15;
  double sigma_unload_mpa = 5.0;
  double eps_min = -0.05;           // cap on negative strain when unloading
  std::int64_t cycles = 15;         // fixed cycle count
  bool until_stationary = false;    // JSON "cycles": "until_stationary"
  std::int64_t max_cycles = 30;     // cap for until_stationary
  double stationary_mu_tol = 0.005;     // relative change of mu_M
  double stationary_porosity_tol = 0.043;
  double stationary_z_tol = 0.002;
  double inertial_number = 1e-3;    // continuous loading: target I
  std::int64_t angle_bins = 36;
  std::int64_t overlap_bins = 50;
  double theory_phi_min_deg = -45.0;  // phi_min at which the Eq. 9 theory is also reported

  std::int64_t seed = 1;

  // Derived, never stored: disk radius bounds.
  double r_max() const { return r_av * (1.0 + polydispersity); }
  double r_min() const { return r_av * (1.0 - polydispersity); }
  bool clumps() const { return angularity > 0.0; }
  bool rotating() const { return rotation || clumps(); }
  // A rough upper bound on the grain count, checked against max_grains.
  double estimated_grains() const;

  // One validation: every field's range, then cross-field rules.
  Status validate() const;

  nlohmann::json to_json() const;  // every field, canonical names and values
  std::string canonical() const;   // compact, sorted-key dump of to_json()
  std::string hash() const;        // SHA-256 hex of canonical()

  static Result<Scene> from_json(const nlohmann::json& j);  // defaults + validate
  static Result<Scene> parse(std::string_view text);
  // The guards parse() applies to raw text before parsing it as JSON: at
  // most 1 MiB, no NUL byte (nlohmann would stop there), nesting <= 64.
  static Status check_json_text(std::string_view text);
  static Result<Scene> load_file(const std::string& path);

  // Human help for every field: key, default, unit, range, meaning.
  static std::string help();
};

}  // namespace granlab
