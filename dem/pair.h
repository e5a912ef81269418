// The neighbour list, shared by the list builder, the force kernels and the
// measurements.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <iterator>
#include <vector>

namespace granlab {

// One neighbour pair (i < j), valid between list rebuilds. `shift` is the
// periodic image offset added to x_j - x_i, fixed at build time because
// positions are only wrapped at rebuilds.
struct Pair {
  std::int32_t i, j;
  double shift;
  double sumr;       // R_i + R_j
  double sqrt_reff;  // sqrt(R_i R_j / (R_i + R_j))
};

// The list as columns, its one representation: the force loops read each
// column contiguously (the vector pass loads them without gathers); every
// other reader sees a pair at a time, by value.
class PairList {
 public:
  PairList() = default;
  PairList(std::initializer_list<Pair> pairs) {
    for (const Pair& p : pairs) push_back(p);
  }

  std::size_t size() const { return i_.size(); }
  bool empty() const { return i_.empty(); }
  Pair operator[](std::size_t k) const { return {i_[k], j_[k], shift_[k], sumr_[k], sqrt_reff_[k]}; }
  void clear() {
    for (auto* v : {&i_, &j_}) v->clear();
    for (auto* v : {&shift_, &sumr_, &sqrt_reff_}) v->clear();
  }
  void push_back(const Pair& p) {
    i_.push_back(p.i);
    j_.push_back(p.j);
    shift_.push_back(p.shift);
    sumr_.push_back(p.sumr);
    sqrt_reff_.push_back(p.sqrt_reff);
  }
  // The periodic image of pair k (tests that place an image by hand).
  void set_shift(std::size_t k, double shift) { shift_[k] = shift; }

  const std::int32_t* i_data() const { return i_.data(); }
  const std::int32_t* j_data() const { return j_.data(); }
  const double* shift_data() const { return shift_.data(); }
  const double* sumr_data() const { return sumr_.data(); }
  const double* sqrt_reff_data() const { return sqrt_reff_.data(); }

  // The pairs as rows: the checkpoint's byte layout.
  std::vector<Pair> rows() const {
    std::vector<Pair> r;
    r.reserve(size());
    for (std::size_t k = 0; k < size(); ++k) r.push_back((*this)[k]);
    return r;
  }
  void assign(const std::vector<Pair>& rows) {
    clear();
    for (const Pair& p : rows) push_back(p);
  }

  class const_iterator {
   public:
    using iterator_category = std::forward_iterator_tag;
    using value_type = Pair;
    using difference_type = std::ptrdiff_t;
    using pointer = void;
    using reference = Pair;
    const_iterator(const PairList* l, std::size_t k) : l_(l), k_(k) {}
    Pair operator*() const { return (*l_)[k_]; }
    const_iterator& operator++() {
      ++k_;
      return *this;
    }
    bool operator==(const const_iterator& o) const { return k_ == o.k_; }

   private:
    const PairList* l_;
    std::size_t k_;
  };
  const_iterator begin() const { return {this, 0}; }
  const_iterator end() const { return {this, size()}; }

 private:
  std::vector<std::int32_t> i_, j_;
  std::vector<double> shift_, sumr_, sqrt_reff_;
};

// The separation d = r_j - r_i of a listed pair (j's image) and its overlap
// R_i + R_j - |d|, from any arrays with x, y (particles of the list).
struct PairSeparation {
  double dx, dy;
  double d2() const { return dx * dx + dy * dy; }
  double overlap(double sumr) const { return sumr - std::sqrt(d2()); }
};
template <class Particles>
PairSeparation separation(const Particles& p, const Pair& pr) {
  return {p.x[pr.j] - p.x[pr.i] + pr.shift, p.y[pr.j] - p.y[pr.i]};
}

}  // namespace granlab
