// A System's checkpoint: what is saved, restored and hashed. One field list
// (checkpointed_fields) drives save and restore, so the two cannot drift
// apart. Version 3 appends FIRE's state; version 2 bytes (written before
// FIRE existed) still restore, with FIRE idle.
#include <cstring>

#include "dem/clump_contacts.h"
#include "dem/pair_list.h"
#include "dem/serial.h"
#include "dem/system.h"

namespace granlab {
namespace {
constexpr std::uint32_t kStateMagic = 0x474c5354;  // "GLST"
constexpr std::uint32_t kStateVersion = 3;
constexpr std::uint32_t kOldestStateVersion = 2;

// Every checkpointed field of a state, in the order of the bytes, then the
// step sizes (System members, passed in). Vectors, scalars and the four
// range ends (stored as 64-bit) are told apart by the visitor's overloads.
// The pair list is visited as `pair_rows`, a list of Pair structs (the bytes
// of every version), which the caller fills from or into s.pairs.
template <class V>
void checkpointed_fields(StateCore& s, std::vector<Pair>& pair_rows, double& dt, double& t_c, double& dt_overlap,
                         V&& v) {
  ParticleArrays& p = s.p;
  for (auto* x : {&p.x, &p.y, &p.vx, &p.vy, &p.fx, &p.fy, &p.r, &p.omega, &p.torque, &p.inv_mass, &p.inv_inertia,
                  &p.lx, &p.ly})
    v(*x);
  v(p.id);
  BodyArrays& b = s.b;
  for (auto* x : {&b.x, &b.y, &b.theta, &b.vx, &b.vy, &b.omega, &b.fx, &b.fy, &b.torque, &b.inv_mass,
                  &b.inv_inertia})
    v(*x);
  v(b.id);
  for (std::size_t* n : {&s.n_sample, &s.n_bottom, &s.nb_sample, &s.nb_bottom}) v(*n);
  v(pair_rows);
  v(s.history);
  v(s.eta);
  v(s.piston_y);
  v(s.piston_v);
  v(s.time);
  v(s.steps);
  v(s.disp_since_build);
  v(s.x_ref);
  v(s.y_ref);
  v(s.theta_ref);
  v(s.piston_ref);
  v(s.rebuilds);
  v(dt);
  v(t_c);
  v(dt_overlap);
}

template <class V>
void fire_fields(FireState& f, V&& v) {
  v(f.dt);
  v(f.dt_max);
  v(f.alpha);
  v(f.n_pos);
  v(f.steps);
}

static_assert(sizeof(std::size_t) == sizeof(std::uint64_t), "range ends are stored as 64-bit");

}  // namespace

std::string System::save() const {
  Writer w(kStateMagic, kStateVersion);
  w.put_str(scene_.hash());
  // The visitor takes non-const references; saving modifies nothing.
  StateCore& s = const_cast<State&>(s_);
  double dt = dt_, tc = t_c_, dto = dt_overlap_;
  std::vector<Pair> pair_rows = s_.pairs.rows();
  checkpointed_fields(s, pair_rows, dt, tc, dto, [&w](auto& x) { w.put(x); });
  fire_fields(s.fire, [&w](auto& x) { w.put(x); });
  return w.take();
}

namespace {

Status read_saved_header(Reader& r, std::string_view scene_hash, std::uint32_t& version) {
  std::uint32_t magic = 0;
  std::string hash;
  if (!r.get(magic) || magic != kStateMagic) return Status::InvalidArgument("checkpoint: not a granlab state");
  if (!r.get(version) || version < kOldestStateVersion || version > kStateVersion)
    return Status::InvalidArgument("checkpoint: unsupported state version " + std::to_string(version));
  if (!r.get_str(hash) || hash != scene_hash)
    return Status::InvalidArgument("checkpoint: it belongs to a different scene (hash " + hash.substr(0, 12) + ")");
  return Status::Ok();
}

}  // namespace

Status System::check_saved_header(std::string_view bytes, std::string_view scene_hash) {
  Reader r(bytes);
  std::uint32_t version = 0;
  return read_saved_header(r, scene_hash, version);
}

Status System::restore(std::string_view bytes) {
  Reader r(bytes);
  std::uint32_t version = 0;
  if (Status st = read_saved_header(r, scene_.hash(), version); !st.ok()) return st;
  StateCore s;
  double dt = 0, tc = 0, dto = 0;
  std::vector<Pair> pair_rows;
  checkpointed_fields(s, pair_rows, dt, tc, dto, [&r](auto& x) { r.get(x); });
  s.pairs.assign(pair_rows);
  if (version >= 3) fire_fields(s.fire, [&r](auto& x) { r.get(x); });
  if (!r.ok()) return Status::InvalidArgument("checkpoint: truncated state");
  const std::size_t n = s.p.x.size();
  bool consistent = s.p.y.size() == n && s.p.r.size() == n && s.p.id.size() == n && s.n_sample <= s.n_bottom &&
                    s.n_bottom <= n && s.pairs.size() == (feat_.tangential ? s.history.size() : s.pairs.size());
  for (std::int64_t id : s.p.id) consistent = consistent && id >= 0 && id < 4 * static_cast<std::int64_t>(n) + 4;
  for (const Pair& pr : s.pairs)
    consistent = consistent && pr.i >= 0 && pr.j >= 0 && static_cast<std::size_t>(pr.i) < n &&
                 static_cast<std::size_t>(pr.j) < n;
  if (!consistent) return Status::InvalidArgument("checkpoint: inconsistent state arrays");
  static_cast<StateCore&>(s_) = std::move(s);
  refresh_caches();
  size_dt(dto);
  dt_ = dt;
  ictx_.dt = dt_;
  t_c_ = tc;
  return Status::Ok();
}

std::uint64_t System::state_hash() const {
  std::uint64_t h = 1469598103934665603ULL;
  auto mix = [&h](const void* data, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < n; ++k) h = (h ^ c[k]) * 1099511628211ULL;
  };
  auto vec = [&mix](const std::vector<double>& v) { mix(v.data(), v.size() * sizeof(double)); };
  const ParticleArrays& p = s_.p;
  vec(p.x);
  vec(p.y);
  vec(p.vx);
  vec(p.vy);
  vec(p.omega);
  vec(s_.history);
  mix(&s_.time, sizeof s_.time);
  mix(&s_.steps, sizeof s_.steps);
  return h;
}

}  // namespace granlab
