#include "dem/protocol.h"

#include <chrono>
#include <cstring>
#include <limits>
#include <type_traits>
#include <cmath>

#include "dem/entropy.h"
#include "dem/math_constants.h"
#include "dem/relax.h"
#include "dem/serial.h"
#include "dem/sliding_theory.h"

namespace granlab {
namespace {

constexpr double kStrainEps = 1e-9;  // strain comparisons tolerate round-off of accumulated steps
constexpr std::uint32_t kProtoMagic = 0x474c5052;  // "GLPR"
// 4: the stationarity history (three vectors) in place of the previous
// cycle's three values; version 3 bytes still resume (a history of one).
// 5: the cycle's path (loop work, ratchet) and the final loading state's
// anisotropies; older bytes resume without them for the cycle under way.
constexpr std::uint32_t kProtoVersion = 5;
constexpr std::uint32_t kOldestProtoVersion = 3;

// FNV-1a over the payload: a flipped or truncated byte is an error, never a
// silently different resumed run.
std::uint64_t fnv1a(std::string_view b) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : b) h = (h ^ c) * 1099511628211ULL;
  return h;
}

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

}  // namespace

const char* phase_name(Phase p) { return p == Phase::kLoad ? "load" : "unload"; }

Result<Protocol> Protocol::create(const Scene& scene) {
  auto sys = System::build(scene);
  if (!sys.ok()) return sys.status();
  Protocol pr(std::move(sys).value());
  pr.mp_.h0 = sample_height(pr.sys_);
  pr.mp_.angle_bins = static_cast<int>(scene.angle_bins);
  pr.mp_.overlap_bins = static_cast<int>(scene.overlap_bins);
  return pr;
}

double Protocol::strain_centre() const {
  double fb = 0, ft = 0;
  sample_height(sys_, &fb, &ft);
  return 0.5 * (fb + ft);
}

Status Protocol::emit_state(ProtocolObserver& obs, Phase phase, const Relaxed& r, double wall) {
  auto m = measure(sys_, mp_);
  if (!m.ok()) return m.status();
  StateRecord rec;
  rec.cycle = cycle_;
  rec.phase = phase;
  rec.index = index_++;
  rec.cycle_index = cycle_index_++;
  rec.m = std::move(m).value();
  rec.steps = r.steps;
  rec.sim_time = sys_.state().time;
  rec.criterion = r.criterion;
  rec.converged = r.converged;
  rec.dt = sys_.dt();
  rec.wall_s = wall;
  if (rec.index == 0) {
    cycle_eps_start_ = rec.m.eps_yy;
  } else {
    cycle_work_ += 0.5 * (rec.m.sigma_yy + last_sigma_yy_) * (rec.m.eps_yy - last_eps_);
  }
  last_eps_ = rec.m.eps_yy;
  last_sigma_yy_ = rec.m.sigma_yy;
  last_sigma_xx_ = rec.m.sigma_xx_line;
  last_lw_xx_ = rec.m.lw_xx;
  if (phase == Phase::kLoad) {
    cycle_load_.push_back({rec.m.eps_yy, rec.m.sigma_yy, rec.m.sigma_xx_line});
    cycle_load_lw_xx_.push_back(rec.m.lw_xx);
    cycle_tally_.coordination = rec.m.coordination;
    cycle_tally_.porosity = rec.m.porosity;
    cycle_tally_.entropy = rec.m.entropy;
    cycle_tally_.angle_counts = rec.m.angle_counts;
    cycle_tally_.a_c = rec.m.fabric.contact.a;
    cycle_tally_.a_n = rec.m.fabric.normal_force.a;
    cycle_tally_.a_t = rec.m.fabric.tangential_force.a;
    cycle_tally_.q_over_p_sff = rec.m.fabric.sff_q_over_p;
    ++cycle_tally_.load_states;
  } else {
    ++cycle_tally_.unload_states;
  }
  cycle_tally_.steps += r.steps;
  job_tally_.steps += r.steps;
  obs.on_state(rec);
  last_m_ = std::move(rec.m);
  return Status::Ok();
}

void Protocol::emit_snapshot(ProtocolObserver& obs, const char* label) {
  // The state just emitted: index_ already points past it.
  obs.on_snapshot(take_snapshot(sys_, last_m_, cycle_, index_ - 1, phase_ == Phase::kLoad, label));
}

namespace {
// A fit's value, or the reason it failed (cycle rows carry either).
template <class T>
void fit_or_reason(Result<T> r, std::optional<T>& value, std::string& reason) {
  if (r.ok()) value = std::move(r).value();
  else reason = r.status().message();
}
}  // namespace

