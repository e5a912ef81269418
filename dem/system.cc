#include "dem/system.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include "dem/clump_contacts.h"
#include "dem/math_constants.h"
#include "dem/measure.h"
#include "dem/restitution.h"
#include "dem/stepper.h"
#include "dem/timestep.h"

namespace granlab {
namespace {

using ForceFn = unsigned (*)(State&, const ForceCtx&);

template <Features F>
unsigned force_entry_scalar(State& s, const ForceCtx& c) {
  return compute_pair_forces<F>(s, c);
}
template <Features F>
unsigned force_entry_avx512(State& s, const ForceCtx& c) {
  return compute_pair_forces_two_pass<F>(s, c, &pair_forces_pass1_avx512);
}
template <Features F>
unsigned force_entry_avx2(State& s, const ForceCtx& c) {
  return compute_pair_forces_two_pass<F>(s, c, &pair_forces_pass1_avx2);
}

ForceFn pick_forces(Features f, ForceKernel k) {
  return visit_features(f, [k]<Features F>() -> ForceFn {
    switch (k) {
      case ForceKernel::kAvx512: return &force_entry_avx512<F>;
      case ForceKernel::kAvx2: return &force_entry_avx2<F>;
      case ForceKernel::kScalar: break;
    }
    return &force_entry_scalar<F>;
  });
}

template <bool kRot, BodyDamping D>
void disks_kd_entry(State& s, const IntegrateCtx& c, double) {
  disks_kick_drift<kRot, D>(s, c);
}
template <BodyDamping D>
void clumps_kd_entry(State& s, const IntegrateCtx& c, double lever) {
  clumps_kick_drift<D>(s, c, lever);
}

template <BodyDamping D>
void pick_integrator(bool clumps, bool rot, void (*&kd)(State&, const IntegrateCtx&, double),
                     void (*&k)(State&, const IntegrateCtx&)) {
  if (clumps) {
    kd = &clumps_kd_entry<D>;
    k = &clumps_kick<D>;
  } else if (rot) {
    kd = &disks_kd_entry<true, D>;
    k = &disks_kick<true, D>;
  } else {
    kd = &disks_kd_entry<false, D>;
    k = &disks_kick<false, D>;
  }
}

const char* damping_name(BodyDamping d) {
  switch (d) {
    case BodyDamping::kNone: return "none";
    case BodyDamping::kCundall: return "cundall";
    case BodyDamping::kViscous: return "viscous";
  }
  return "?";
}

}  // namespace

Status System::compose() {
  const Scene& sc = scene_;
  const bool clumps = sc.clumps();
  feat_.rotation = sc.rotating();
  feat_.tangential = sc.mu > 0.0;
  feat_.tsuji = sc.damping == Damping::kRestitution;
  feat_.weighted = sc.clumps();
  force_kernel_ = best_force_kernel();
  force_fn_ = pick_forces(feat_, force_kernel_);
  body_damping_ = sc.damping == Damping::kCundall   ? BodyDamping::kCundall
                  : sc.damping == Damping::kViscous ? BodyDamping::kViscous
                                                    : BodyDamping::kNone;
  switch (body_damping_) {
    case BodyDamping::kNone: pick_integrator<BodyDamping::kNone>(clumps, feat_.rotation, kick_drift_fn_, kick_fn_); break;
    case BodyDamping::kCundall:
      pick_integrator<BodyDamping::kCundall>(clumps, feat_.rotation, kick_drift_fn_, kick_fn_);
      break;
    case BodyDamping::kViscous:
      pick_integrator<BodyDamping::kViscous>(clumps, feat_.rotation, kick_drift_fn_, kick_fn_);
      break;
  }
  law_.cp = ContactParams{sc.kn, sc.ks, sc.gamma_n, sc.gamma_s, sc.mu};
  law_.tsuji_tangential_ratio = sc.tangential_damping_ratio;
  if (feat_.tsuji) c_tsuji_ = tsuji_coefficient(sc.restitution);
  ictx_.cundall_alpha = sc.cundall_alpha;
  skin_ = sc.skin_rmax * max_radius_;
  plp_ = PairListParams{width_, skin_, max_radius_, clumps, feat_.tangential, true};

  // The history array must exist before the first rebuild carries it.
  rebuild();
  // A given configuration may already overlap more than the scene's sizing.
  size_dt(std::max(sc.dt_overlap, 1.25 * max_overlap_ratio()));
  refresh_forces();
  return Status::Ok();
}

void System::size_dt(double overlap_ratio) {
  dt_overlap_ = overlap_ratio;
  BodyStiffnessInput in;
  const bool clumps = scene_.clumps();
  const ParticleArrays& p = s_.p;
  if (clumps) {
    const BodyArrays& B = s_.b;
    for (std::size_t b = 0; b < B.size(); ++b) {
      const double rho = lever_ + p.r[3 * b];
      const double w = B.inv_mass[b] + rho * rho * B.inv_inertia[b];
      in.radius.push_back(p.r[3 * b]);
      in.w_normal.push_back(w);
      in.w_tangent.push_back(w);
    }
  } else {
    for (std::size_t i = 0; i < p.size(); ++i) {
      in.radius.push_back(p.r[i]);
      in.w_normal.push_back(p.inv_mass[i]);
      in.w_tangent.push_back(p.inv_mass[i] + (feat_.rotation ? p.r[i] * p.r[i] * p.inv_inertia[i] : 0.0));
    }
  }
  const double omega = max_contact_frequency(in, scene_.kn, scene_.ks, overlap_ratio);
  t_c_ = 2.0 * kPi / omega;
  dt_ = scene_.dt_safety * t_c_;
  ictx_.dt = dt_;
  ictx_.viscous_eta = body_damping_ == BodyDamping::kViscous ? scene_.viscous_coeff / t_c_ : 0.0;
}

void System::rebuild(double skin) {
  PairListParams prm = plp_;
  prm.skin = skin;
  rebuild_pairs(s_, prm, pair_scratch_);
  if (feat_.weighted) group_clump_pairs(s_);
  if (feat_.tsuji) {
    // eta = c(e) sqrt(m_eff k_n sqrt(R_eff)), m_eff from the bodies' inverse masses.
    s_.eta.resize(s_.pairs.size());
    const bool clumps = scene_.clumps();
    for (std::size_t k = 0; k < s_.pairs.size(); ++k) {
      const Pair& pr = s_.pairs[k];
      const double wi = clumps ? s_.b.inv_mass[pr.i / 3] : s_.p.inv_mass[pr.i];
      const double wj = clumps ? s_.b.inv_mass[pr.j / 3] : s_.p.inv_mass[pr.j];
      s_.eta[k] = c_tsuji_ * std::sqrt(scene_.kn * pr.sqrt_reff / (wi + wj));
    }
  }
}

void System::refresh_caches() {
  index_rows(s_);
  if (feat_.weighted) {
    group_clump_pairs(s_);
    clump_contact_weights(s_, width_, s_.pair_w);
  }
}

unsigned System::compute_forces(double spring_dt) {
  ParticleArrays& p = s_.p;
  std::fill(p.fx.begin(), p.fx.end(), 0.0);
  std::fill(p.fy.begin(), p.fy.end(), 0.0);
  if (feat_.rotation) std::fill(p.torque.begin(), p.torque.end(), 0.0);
  if (feat_.weighted) clump_contact_weights(s_, width_, s_.pair_w);
  ForceCtx c;
  static_cast<ContactLaw&>(c) = law_;
  c.dt = spring_dt;
  c.overlap_limit = dt_overlap_;
  const unsigned flags = force_fn_(s_, c);
  if (scene_.clumps()) clumps_gather(s_);
  return flags;
}

void System::refresh_forces() { compute_forces(0.0); }  // the springs do not advance

Status System::check_state(double e0, bool work_free) const {
  const ParticleArrays& p = s_.p;
  double acc = 0.0;
  for (std::size_t i = 0; i < s_.n_sample; ++i) acc += p.x[i] + p.y[i] + p.vx[i] + p.vy[i];
  if (feat_.rotation)
    for (std::size_t i = 0; i < s_.n_sample; ++i) acc += p.omega[i];
  if (!std::isfinite(acc)) return Status::Numerical("NaN or inf in the grain state");
  // A sample grain below the lowest bottom-piston grain or above the highest
  // top-piston grain has escaped through a piston.
  double lo = y_lo_, hi = y_hi_;
  if (s_.n_bottom > s_.n_sample) {
    lo = 1e300;
    for (std::size_t i = s_.n_sample; i < s_.n_bottom; ++i) lo = std::min(lo, p.y[i]);
  }
  if (p.size() > s_.n_bottom) {
    hi = -1e300;
    for (std::size_t i = s_.n_bottom; i < p.size(); ++i) hi = std::max(hi, p.y[i]);
  }
  for (std::size_t i = 0; i < s_.n_sample; ++i)
    if (p.y[i] < lo || p.y[i] > hi) {
      std::ostringstream m;
      m << "grain id " << p.id[i] << " left the box (y = " << p.y[i] << " m, allowed [" << lo << ", " << hi << "])";
      return Status::Numerical(m.str());
    }
  if (work_free) {
    const double e1 = kinetic_energy() + elastic_energy();
    if (e1 > e0 * (1.0 + scene_.energy_growth_tol) + 1e-300) {
      std::ostringstream m;
      m << "energy grew from " << e0 << " J to " << e1 << " J with no work input";
      return Status::Numerical(m.str());
    }
  }
  return Status::Ok();
}

Status System::run(std::int64_t steps) {
  VerletStepper verlet(*this);
  return verlet.run(steps);
}

System::OverlapStats System::overlap_stats() const {
  const ParticleArrays& p = s_.p;
  OverlapStats o;
  double sum = 0;
  for (const Pair& pr : s_.pairs) {
    const double xi = separation(p, pr).overlap(pr.sumr);
    if (xi <= 0) continue;
    ++o.contacts;
    sum += xi / pr.sumr;
    o.max = std::max(o.max, xi / pr.sumr);
  }
  o.mean = o.contacts ? sum / static_cast<double>(o.contacts) : 0.0;
  return o;
}

void System::set_piston_velocity(double v_bottom, double v_top) {
  s_.piston_v[0] = v_bottom;
  s_.piston_v[1] = v_top;
  for (std::size_t i = s_.n_sample; i < s_.p.size(); ++i) {
    s_.p.vx[i] = 0.0;
    s_.p.vy[i] = i < s_.n_bottom ? v_bottom : v_top;
  }
  if (scene_.clumps())
    for (std::size_t b = s_.nb_sample; b < s_.b.size(); ++b) s_.b.vy[b] = b < s_.nb_bottom ? v_bottom : v_top;
}

double System::kinetic_energy() const {
  double e = 0.0;
  if (scene_.clumps()) {
    const BodyArrays& B = s_.b;
    for (std::size_t b = 0; b < s_.nb_sample; ++b)
      e += 0.5 * ((B.vx[b] * B.vx[b] + B.vy[b] * B.vy[b]) / B.inv_mass[b] + B.omega[b] * B.omega[b] / B.inv_inertia[b]);
    return e;
  }
  const ParticleArrays& p = s_.p;
  for (std::size_t i = 0; i < s_.n_sample; ++i) {
    e += 0.5 * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i]) / p.inv_mass[i];
    if (feat_.rotation) e += 0.5 * p.omega[i] * p.omega[i] / p.inv_inertia[i];
  }
  return e;
}

