// Sequential ballistic deposition (docs/physics.md, Packing and pistons;
// contract in deposition.h).
//
// Algorithm. Disks are placed one at a time and never move afterwards. A new
// disk of radius r, dropped at x0 from above the pile, is driven by a small
// state machine over C, the set of things it currently touches (disks or the
// floor):
//   fall  - straight down to the highest contact: a disk k is met at
//           y_k + sqrt(R^2 - dx^2) (R = r + r_k, dx the periodic offset), the
//           floor at y = r.
//   roll  - keep touching one disk c (centre distance S = r + r_c) and rotate
//           about c's centre on the side where the disk already is (downhill),
//           until the arc meets another disk or the floor, or the disk is
//           level with c's centre; from there it falls again.
//   rest  - C holds the floor, or two disks a, b whose contact normals carry
//           gravity with compressive forces only: up = α n_a + β n_b with
//           α, β > 0 (with a round-off margin, see kFlat). That is the usual
//           "x strictly between the supports" plus the exclusion of
//           overhangs, which a roll never stops in anyway.
// When not at rest the disk takes the move a frictionless disk would: roll on a
// member c of C that lies below its centre, in c's downhill direction, unless
// that motion immediately pushes into another member of C; if no such roll
// exists and nothing in C is below the centre, fall. A disk exactly on top of
// its only contact (dx == 0, routine for δ = 0) draws its direction from the
// rng, so ties are random but reproducible.
//
// Invariants.
// - Every event position is built from an exact tangency formula (circle-
//   circle intersection, y = r for the floor), so the new contact sits at
//   distance R to round-off, and motion stops at the first entry point of any
//   obstacle, so nothing is ever penetrated beyond round-off.
// - Stored x lie in [0, W). While settling, the disk's x is not wrapped;
//   obstacles are used through explicit periodic images (shifts -W, 0, +W) and
//   a Contact keeps the image it touched, so normals stay consistent. W >= 4
//   Rmax (checked) makes three images enough for every search range here.
// - Results depend only on geometry and the rng, never on the search grid:
//   exact ties are broken by (floor first, lower index, lower image x), not by
//   visiting order, and the grid is rebuilt only for speed. Hence
//   bitwise-identical output for a given rng state.
// - Each disk gets at most kMaxMoves state changes; C only grows at zero
//   progress, and a zero-progress move into a member of C is refused, so the
//   machine cannot cycle in place.
#include "dem/deposition.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace granlab {
namespace {

constexpr std::int32_t kFloor = -1;
constexpr std::int32_t kNone = -2;
constexpr int kMaxMoves = 10000;
constexpr double kTwoPi = 6.283185307179586;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Tolerances, all relative to a centre distance. An entry point computed a
// hair behind or ahead of the disk means it touches that obstacle already, up
// to round-off: that is progress 0 (a contact to record, or a blocked move),
// neither almost a full turn ahead nor a real, tiny move that would re-enter
// the same state forever.
constexpr double kZeroProgress = 1e-11;  // rad
// Position round-off (ulps of coordinates up to ~10^3 R, accumulated over a
// few hundred layers; say 1e-12 R) turns an exact tangency into a crossing
// whose half-chord is sqrt(2 S 1e-12) ~ 1e-6 S, so decisions about grazing
// and horizontal contacts need margins well above that. 1e-5 misjudges a real
// configuration only if it is within ~1e-10 of degenerate, and costs at
// most ~1e-5^2 / 2 = 5e-11 R of overlap.
// An arc whose half-chord through an obstacle is below kGraze S only grazes
// it: ignored (else its entry and exit are numerically the same point).
constexpr double kGraze = 1e-5;
// A contact whose normal is within kFlat of horizontal supports nothing, and
// a pair of supports holds only with det(n_a, n_b) beyond kFlat: the exact
// fit of a disk between two disks level with it (routine for delta = 0)
// must drop it into the gap, not balance it on a round-off ridge.
constexpr double kFlat = 1e-5;
// A fall may move the disk up by this much (times R) to sit exactly on a
// disk it is already touching from above, rather than skip that disk.
constexpr double kFallSlack = 1e-11;

struct Contact {
  std::int32_t idx = kNone;  // disk index, or kFloor
  double cx = 0, cy = 0;     // that disk's centre in the settling disk's frame
  double R = 0;              // centre distance at contact, r + r_idx
};

// Uniform grid of cells at least 2 Rmax (at configure time) wide and high, so
// every search below touches a few cells; rows are appended as the pile grows.
// Column index is periodic.
class Grid {
 public:
  void configure(double width, double rmax) {
    ncols_ = std::max(1, static_cast<int>(std::floor(width / (2.0 * rmax))));
    cw_ = width / ncols_;
    ch_ = 2.0 * rmax;
    cells_.clear();
  }
  int nrows() const { return static_cast<int>(cells_.size()) / ncols_; }
  int row(double y) const { return static_cast<int>(std::floor(std::max(0.0, y) / ch_)); }
  double row_bottom(int row) const { return row * ch_; }
  void insert(std::int32_t i, double x, double y) {
    const int r = row(y);
    if (r >= nrows()) cells_.resize(static_cast<std::size_t>(r + 1) * ncols_);
    cells_[static_cast<std::size_t>(r) * ncols_ + col(x)].push_back(i);
  }
  // The distinct columns covering [xlo, xhi] (periodic).
  void columns(double xlo, double xhi, std::vector<int>& out) const {
    out.clear();
    const long c0 = static_cast<long>(std::floor(xlo / cw_));
    const long c1 = static_cast<long>(std::floor(xhi / cw_));
    if (c1 - c0 + 1 >= ncols_) {
      for (int c = 0; c < ncols_; ++c) out.push_back(c);
      return;
    }
    for (long c = c0; c <= c1; ++c) out.push_back(wrap(c));
  }
  const std::vector<std::int32_t>& cell(int row, int col) const {
    return cells_[static_cast<std::size_t>(row) * ncols_ + col];
  }