Status Protocol::finish_cycle(ProtocolObserver& obs, bool complete) {
  const Scene& sc = sys_.scene();
  CycleRecord c = cycle_tally_;
  c.cycle = cycle_;
  c.complete = complete;
  if (cycle_path_known_) {
    c.loop_work = cycle_work_;
    c.strain_ratchet = last_eps_ - cycle_eps_start_;
  }
  // States that carry no stress (the deposit: round-off of ~1e-13 Pa) would
  // make sigma0 of the K fit meaningless; fits use states above 1e-6 of the
  // cycle's peak stress.
  double peak = 0;
  for (const auto& s : cycle_load_) peak = std::max(peak, s.sigma_yy);
  const double floor = 1e-6 * peak;
  std::vector<MohrState> ms, ms_lw;
  for (std::size_t k = 0; k < cycle_load_.size(); ++k)
    if (cycle_load_[k].sigma_yy > floor) {
      ms.push_back({cycle_load_[k].sigma_yy, cycle_load_[k].sigma_xx});
      ms_lw.push_back({cycle_load_[k].sigma_yy, cycle_load_lw_xx_[k]});
    }
  fit_or_reason(fit_mohr_coulomb(ms), c.mohr, c.mohr_error);
  fit_or_reason(fit_mohr_coulomb(ms_lw), c.mohr_lw, c.mohr_lw_error);
  fit_or_reason(fit_mohr_coulomb_no_cohesion(ms), c.mohr_c0, c.mohr_c0_error);
  std::vector<BulkLoadingState> bs;
  for (const auto& s : cycle_load_)
    if (s.sigma_yy > floor) bs.push_back(s);
  fit_or_reason(analyze_bulk_modulus(bs), c.bulk, c.bulk_error);
  // Stationarity over the last cycles (dem/stationarity.h, docs/physics.md, Cycles).
  if (c.mohr) {
    hist_mu_.push_back(c.mohr->mu);
    hist_porosity_.push_back(c.porosity);
    hist_z_.push_back(c.coordination);
  } else {
    hist_mu_.clear(), hist_porosity_.clear(), hist_z_.clear();
  }
  std::vector<CycleLevels> levels(hist_mu_.size());
  for (std::size_t k = 0; k < levels.size(); ++k) levels[k] = {hist_mu_[k], hist_porosity_[k], hist_z_[k]};
  const StationarityRule rule{kStationaryWindow, sc.stationary_mu_tol,
                              sc.stationary_porosity_tol, sc.stationary_z_tol};
  c.drift = drift_per_cycle(levels, rule.window);
  c.stationary = stationary(levels, rule);
  if (c.stationary && !limit_cycle_) limit_cycle_ = cycle_;
  if (c.mohr) {
    last_mu_m_ = c.mohr->mu;
    have_mu_m_ = true;
  } else {
    have_mu_m_ = false;
  }
  last_angles_ = c.angle_counts;
  obs.on_cycle(c);

  const bool done = sc.until_stationary ? (c.stationary || cycle_ >= sc.max_cycles) : cycle_ >= sc.cycles;
  if (done) {
    finish_job(obs);
    return Status::Ok();
  }
  // The last state of this cycle is the first loading state of the next.
  ++cycle_;
  phase_ = Phase::kLoad;
  cycle_index_ = 1;
  cycle_tally_.load_states = cycle_tally_.unload_states = 0;
  cycle_load_.assign(1, BulkLoadingState{last_eps_, last_sigma_yy_, last_sigma_xx_});
  cycle_load_lw_xx_.assign(1, last_lw_xx_);
  cycle_tally_.steps = 0;
  cycle_tally_.wall_s = 0;
  cycle_eps_start_ = last_eps_;
  cycle_work_ = 0;
  cycle_path_known_ = true;
  return Status::Ok();
}

void Protocol::finish_job(ProtocolObserver& obs) {
  const Scene& sc = sys_.scene();
  JobRecord j = job_tally_;
  j.cycles = cycle_;
  j.limit_cycle = limit_cycle_;
  j.states = index_;
  std::vector<double> probs;
  if (auto h = AngleHistogram::from_counts(last_angles_); h.ok() && h->total() > 0) probs = *h->probabilities();
  if (probs.empty()) {
    j.phi_min_reason = "no contacts at the final loading state";
  } else if (!have_mu_m_) {
    j.phi_min_reason = "the last cycle has no Mohr-Coulomb fit";
  } else if (auto s = solve_phi_min(sc.mu, probs, last_mu_m_); !s.ok()) {
    j.phi_min_reason = s.status().message();
  } else if (!s->found) {
    j.phi_min_reason = "no solution: " + s->reason;
  } else {
    j.phi_min_deg = s->phi_min * 180.0 / kPi;
  }
  if (!probs.empty())
    if (auto t = sliding_theory(sc.mu, probs, sc.theory_phi_min_deg * kPi / 180.0); t.ok()) j.theory_mu_m = t.value();
  finished_ = true;
  obs.on_job(j);
}