double System::elastic_energy() const {
  const ParticleArrays& p = s_.p;
  double e = 0.0;
  for (std::size_t k = 0; k < s_.pairs.size(); ++k) {
    const Pair& pr = s_.pairs[k];
    const double xi = separation(p, pr).overlap(pr.sumr);
    if (xi <= 0.0) continue;
    // Clumps: the weights of the last force evaluation (the energy of a
    // physical contact is counted once, like its force).
    const double wk = feat_.weighted ? s_.pair_w[k] : 1.0;
    e += wk * hertz_energy(pr.sqrt_reff, xi, scene_.kn);
    if (feat_.tangential) e += wk * spring_energy(std::sqrt(xi) * pr.sqrt_reff, s_.history[k], scene_.ks);
  }
  return e;
}

double System::max_overlap_ratio() const {
  const ParticleArrays& p = s_.p;
  double m = 0.0;
  for (const Pair& pr : s_.pairs) {
    const double xi = separation(p, pr).overlap(pr.sumr);
    m = std::max(m, xi / pr.sumr);
  }
  return m;
}

std::int64_t System::contacts() const {
  const ParticleArrays& p = s_.p;
  std::int64_t c = 0;
  for (const Pair& pr : s_.pairs) {
    c += separation(p, pr).d2() < pr.sumr * pr.sumr;
  }
  return c;
}