 private:
  int wrap(long c) const {
    long m = c % ncols_;
    if (m < 0) m += ncols_;
    return static_cast<int>(m);
  }
  int col(double x) const { return wrap(static_cast<long>(std::floor(x / cw_))); }

  double cw_ = 0, ch_ = 0;
  int ncols_ = 1;
  std::vector<std::vector<std::int32_t>> cells_;
};

template <class... A>
std::string msg(const A&... a) {
  std::ostringstream os;
  os.precision(17);
  (os << ... << a);
  return os.str();
}

// Strict total order for exact ties, independent of the search order.
bool tie_before(std::int32_t ia, double xa, std::int32_t ib, double xb) {
  if (ia != ib) return ia < ib;  // kFloor (-1) sorts before every disk
  return xa < xb;
}

// Compressive support of gravity by two contacts with unit normals a, b (from
// the support towards the disk): up = α a + β b with α, β > 0.
bool holds(double ax, double ay, double bx, double by) {
  if (!(ax * bx < 0.0)) return false;
  const double det = ax * by - ay * bx;
  return ax > 0.0 ? det > kFlat : det < -kFlat;
}

class Depositor {
 public:
  Depositor(const DepositionInput& in, Rng& rng) : in_(in), rng_(rng), W_(in.width) {}

  Result<Deposit> run() {
    double grid_rmax = 0.0;
    for (std::int64_t id = 0;; ++id) {
      const double r = in_.next_radius(rng_);
      if (!(r > 0.0) || !std::isfinite(r)) {
        return Status::InvalidArgument(msg("next_radius returned ", r, " for disk ", id,
                                           "; radii must be finite and > 0"));
      }
      if (4.0 * r > W_) {
        return Status::InvalidArgument(msg("width = ", W_, " is narrower than 4 Rmax = ", 4.0 * r,
                                           " (disk ", id, "): the periodic minimum image would be ambiguous"));
      }
      const double x0 = rng_.uniform(0.0, W_);
      if (r > grid_rmax) {
        // Only the cell size depends on this; the result does not.
        grid_rmax = r;
        grid_.configure(W_, grid_rmax);
        for (std::size_t i = 0; i < out_.x.size(); ++i)
          grid_.insert(static_cast<std::int32_t>(i), out_.x[i], out_.y[i]);
      }
      r_ = r;
      if (Status s = settle(id, x0); !s.ok()) return s;
      if (py_ + r > in_.height) break;
      if (static_cast<std::int64_t>(out_.x.size()) >= in_.max_grains) {
        return Status::InvalidArgument(msg("max_grains = ", in_.max_grains,
                                           " is too small: the pile has not reached height = ", in_.height,
                                           " after ", in_.max_grains, " disks"));
      }
      double x = px_ - W_ * std::floor(px_ / W_);
      if (x >= W_) x -= W_;
      if (x < 0.0) x += W_;
      if (x >= W_) x = 0.0;  // x just below 0 rounded up to W by the shift
      const auto i = static_cast<std::int32_t>(out_.x.size());
      out_.x.push_back(x);
      out_.y.push_back(py_);
      out_.r.push_back(r);
      out_.support_a.push_back(sup_a_);
      out_.support_b.push_back(sup_b_);
      rmax_ = std::max(rmax_, r);
      grid_.insert(i, x, py_);
    }
    return std::move(out_);
  }