Status Protocol::run(ProtocolObserver& obs) {
  const Scene& sc = sys_.scene();
  auto account = [&](double w) {
    cycle_tally_.wall_s += w;
    job_tally_.wall_s += w;
  };
  if (!started_) {
    // The deposited packing is the first loading state: touching contacts,
    // zero overlap, at rest.
    started_ = true;
    cycle_load_.clear();
    cycle_load_lw_xx_.clear();
    if (Status st = emit_state(obs, Phase::kLoad, Relaxed{0, 0.0, true}, 0.0); !st.ok()) return st;
    emit_snapshot(obs, "start");
    if (obs.should_stop()) return Status::Ok();
  }
  while (!finished_) {
    const auto t0 = Clock::now();
    const double sign = phase_ == Phase::kLoad ? 1.0 : -1.0;
    Result<Relaxed> r = Relaxed{};
    if (sc.loading == LoadingMode::kContinuous) {
      r = advance_continuous(sys_, sign * sc.strain_step, mp_.h0, last_sigma_yy_);
    } else {
      if (sc.affine_strain) {
        const double h = sample_height(sys_);
        sys_.strain_y(sign * sc.strain_step * mp_.h0 / h, strain_centre());
      } else {
        const double dy = 0.5 * sc.strain_step * mp_.h0 * sign;
        sys_.move_pistons(dy, -dy);
      }
      r = relax(sys_);
    }
    if (!r.ok()) return r.status();
    const double wall = since(t0);
    account(wall);
    if (Status st = emit_state(obs, phase_, r.value(), wall); !st.ok()) return st;
    // Transitions are decided right after each state, so a checkpoint taken
    // at any state boundary knows what comes next.
    if (phase_ == Phase::kLoad) {
      if (last_eps_ >= sc.eps_max - kStrainEps) {
        emit_snapshot(obs, "final_load");
        phase_ = Phase::kUnload;
      }
    } else if (last_sigma_yy_ < sc.sigma_unload_mpa * 1e6) {
      emit_snapshot(obs, "end");
      if (Status st = finish_cycle(obs, true); !st.ok()) return st;
    } else if (last_eps_ <= sc.eps_min + kStrainEps) {
      emit_snapshot(obs, "end");
      if (Status st = finish_cycle(obs, false); !st.ok()) return st;
    }
    if (obs.should_stop()) break;
  }
  return Status::Ok();
}

// The order of the bytes of protocol versions 3 to 5 (`version`: of the
// bytes being read; writing is always the current one).
template <class P, class V>
void Protocol::checkpointed_fields(P& p, std::uint32_t version, V&& v) {
  v(p.mp_.h0);
  v(p.cycle_);
  v(p.phase_);
  for (auto* x : {&p.index_, &p.cycle_index_}) v(*x);
  for (auto* x : {&p.started_, &p.finished_}) v(*x);
  for (auto* x : {&p.cycle_tally_.load_states, &p.cycle_tally_.unload_states}) v(*x);
  v(p.cycle_load_);
  v(p.cycle_load_lw_xx_);
  // The latest state, then the cycle's final loading state.
  for (auto* x : {&p.last_lw_xx_, &p.last_eps_, &p.last_sigma_yy_, &p.last_sigma_xx_, &p.cycle_tally_.coordination,
                  &p.cycle_tally_.porosity, &p.cycle_tally_.entropy})
    v(*x);
  v(p.cycle_tally_.angle_counts);
  if (version >= 4) {
    for (auto* x : {&p.hist_mu_, &p.hist_porosity_, &p.hist_z_}) v(*x);
  } else if constexpr (!std::is_const_v<P>) {
    // Version 3 kept the previous cycle's values only: a history of one.
    std::optional<double> mu, porosity, z;
    for (auto* x : {&mu, &porosity, &z}) v(*x);
    p.hist_mu_.clear(), p.hist_porosity_.clear(), p.hist_z_.clear();
    if (mu && porosity && z) p.hist_mu_ = {*mu}, p.hist_porosity_ = {*porosity}, p.hist_z_ = {*z};
  }
  v(p.limit_cycle_);
  v(p.last_mu_m_);
  v(p.have_mu_m_);
  v(p.last_angles_);
  for (auto* x : {&p.job_tally_.steps, &p.cycle_tally_.steps}) v(*x);
  for (auto* x : {&p.cycle_tally_.wall_s, &p.job_tally_.wall_s}) v(*x);
  if (version >= 5) {
    for (auto* x : {&p.cycle_eps_start_, &p.cycle_work_, &p.cycle_tally_.a_c, &p.cycle_tally_.a_n,
                    &p.cycle_tally_.a_t, &p.cycle_tally_.q_over_p_sff})
      v(*x);
  } else if constexpr (!std::is_const_v<P>) {
    // Unknown until the cycle's next loading state, if it has one: null in
    // the cycle's row, not the zeros of a measure never taken.
    p.cycle_path_known_ = false;
    const double unknown = std::numeric_limits<double>::quiet_NaN();
    for (double* x : {&p.cycle_tally_.a_c, &p.cycle_tally_.a_n, &p.cycle_tally_.a_t, &p.cycle_tally_.q_over_p_sff})
      *x = unknown;
  }
}

