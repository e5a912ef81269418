#include "dem/scene.h"

#include <openssl/sha.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <variant>

#include "dem/json_guard.h"
#include "dem/math_constants.h"
#include "dem/stationarity.h"

namespace granlab {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();


// Enum fields are read/written through these small adapters so the table can
// hold them uniformly.
struct EnumField {
  std::vector<const char*> names;
  int (*get)(const Scene&);
  void (*set)(Scene&, int);
};

using Member = std::variant<double Scene::*, std::int64_t Scene::*, bool Scene::*, EnumField>;

struct Field {
  const char* key;
  Member member;
  const char* unit;
  double lo, hi;
  bool lo_open, hi_open;  // open interval ends
  const char* help;
};

#define GL_ENUM(T, member, ...)                                                   \
  EnumField {                                                                     \
    {__VA_ARGS__}, [](const Scene& s) { return static_cast<int>(s.member); },     \
        [](Scene& s, int v) { s.member = static_cast<T>(v); }                     \
  }

// The one definition of the scene's fields. Order is the help order.
const std::vector<Field>& fields() {
  static const std::vector<Field> kFields = {
      // material
      {"rho", &Scene::rho, "kg/m^3", 0, kInf, true, true, "grain density (Table I: quartz 2650)"},
      {"kn", &Scene::kn, "Pa", 0, kInf, true, true, "normal Hertz constant k_n (Table I: 191.30e9)"},
      {"ks", &Scene::ks, "Pa", 0, kInf, false, true, "tangential Mindlin constant k_s (Table I: 183.32e9)"},
      {"nu", &Scene::nu, "", -1, 0.5, false, true, "Poisson ratio, recorded only (Table I: 0.08)"},
      {"gamma_n", &Scene::gamma_n, "Pa s", 0, kInf, false, true,
       "study's normal viscous constant (Table I: 2e-7); used when damping is not 'restitution'"},
      {"gamma_s", &Scene::gamma_s, "Pa s", 0, kInf, false, true,
       "study's tangential viscous constant (Table I: 2e-7); used when damping is not 'restitution'"},
      {"mu", &Scene::mu, "", 0, 10, false, false, "Coulomb friction coefficient; 0 = frictionless (no tangential history)"},
      // grains
      {"r_av", &Scene::r_av, "m", 0, 10, true, false, "mean disk radius R_av (results are scale free)"},
      {"polydispersity", &Scene::polydispersity, "", 0, 0.7, false, false,
       "delta = sigma/R_av of the truncated Gaussian radius distribution"},
      {"angularity", &Scene::angularity, "", 0, 1, false, true,
       "beta: 0 = disks; >0 = rigid clumps of 3 disks with centre spacing 2 beta R"},
      {"rotation", &Scene::rotation, "", 0, 0, false, false, "disks rotate (clumps always rotate)"},
      // box
      {"width_rmax", &Scene::width_rmax, "Rmax", 4, 1e5, false, false, "periodic box width W / Rmax (>= 4)"},
      {"height_rmax", &Scene::height_rmax, "Rmax", 0, 1e6, true, false, "deposition height H / Rmax"},
      {"piston_rmax", &Scene::piston_rmax, "Rmax", 0, 1e5, true, false, "thickness of each piston / Rmax"},
      {"max_grains", &Scene::max_grains, "", 1, 1e8, false, false, "refuse scenes with more grains than this"},
      // dissipation
      {"damping", GL_ENUM(Damping, damping, "none", "restitution", "cundall", "viscous"), "", 0, 0, false, false,
       "dissipation model: none (Table I gamma only), restitution (contact damping from e), "
       "cundall (local non-viscous), viscous (background drag)"},
      {"restitution", &Scene::restitution, "", 0, 1, true, false,
       "coefficient of restitution e of a normal impact (damping = restitution)"},
      {"tangential_damping_ratio", &Scene::tangential_damping_ratio, "", 0, 10, false, false,
       "tangential / normal contact damping coefficient (damping = restitution)"},
      {"cundall_alpha", &Scene::cundall_alpha, "", 0, 1, false, true, "Cundall local damping alpha (damping = cundall)"},
      {"viscous_coeff", &Scene::viscous_coeff, "", 0, 100, false, false,
       "background drag F = -(coeff / t_c) m v (damping = viscous)"},
      // numerics
      {"dt_safety", &Scene::dt_safety, "", 0, 0.3, true, false,
       "dt = dt_safety * t_c, t_c = 2 pi/omega of the stiffest possible contact (stable below 1/pi)"},
      {"dt_overlap", &Scene::dt_overlap, "", 0, 0.5, true, false,
       "overlap xi/(R_i+R_j) the time step is sized for; larger overlaps shrink dt"},
      {"dt_adapt", &Scene::dt_adapt, "", 0, 0, false, false,
       "re-size dt before each relaxation for twice the largest overlap present (at least dt_overlap_min); "
       "the step stays fixed within a relaxation and the overlap guard still applies"},
      {"dt_overlap_min", &Scene::dt_overlap_min, "", 0, 0.5, true, false, "dt_adapt: smallest overlap dt is sized for"},
      {"skin_rmax", &Scene::skin_rmax, "Rmax", 0, 2, true, false, "Verlet-list skin / Rmax"},
      {"energy_growth_tol", &Scene::energy_growth_tol, "", 0, 10, true, false,
       "guard: relative energy growth tolerated without work input"},
      // relaxation
      {"relax_criterion", GL_ENUM(RelaxCriterion, relax_criterion, "kinetic_ratio", "force_ratio"), "", 0, 0, false,
       false, "static when kinetic/elastic energy < tol, or when mean unbalanced force / mean contact force < tol"},
      {"relax_tol", &Scene::relax_tol, "", 0, 1, true, false, "relaxation tolerance"},
      {"relax_max_steps", &Scene::relax_max_steps, "steps", 1, 1e10, false, false,
       "cap on steps per relaxation; a state that hits it is stored with converged = false"},
      {"relax_check_every", &Scene::relax_check_every, "steps", 1, 1e6, false, false,
       "steps between checks of the relaxation criterion"},
      {"relax_floor_overlap", &Scene::relax_floor_overlap, "R_av", 0, 1e-3, false, false,
       "force_ratio: a state whose mean contact force is below the Hertz force at this overlap carries no load "
       "and is static once its kinetic energy is below the elastic energy of such contacts (0: only a state "
       "without contacts)"},
      {"relaxation", GL_ENUM(Relaxation, relaxation, "damped", "fire"), "", 0, 0, false, false,
       "how stepwise states relax: fire (FIRE 2.0 minimiser with contact history; body damping off; the "
       "criterion adds a torque term) or damped (the scene's damped dynamics at fixed dt); continuous loading "
       "does not relax"},
      {"fire_dt_max", &Scene::fire_dt_max, "", 0, 1.0 / kPi, true, true,
       "relaxation = fire: ceiling of FIRE's step as a fraction of the contact period t_c at the largest overlap "
       "present when the relaxation starts (the leapfrog is stable below 1/pi)"},
      // protocol
      {"loading", GL_ENUM(LoadingMode, loading, "stepwise", "continuous"), "", 0, 0, false, false,
       "stepwise: strain step then relax (study); continuous: constant piston speed"},
      {"affine_strain", &Scene::affine_strain, "", 0, 0, false, false,
       "stepwise: apply each strain step affinely to the sample as well as the pistons (false: pistons only)"},
      {"strain_step", &Scene::strain_step, "", 0, 0.1, true, false, "strain increment per stress state"},
      {"eps_max", &Scene::eps_max, "", 0, 0.5, true, false, "loading stops at this strain"},
      {"sigma_unload_mpa", &Scene::sigma_unload_mpa, "MPa", 0, 1e6, true, false, "unloading stops below this sigma_yy"},
      {"eps_min", &Scene::eps_min, "", -1, 0, false, false, "cap on negative strain during unloading"},
      {"cycles", &Scene::cycles, "", 1, 10000, false, false, "number of cycles, or \"until_stationary\""},
      {"max_cycles", &Scene::max_cycles, "", 1, 10000, false, false, "cap on cycles when until_stationary"},
      {"stationary_mu_tol", &Scene::stationary_mu_tol, "", 0, 1, true, false,
       "stationarity: largest relative change of mu_M over the last 5 cycles (trend, and any cycle from their mean)"},
      {"stationary_porosity_tol", &Scene::stationary_porosity_tol, "", 0, 1, true, false,
       "stationarity: the same for the porosity"},
      {"stationary_z_tol", &Scene::stationary_z_tol, "", 0, 1, true, false, "stationarity: the same for Z"},
      {"inertial_number", &Scene::inertial_number, "", 0, 1, true, false, "continuous loading: target inertial number"},
      {"angle_bins", &Scene::angle_bins, "", 2, 3600, false, false, "contact-angle histogram bins over [-90, 90)"},
      {"overlap_bins", &Scene::overlap_bins, "", 2, 10000, false, false, "overlap histogram bins"},
      {"theory_phi_min_deg", &Scene::theory_phi_min_deg, "deg", -90, 90, false, false,
       "phi_min at which the sliding-plane theory (Eq. 9) is also evaluated"},
      {"seed", &Scene::seed, "", 0, 9007199254740991.0, false, false, "random seed (deposition)"},
  };
  return kFields;
}
#undef GL_ENUM

std::string fmt_double(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string range_text(const Field& f) {
  return std::string(f.lo_open ? "(" : "[") + fmt_double(f.lo) + ", " + fmt_double(f.hi) + (f.hi_open ? ")" : "]");
}

bool in_range(const Field& f, double v) {
  if (!std::isfinite(v)) return false;
  if (f.lo_open ? !(v > f.lo) : !(v >= f.lo)) return false;
  if (f.hi_open ? !(v < f.hi) : !(v <= f.hi)) return false;
  return true;
}

Status bad(const std::string& key, const std::string& value, const std::string& why) {
  return Status::InvalidArgument("scene field '" + key + "' = " + value + ": " + why);
}

}  // namespace

double Scene::estimated_grains() const {
  // Random close packing in 2D is ~0.84 of the area; the mean disk area is
  // pi <R^2> <= pi R_av^2 (1 + delta^2). Clumps count as one grain each.
  const double area = width_rmax * height_rmax * r_max() * r_max();
  const double mean_r2 = r_av * r_av * (1.0 + polydispersity * polydispersity / 3.0);
  double per_grain = kPi * mean_r2;
  if (clumps()) per_grain *= 1.0 + 2.0 * angularity;  // union area grows with spacing
  return 0.9 * area / per_grain;
}

Status Scene::validate() const {
  for (const Field& f : fields()) {
    if (auto m = std::get_if<double Scene::*>(&f.member)) {
      const double v = this->**m;
      if (!in_range(f, v)) return bad(f.key, fmt_double(v), "must be finite and in " + range_text(f));
    } else if (auto mi = std::get_if<std::int64_t Scene::*>(&f.member)) {
      const std::int64_t v = this->**mi;
      if (!in_range(f, static_cast<double>(v)))
        return bad(f.key, std::to_string(v), "must be an integer in " + range_text(f));
    } else if (auto e = std::get_if<EnumField>(&f.member)) {
      const int v = e->get(*this);
      if (v < 0 || v >= static_cast<int>(e->names.size())) return bad(f.key, std::to_string(v), "unknown value");
    }
  }
  // Cross-field rules.
  if (height_rmax <= 2.0 * piston_rmax + 4.0)
    return bad("height_rmax", fmt_double(height_rmax),
               "must exceed 2 * piston_rmax + 4 = " + fmt_double(2.0 * piston_rmax + 4.0) + " to leave a sample");
  if (clumps()) {
    // The minimum image needs the largest interaction range below W/2.
    const double bound = 1.0 + 2.0 * angularity / std::sqrt(3.0);  // clump radius / Rmax
    if (width_rmax < 4.0 * bound)
      return bad("width_rmax", fmt_double(width_rmax),
                 "must be >= 4 clump radii = " + fmt_double(4.0 * bound) + " Rmax for angularity " +
                     fmt_double(angularity));
  }
  if (eps_min >= eps_max) return bad("eps_min", fmt_double(eps_min), "must be below eps_max");
  if (until_stationary && max_cycles < kStationaryWindow)
    return bad("max_cycles", std::to_string(max_cycles),
               "must be >= " + std::to_string(kStationaryWindow) +
                   " for until_stationary (the cycles the stationarity test compares)");
  const double n = estimated_grains();
  if (n > static_cast<double>(max_grains))
    return bad("max_grains", std::to_string(max_grains),
               "the box holds about " + std::to_string(static_cast<long long>(n)) +
                   " grains; raise max_grains or shrink width_rmax/height_rmax");
  return Status::Ok();
}

nlohmann::json Scene::to_json() const {
  nlohmann::json j = nlohmann::json::object();
  for (const Field& f : fields()) {
    if (auto m = std::get_if<double Scene::*>(&f.member)) j[f.key] = this->**m;
    else if (auto mi = std::get_if<std::int64_t Scene::*>(&f.member)) j[f.key] = this->**mi;
    else if (auto mb = std::get_if<bool Scene::*>(&f.member)) j[f.key] = this->**mb;
    else if (auto e = std::get_if<EnumField>(&f.member)) j[f.key] = e->names.at(e->get(*this));
  }
  if (until_stationary) j["cycles"] = "until_stationary";
  return j;
}

std::string Scene::canonical() const { return to_json().dump(); }

std::string Scene::hash() const {
  const std::string c = canonical();
  unsigned char md[SHA256_DIGEST_LENGTH];
  SHA256(reinterpret_cast<const unsigned char*>(c.data()), c.size(), md);
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned char b : md) {
    out += hex[b >> 4];
    out += hex[b & 15];
  }
  return out;
}