 private:
  // Unit normal from contact c towards the settling disk.
  void normal(const Contact& c, double& nx, double& ny) const {
    if (c.idx == kFloor) {
      nx = 0.0;
      ny = 1.0;
      return;
    }
    nx = (px_ - c.cx) / c.R;
    ny = (py_ - c.cy) / c.R;
  }

  bool in_contacts(const Contact& c) const {
    for (const Contact& m : C_)
      if (m.idx == c.idx && (c.idx == kFloor || std::abs(m.cx - c.cx) < 0.5 * W_)) return true;
    return false;
  }

  // Calls f(k, xk) for every disk k near the window, once per periodic image
  // xk of its centre within `reach` of `xref` in x.
  template <class F>
  void for_images(int row_hi, int row_lo, double xref, double reach, F&& f) {
    grid_.columns(xref - reach, xref + reach, cols_);
    for (int row = row_hi; row >= row_lo; --row)
      for (int col : cols_)
        for (std::int32_t k : grid_.cell(row, col)) {
          double dx = out_.x[k] - xref;
          dx -= W_ * std::round(dx / W_);
          for (int m = -1; m <= 1; ++m) {
            const double d = dx + m * W_;
            if (std::abs(d) < reach) f(k, xref + d);
          }
        }
  }

  // Vertical fall from (px_, py_) to the first contact; disks in `skip` (ones
  // the disk is leaving sideways or from below) are not candidates.
  void fall(const std::vector<Contact>& skip) {
    const double y0 = py_;
    const double reach = r_ + rmax_;
    double best_y = r_;
    Contact best{kFloor, 0.0, 0.0, 0.0};
    const int nrows = grid_.nrows();
    if (nrows > 0) {
      int row = std::isfinite(y0) ? std::min(nrows - 1, grid_.row(y0) + 1) : nrows - 1;
      grid_.columns(px_ - reach, px_ + reach, cols_);
      for (; row >= 0; --row) {
        for (int col : cols_)
          for (std::int32_t k : grid_.cell(row, col)) {
            double dx = out_.x[k] - px_;
            dx -= W_ * std::round(dx / W_);
            const double R = r_ + out_.r[k];
            for (int m = -1; m <= 1; ++m) {
              const double d = dx + m * W_;
              if (!(std::abs(d) < R)) continue;
              const double s = std::sqrt((R - d) * (R + d));
              if (s <= kFlat * R) continue;
              const double yc = out_.y[k] + s;
              if (yc > y0 + kFallSlack * R) continue;
              const double xk = px_ + d;
              bool skipped = false;
              for (const Contact& c : skip) skipped |= (c.idx == k && std::abs(c.cx - xk) < 0.5 * W_);
              if (skipped) continue;
              if (yc > best_y || (yc == best_y && tie_before(k, xk, best.idx, best.cx))) {
                best_y = yc;
                best = Contact{k, xk, out_.y[k], R};
              }
            }
          }
        // Disks in lower rows are met below row_bottom + reach.
        if (best_y >= grid_.row_bottom(row) + reach) break;
      }
    }
    py_ = best_y;
    C_.assign(1, best);
  }

  struct Event {
    double p = 0;  // angular progress at which it happens
    Contact hit;   // idx kNone: nothing met, the disk ends level with the pivot
    double x = 0, y = 0;
  };