std::string Protocol::checkpoint() const {
  Writer w(kProtoMagic, kProtoVersion);
  w.put_str(sys_.save());
  checkpointed_fields(*this, kProtoVersion, [&w](const auto& x) { w.put(x); });
  std::string out = w.take();
  const std::uint64_t sum = fnv1a(out);
  out.append(reinterpret_cast<const char*>(&sum), sizeof sum);
  return out;
}

namespace {

// The checksum, magic and version of a protocol checkpoint; leaves `r` at
// the system's saved bytes, which it reads into `sys_bytes`.
Status read_envelope(Reader& r, std::string& sys_bytes, std::uint32_t& version) {
  std::uint32_t magic = 0;
  if (!r.get(magic) || magic != kProtoMagic) return Status::InvalidArgument("checkpoint: not a granlab protocol");
  if (!r.get(version) || version < kOldestProtoVersion || version > kProtoVersion)
    return Status::InvalidArgument("checkpoint: unsupported protocol version " + std::to_string(version));
  if (!r.get_str(sys_bytes)) return Status::InvalidArgument("checkpoint: truncated");
  return Status::Ok();
}

// The bytes before the trailing checksum, if it matches.
Result<std::string_view> checked_body(std::string_view all) {
  if (all.size() < sizeof(std::uint64_t)) return Status::InvalidArgument("checkpoint: truncated");
  const std::string_view bytes = all.substr(0, all.size() - sizeof(std::uint64_t));
  std::uint64_t sum = 0;
  std::memcpy(&sum, all.data() + bytes.size(), sizeof sum);
  if (sum != fnv1a(bytes)) return Status::InvalidArgument("checkpoint: checksum mismatch (corrupted or truncated)");
  return bytes;
}

}  // namespace

Status Protocol::check_checkpoint(std::string_view all, std::string_view scene_hash) {
  auto bytes = checked_body(all);
  if (!bytes.ok()) return bytes.status();
  Reader r(*bytes);
  std::string sys_bytes;
  std::uint32_t version = 0;
  if (Status st = read_envelope(r, sys_bytes, version); !st.ok()) return st;
  return System::check_saved_header(sys_bytes, scene_hash);
}

Result<Protocol> Protocol::resume(const Scene& scene, std::string_view all) {
  auto body = checked_body(all);
  if (!body.ok()) return body.status();
  const std::string_view bytes = *body;
  Reader r(bytes);
  std::string sys_bytes;
  std::uint32_t version = 0;
  if (Status st = read_envelope(r, sys_bytes, version); !st.ok()) return st;
  // Compose the pipeline from the scene (the deposition is deterministic and
  // cheap next to a job), then overwrite its state with the checkpoint's.
  auto built = Protocol::create(scene);
  if (!built.ok()) return built.status();
  Protocol p = std::move(built).value();
  if (Status st = p.sys_.restore(sys_bytes); !st.ok()) return st;
  checkpointed_fields(p, version, [&r](auto& x) { r.get(x); });
  if (!r.ok() || !r.at_end()) return Status::InvalidArgument("checkpoint: truncated or trailing bytes");
  if (p.phase_ != Phase::kLoad && p.phase_ != Phase::kUnload) return Status::InvalidArgument("checkpoint: bad phase");
  return p;
}

}  // namespace granlab