System::ForceBalance System::force_balance() const {
  ForceBalance fb;
  const ParticleArrays& p = s_.p;
  double net = 0;
  std::size_t nb = 0;
  if (scene_.clumps()) {
    for (std::size_t b = 0; b < s_.nb_sample; ++b, ++nb) net += std::hypot(s_.b.fx[b], s_.b.fy[b]);
  } else {
    for (std::size_t i = 0; i < s_.n_sample; ++i, ++nb) net += std::hypot(p.fx[i], p.fy[i]);
  }
  // Mean over physical contacts: a clump's member contacts count by weight.
  double fc = 0, nc = 0;
  for (std::size_t k = 0; k < s_.pairs.size(); ++k) {
    const Pair& pr = s_.pairs[k];
    const double xi = separation(p, pr).overlap(pr.sumr);
    if (xi <= 0) continue;
    const double wk = feat_.weighted ? s_.pair_w[k] : 1.0;
    fc += wk * hertz_force(std::sqrt(xi) * pr.sqrt_reff, xi, scene_.kn);
    nc += wk;
  }
  double torque = 0;
  if (scene_.clumps()) {
    for (std::size_t b = 0; b < s_.nb_sample; ++b) torque += std::fabs(s_.b.torque[b]) / (lever_ + p.r[3 * b]);
  } else if (feat_.rotation) {
    for (std::size_t i = 0; i < s_.n_sample; ++i) torque += std::fabs(p.torque[i]) / p.r[i];
  }
  fb.mean_net = nb ? net / static_cast<double>(nb) : 0.0;
  fb.mean_torque = nb ? torque / static_cast<double>(nb) : 0.0;
  fb.mean_contact = nc > 0 ? fc / nc : 0.0;
  return fb;
}