  // Roll about pivot c in direction dir (+1: towards +x). Works in a frame
  // mirrored by dir so the roll always decreases θ = atan2(v, u) to 0.
  Event sweep(const Contact& c, int dir) {
    const double S = c.R;
    const double th0 = std::atan2(py_ - c.cy, dir * (px_ - c.cx));
    Event best;
    best.p = th0;
    best.hit.idx = kNone;
    best.x = c.cx + dir * S;
    best.y = c.cy;
    auto better = [&](double p, std::int32_t idx, double xk) {
      if (p != best.p) return p < best.p;
      return best.hit.idx == kNone || tie_before(idx, xk, best.hit.idx, best.hit.cx);
    };

    // Floor: the arc reaches y = r at sin θ = (r - y_c) / S.
    const double vf = r_ - c.cy;
    if (vf >= 0.0 && vf <= S) {
      double p = th0 - std::asin(vf / S);
      if (p < kZeroProgress) p = 0.0;
      if (better(p, kFloor, 0.0)) {
        best.p = p;
        best.hit = Contact{kFloor, 0.0, 0.0, 0.0};
        best.x = c.cx + dir * std::sqrt((S - vf) * (S + vf));
        best.y = r_;
      }
    }

    const double reach = S + r_ + rmax_;
    const int nrows = grid_.nrows();
    if (nrows == 0) return best;
    const int row_hi = std::min(nrows - 1, grid_.row(c.cy + reach));
    const int row_lo = std::min(nrows - 1, grid_.row(c.cy - reach));
    for_images(row_hi, row_lo, c.cx, reach, [&](std::int32_t k, double xk) {
      if (k == c.idx && std::abs(xk - c.cx) < 0.5 * W_) return;  // the pivot itself
      const double R = r_ + out_.r[k];
      const double eu = dir * (xk - c.cx), ev = out_.y[k] - c.cy;
      const double D = std::hypot(eu, ev);
      // Circle of radius S about the pivot against the disk of radius R
      // about k: they cross iff all three gaps are positive (g1 <= 0 would
      // mean the disk is already inside k, which the invariants exclude).
      const double g1 = D + S - R, g2 = D + R - S, g3 = S + R - D;
      if (g1 <= 0.0 || g2 <= 0.0 || g3 <= 0.0) return;
      const double a = ((S - R) * (S + R) + D * D) / (2.0 * D);
      const double h = std::sqrt(g1 * g2 * g3 * (S + D + R)) / (2.0 * D);
      if (h <= kGraze * S) return;
      // Inside k for θ in (β - γ, β + γ); coming from above, enter at β + γ.
      double p = th0 - std::atan2(ev, eu) - std::atan2(h, a);
      p -= kTwoPi * std::floor(p / kTwoPi);
      if (p < kZeroProgress || p > kTwoPi - kZeroProgress) p = 0.0;
      if (!better(p, k, xk)) return;
      best.p = p;
      best.hit = Contact{k, xk, out_.y[k], R};
      best.x = c.cx + dir * (a * eu - h * ev) / D;
      best.y = c.cy + (a * ev + h * eu) / D;
    });
    return best;
  }

  // Tries the rolls allowed from C (see the file comment); performs the first
  // and returns true, or returns false if none is possible.
  bool roll() {
    const std::vector<Contact> contacts = C_;
    for (const Contact& c : contacts) {
      if (c.idx == kFloor) continue;
      double nx, ny;
      normal(c, nx, ny);
      if (ny <= kFlat) continue;  // at or below the pivot's level: no support
      int dirs[2] = {nx > 0.0 ? 1 : -1, 0};
      int ndirs = 1;
      if (nx == 0.0) {
        if (contacts.size() == 1) {
          dirs[0] = (rng_.next_u64() >> 63) ? 1 : -1;  // exactly on top: a fair coin
        } else {
          dirs[0] = 1;  // the other contacts decide; at most one way is free
          dirs[1] = -1;
          ndirs = 2;
        }
      }
      for (int t = 0; t < ndirs; ++t) {
        const int dir = dirs[t];
        const Event e = sweep(c, dir);
        if (e.hit.idx == kNone) {
          px_ = e.x;
          py_ = e.y;
          fall({c});
          return true;
        }
        if (e.p == 0.0) {
          if (in_contacts(e.hit)) continue;  // pushes into what it touches: blocked
          // A touch it had not recorded. Snap to the exact tangency point
          // (a move below kZeroProgress S) so pivot and new contact are both
          // exact, should they become the supports.
          px_ = e.x;
          py_ = e.y;
          C_.push_back(e.hit);
          return true;
        }
        px_ = e.x;
        py_ = e.y;
        C_.assign({c, e.hit});
        return true;
      }
    }
    return false;
  }