Result<Scene> Scene::from_json(const nlohmann::json& j) {
  if (!j.is_object()) return Status::InvalidArgument("scene must be a JSON object, got " + std::string(j.type_name()));
  Scene s;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& key = it.key();
    const nlohmann::json& v = it.value();
    const Field* f = nullptr;
    for (const Field& cand : fields())
      if (key == cand.key) f = &cand;
    if (!f)
      return Status::InvalidArgument("unknown scene field '" + (key.size() > 64 ? key.substr(0, 64) + "..." : key) +
                                     "' (see `granlab-worker fields`)");
    const std::string shown = v.dump().substr(0, 80);
    if (key == "cycles" && v.is_string()) {
      if (v.get<std::string>() != "until_stationary")
        return bad(key, shown, "must be a positive integer or \"until_stationary\"");
      s.until_stationary = true;
      continue;
    }
    if (auto m = std::get_if<double Scene::*>(&f->member)) {
      if (!v.is_number()) return bad(key, shown, "must be a number");
      s.*(*m) = v.get<double>();
    } else if (auto mi = std::get_if<std::int64_t Scene::*>(&f->member)) {
      if (v.is_number_float()) {
        const double d = v.get<double>();
        if (!std::isfinite(d) || d != std::floor(d) || std::fabs(d) > 9.0e15) return bad(key, shown, "must be an integer");
        s.*(*mi) = static_cast<std::int64_t>(d);
      } else if (v.is_number_unsigned()) {
        const auto u = v.get<std::uint64_t>();
        if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) return bad(key, shown, "too large");
        s.*(*mi) = static_cast<std::int64_t>(u);
      } else if (v.is_number_integer()) {
        s.*(*mi) = v.get<std::int64_t>();
      } else {
        return bad(key, shown, "must be an integer");
      }
    } else if (auto mb = std::get_if<bool Scene::*>(&f->member)) {
      if (v.is_boolean()) s.*(*mb) = v.get<bool>();
      else if (v.is_string() && (v == "on" || v == "off")) s.*(*mb) = (v == "on");
      else return bad(key, shown, "must be true/false (or \"on\"/\"off\")");
    } else if (auto e = std::get_if<EnumField>(&f->member)) {
      if (!v.is_string()) return bad(key, shown, "must be a string");
      int found = -1;
      for (size_t k = 0; k < e->names.size(); ++k)
        if (v.get<std::string>() == e->names[k]) found = static_cast<int>(k);
      if (found < 0) {
        std::string allowed;
        for (const char* n : e->names) allowed += std::string(allowed.empty() ? "" : ", ") + n;
        return bad(key, shown, "must be one of: " + allowed);
      }
      e->set(s, found);
    }
  }
  if (Status st = s.validate(); !st.ok()) return st;
  return s;
}