double System::piston_force(int which) const {
  const std::size_t b = which == 0 ? s_.n_sample : s_.n_bottom, e = which == 0 ? s_.n_bottom : s_.p.size();
  double f = 0.0;
  for (std::size_t i = b; i < e; ++i) f += s_.p.fy[i];
  return f;
}

std::vector<ForceKernel> available_force_kernels() {
  std::vector<ForceKernel> k{ForceKernel::kScalar};
  if (avx2_kernel_usable()) k.push_back(ForceKernel::kAvx2);
  if (avx512_kernel_usable()) k.push_back(ForceKernel::kAvx512);
  return k;
}

ForceKernel best_force_kernel() { return available_force_kernels().back(); }

const char* force_kernel_name(ForceKernel k) {
  switch (k) {
    case ForceKernel::kAvx512: return "avx512";
    case ForceKernel::kAvx2: return "avx2";
    case ForceKernel::kScalar: break;
  }
  return "scalar";
}

Status System::set_force_kernel(ForceKernel k) {
  const auto avail = available_force_kernels();
  if (std::find(avail.begin(), avail.end(), k) == avail.end())
    return Status::FailedPrecondition(std::string("force kernel ") + force_kernel_name(k) +
                                      " is not available on this CPU or in this build");
  force_kernel_ = k;
  force_fn_ = pick_forces(feat_, k);
  return Status::Ok();
}

std::string System::pipeline() const {
  std::ostringstream o;
  o << "bodies=" << (scene_.clumps() ? "clumps" : "disks") << " forces<rotation=" << feat_.rotation
    << ",tangential=" << feat_.tangential << ",damping=" << (feat_.tsuji ? "tsuji" : "study_gamma")
    << (feat_.weighted ? ",member_weights=1" : "") << ",kernel=" << force_kernel_name(force_kernel_)
    << "> integrate<rotation=" << feat_.rotation << ",body_damping=" << damping_name(body_damping_) << ">";
  return o.str();
}

}  // namespace granlab