  // Settles one disk of radius r_ dropped at x0; leaves its centre in
  // (px_, py_) (x unwrapped) and its supports in sup_a_, sup_b_.
  Status settle(std::int64_t id, double x0) {
    px_ = x0;
    py_ = kInf;
    fall({});
    for (int moves = 1;; ++moves) {
      if (moves > kMaxMoves) {
        return Status::Internal(msg("deposition: disk ", id, " (radius ", r_, ", dropped at x = ", x0,
                                    ") did not come to rest within ", kMaxMoves, " moves"));
      }
      if (at_rest()) return Status::Ok();
      if (roll()) continue;
      bool below = false;
      for (const Contact& c : C_) {
        double nx, ny;
        normal(c, nx, ny);
        below |= ny > kFlat;
      }
      if (!below) {
        fall(C_);
        continue;
      }
      // Only a marginal configuration (a support pair within round-off of
      // the stability limit) gets here; accept it if it is a pair at all.
      if (pair_with_x_between()) return Status::Ok();
      return Status::Internal(msg("deposition: disk ", id, " (radius ", r_, ", dropped at x = ", x0,
                                  ") has a support below but can neither roll nor rest"));
    }
  }

  bool at_rest() {
    for (const Contact& c : C_) {
      if (c.idx != kFloor) continue;
      sup_a_ = kFloor;
      sup_b_ = kNone;
      for (const Contact& d : C_)
        if (d.idx != kFloor) {
          sup_a_ = d.idx;
          sup_b_ = kFloor;
          break;
        }
      return true;
    }
    for (std::size_t i = 0; i < C_.size(); ++i)
      for (std::size_t j = i + 1; j < C_.size(); ++j) {
        double ax, ay, bx, by;
        normal(C_[i], ax, ay);
        normal(C_[j], bx, by);
        if (holds(ax, ay, bx, by)) {
          set_pair(C_[i].idx, C_[j].idx);
          return true;
        }
      }
    return false;
  }

  bool pair_with_x_between() {
    for (std::size_t i = 0; i < C_.size(); ++i)
      for (std::size_t j = i + 1; j < C_.size(); ++j) {
        double ax, ay, bx, by;
        normal(C_[i], ax, ay);
        normal(C_[j], bx, by);
        if (ax * bx < 0.0) {
          set_pair(C_[i].idx, C_[j].idx);
          return true;
        }
      }
    return false;
  }

  void set_pair(std::int32_t a, std::int32_t b) {
    sup_a_ = std::min(a, b);
    sup_b_ = std::max(a, b);
  }

  const DepositionInput& in_;
  Rng& rng_;
  const double W_;
  Deposit out_;
  Grid grid_;
  double rmax_ = 0.0;  // largest radius deposited so far
  std::vector<int> cols_;
  // The disk being settled.
  double r_ = 0, px_ = 0, py_ = 0;
  std::vector<Contact> C_;
  std::int32_t sup_a_ = kNone, sup_b_ = kNone;
};

}  // namespace

Result<Deposit> deposit(const DepositionInput& in, Rng& rng) {
  if (!(in.width > 0.0) || !std::isfinite(in.width)) {
    return Status::InvalidArgument(msg("width must be finite and > 0, got ", in.width));
  }
  if (!(in.height > 0.0) || !std::isfinite(in.height)) {
    return Status::InvalidArgument(msg("height must be finite and > 0, got ", in.height));
  }
  if (in.max_grains < 0) {
    return Status::InvalidArgument(msg("max_grains must be >= 0, got ", in.max_grains));
  }
  if (!in.next_radius) return Status::InvalidArgument("next_radius is empty: no radius distribution given");
  return Depositor(in, rng).run();
}

}  // namespace granlab