Status Scene::check_json_text(std::string_view text) {
  // Hostile-input guards before nlohmann sees the text (found by the fault
  // tests): nlohmann stops at a NUL byte as if the input ended there, so
  // "{...}\0garbage" was accepted; and its DOM costs tens of bytes per level
  // of nesting, so a few MB of '[' took seconds and gigabytes.
  constexpr std::size_t kMaxBytes = 1u << 20;
  constexpr int kMaxDepth = 64;
  if (text.size() > kMaxBytes)
    return Status::InvalidArgument("scene JSON is " + std::to_string(text.size()) + " bytes; the limit is " +
                                   std::to_string(kMaxBytes));
  if (const auto nul = text.find('\0'); nul != std::string_view::npos)
    return Status::InvalidArgument("scene is not valid JSON: a NUL byte at offset " + std::to_string(nul));
  if (const auto at = json_too_deep_at(text, kMaxDepth); at != std::string_view::npos)
    return Status::InvalidArgument("scene JSON is nested deeper than " + std::to_string(kMaxDepth) +
                                   " levels (at offset " + std::to_string(at) + ")");
  return Status::Ok();
}

Result<Scene> Scene::parse(std::string_view text) {
  if (Status g = check_json_text(text); !g.ok()) return g;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::exception& e) {
    // nlohmann's message names the offending token and its position.
    std::string what = e.what();
    if (what.size() > 300) what = what.substr(0, 300) + "...";  // "last read" may quote a long token
    return Status::InvalidArgument("scene is not valid JSON: " + what);
  }
  return from_json(j);
}

Result<Scene> Scene::load_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Io("cannot open scene file '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  auto r = parse(ss.str());
  if (!r.ok()) return Status::InvalidArgument(path + ": " + r.status().message());
  return r;
}

std::string Scene::help() {
  const Scene d;
  const nlohmann::json dj = d.to_json();
  std::ostringstream o;
  for (const Field& f : fields()) {
    o << "  " << f.key << " (default " << dj[f.key].dump();
    if (*f.unit) o << " " << f.unit;
    o << ")";
    if (std::holds_alternative<double Scene::*>(f.member) || std::holds_alternative<std::int64_t Scene::*>(f.member))
      o << " range " << range_text(f);
    o << "\n      " << f.help << "\n";
  }
  return o.str();
}

}  // namespace granlab
