// Tests of sequential ballistic deposition (docs/physics.md, Packing and
// pistons, Numerically hard cases): geometric validity of every packing (no
// overlap, every disk resting on touching, stable supports), bulk
// coordination and packing fraction in physical ranges, determinism, the
// exactly-tied monodisperse cases, and input errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include "dem/deposition.h"
#include "dem/math_constants.h"
#include "dem/rng.h"

namespace granlab {
namespace {

constexpr double kTol = 1e-9;  // relative: overlap and tangency

// docs/physics.md, Grains: Gaussian radii, mean r_av, sigma = delta r_av,
// truncated to [r_av - sigma, r_av + sigma] by rejection.
std::function<double(Rng&)> truncated_gaussian(double r_av, double delta) {
  return [r_av, delta](Rng& rng) {
    if (delta == 0.0) return r_av;
    for (;;) {
      const double z = rng.normal();
      if (std::abs(z) <= 1.0) return r_av * (1.0 + delta * z);
    }
  };
}

double periodic_dx(double dx, double w) { return dx - w * std::round(dx / w); }

struct Measured {
  double z = 0;    // mean contacts per disk with centre in the window
  double phi = 0;  // area fraction of the window
  std::size_t n_window = 0;
  std::size_t floor_contacts_in_window = 0;
};

// Area of a disk of radius r below the line at signed offset d from its
// centre.
double area_below(double r, double d) {
  if (d <= -r) return 0.0;
  if (d >= r) return kPi * r * r;
  return r * r * std::acos(-d / r) + d * std::sqrt(r * r - d * d);
}

// The first ten failures of a check, reported; the rest counted only.
struct Failures {
  int reported = 0;
  void operator()(const std::string& m) {
    if (++reported <= 10) ADD_FAILURE() << m;
  }
};

bool on_floor(const Deposit& d, std::size_t i) { return std::abs(d.y[i] - d.r[i]) < kTol * d.r[i]; }

bool touching(const Deposit& d, double w, std::size_t i, std::int32_t j) {
  const double dx = periodic_dx(d.x[i] - d.x[j], w), dy = d.y[i] - d.y[j];
  return std::abs(std::hypot(dx, dy) - (d.r[i] + d.r[j])) < kTol * (d.r[i] + d.r[j]);
}

// Finite disks inside the box, none through the floor; the largest radius.
double check_disks(const Deposit& d, double w, double h, Failures& fail) {
  double rmax = 0.0;
  for (std::size_t i = 0; i < d.x.size(); ++i) {
    if (!std::isfinite(d.x[i]) || !std::isfinite(d.y[i]) || !(d.r[i] > 0.0))
      fail("disk " + std::to_string(i) + " has a non-finite position or bad radius");
    if (!(d.x[i] >= 0.0 && d.x[i] < w)) fail("disk " + std::to_string(i) + " x outside [0, width)");
    if (d.y[i] - d.r[i] < -kTol * d.r[i]) fail("disk " + std::to_string(i) + " overlaps the floor");
    if (d.y[i] + d.r[i] > h) fail("disk " + std::to_string(i) + " is above height");
    rmax = std::max(rmax, d.r[i]);
  }
  return rmax;
}

// No two disks overlap; the contacts of each (pairs within 2 Rmax in y, by a
// sweep over y-sorted disks).
std::vector<int> pair_contacts(const Deposit& d, double w, double rmax, Failures& fail) {
  const std::size_t n = d.x.size();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return d.y[a] < d.y[b]; });
  std::vector<int> contacts(n, 0);
  for (std::size_t a = 0; a < n; ++a) {
    const std::size_t i = order[a];
    for (std::size_t b = a + 1; b < n && d.y[order[b]] - d.y[i] < 2.0 * rmax; ++b) {
      const std::size_t j = order[b];
      const double dx = periodic_dx(d.x[j] - d.x[i], w), dy = d.y[j] - d.y[i];
      const double sum = d.r[i] + d.r[j];
      const double dist = std::hypot(dx, dy);
      if (dist < sum * (1.0 - kTol))
        fail("disks " + std::to_string(i) + " and " + std::to_string(j) + " overlap by " +
             std::to_string((sum - dist) / sum) + " (r_i + r_j)");
      if (std::abs(dist - sum) < kTol * sum) {
        ++contacts[i];
        ++contacts[j];
      }
    }
  }
  return contacts;
}

// Every disk rests on supports that exist, touch it and hold it.
void check_supports(const Deposit& d, double w, Failures& fail) {
  for (std::size_t i = 0; i < d.x.size(); ++i) {
    const std::int32_t a = d.support_a[i], b = d.support_b[i];
    const std::string who = "disk " + std::to_string(i) + " (supports " + std::to_string(a) + ", " +
                            std::to_string(b) + ")";
    const auto ii = static_cast<std::int32_t>(i);
    if (a == -1 && b == -2) {
      if (!on_floor(d, i)) fail(who + ": floor support but not on the floor");
    } else if (a >= 0 && a < ii && b == -1) {
      if (!on_floor(d, i) || !touching(d, w, i, a)) fail(who + ": disk+floor support not touching both");
    } else if (a >= 0 && b >= 0 && a < ii && b < ii && a != b) {
      if (!touching(d, w, i, a) || !touching(d, w, i, b)) fail(who + ": a support does not touch it");
      const double dxa = periodic_dx(d.x[i] - d.x[a], w), dxb = periodic_dx(d.x[i] - d.x[b], w);
      if (!(dxa * dxb < 0.0)) fail(who + ": x is not strictly between its supports");
      if (!(d.y[a] < d.y[i] || d.y[b] < d.y[i])) fail(who + ": both supports above it");
    } else {
      fail(who + ": supports are not a valid resting combination of earlier disks / floor");
    }
  }
}

// Checks the packing (tolerances relative to the radii involved) and measures
// the window [ylo, yhi]: z counts contacts of disks whose centre is in it,
// with any disk or the floor; phi is the exact area of disk slices in it.
Measured check_packing(const Deposit& d, double w, double h, double ylo, double yhi) {
  const std::size_t n = d.x.size();
  EXPECT_EQ(d.y.size(), n);
  EXPECT_EQ(d.r.size(), n);
  EXPECT_EQ(d.support_a.size(), n);
  EXPECT_EQ(d.support_b.size(), n);
  Failures fail;
  const double rmax = check_disks(d, w, h, fail);
  const std::vector<int> contacts = pair_contacts(d, w, rmax, fail);
  check_supports(d, w, fail);

  Measured m;
  double area = 0.0;
  long total = 0;
  for (std::size_t i = 0; i < n; ++i) {
    area += area_below(d.r[i], yhi - d.y[i]) - area_below(d.r[i], ylo - d.y[i]);
    if (d.y[i] >= ylo && d.y[i] < yhi) {
      ++m.n_window;
      total += contacts[i];
      if (on_floor(d, i)) ++m.floor_contacts_in_window;
      total += on_floor(d, i) ? 1 : 0;  // floor contacts count (none occur above 10 Rmax)
    }
  }
  m.z = m.n_window ? static_cast<double>(total) / m.n_window : 0.0;
  m.phi = area / (w * (yhi - ylo));
  return m;
}

DepositionInput box(double r_av, double delta, double w_rmax, double h_rmax) {
  const double rmax = r_av * (1.0 + delta);
  DepositionInput in;
  in.width = w_rmax * rmax;
  in.height = h_rmax * rmax;
  in.next_radius = truncated_gaussian(r_av, delta);
  return in;
}

// --- physics of the random packings -------------------------------------

// Bounds, from physics rather than from the output:
// - z: in sequential deposition every disk rests on exactly two supports and
//   each contact is shared by two disks, so the bulk mean is 2 x 2 = 4. For
//   continuous radii (delta > 0) further exact contacts have probability
//   zero; the window boundaries can unbalance the count by about one layer
//   of contacts (~25 of ~2000), so 4 +- 0.2. For delta = 0 exact side and
//   60° contacts are common (crystallites), which can only add contacts, up
//   to 6 for a triangular crystal: [3.8, 6].
// - phi: ballistic deposition with rolling gives about 0.8 in 2D (the
//   deposition literature), far above the ~0.5-0.6 of sticking
//   (no-rolling) deposition. Nothing compacts the pile, so it cannot pass
//   random close packing of polydisperse disks (~0.84-0.86) by much; and a
//   pile of mechanically stable pockets is not looser than 2D random loose
//   packing (~0.77) by more than the window's fluctuations. For delta > 0:
//   [0.76, 0.87]. For delta = 0 the pile partly crystallises, so it is
//   denser: [0.78, pi / (2 sqrt 3) = 0.9069], the triangular maximum.
struct Band {
  double z_lo, z_hi, phi_lo, phi_hi;
};
Band band_for(double delta) {
  if (delta == 0.0) return {3.8, 6.0, 0.78, kPi / (2.0 * std::sqrt(3.0)) + 1e-9};
  return {3.8, 4.2, 0.76, 0.87};
}

class DepositionPhysics : public ::testing::TestWithParam<double> {};

TEST_P(DepositionPhysics, ValidPackingWithPhysicalCoordinationAndDensity) {
  const double delta = GetParam();
  const double r_av = 1.0, rmax = r_av * (1.0 + delta);
  DepositionInput in = box(r_av, delta, 40, 80);
  Rng rng(1234);
  auto res = deposit(in, rng);
  ASSERT_TRUE(res.ok()) << res.status().ToString();
  const Measured m = check_packing(*res, in.width, in.height, 10 * rmax, 60 * rmax);
  std::printf("[deposition] delta=%.2f N=%zu window[10,60]Rmax: n=%zu z=%.4f phi=%.4f porosity=%.4f\n", delta,
              res->x.size(), m.n_window, m.z, m.phi, 1.0 - m.phi);
  EXPECT_EQ(m.floor_contacts_in_window, 0u);
  const Band b = band_for(delta);
  EXPECT_GE(m.z, b.z_lo);
  EXPECT_LE(m.z, b.z_hi);
  EXPECT_GE(m.phi, b.phi_lo);
  EXPECT_LE(m.phi, b.phi_hi);
  // The pile fills the box: the disk that stopped it rests with y + r > H on
  // kept supports, whose tops are above its bottom y - r > H - 2 r.
  double top = 0.0;
  for (std::size_t i = 0; i < res->x.size(); ++i) top = std::max(top, res->y[i] + res->r[i]);
  EXPECT_GT(top, in.height - 2 * rmax);
}

INSTANTIATE_TEST_SUITE_P(Deposition, DepositionPhysics, ::testing::Values(0.0, 0.5, 0.7),
                         [](const ::testing::TestParamInfo<double>& p) {
                           return "delta" + std::to_string(static_cast<int>(std::lround(p.param * 10)));
                         });

TEST(Deposition, MonodisperseManySeedsValid) {
  // delta = 0 is where exact ties live (disks landing exactly on top of one
  // another, exact side contacts); several seeds exercise them.
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    DepositionInput in = box(1.0, 0.0, 20, 40);
    Rng rng(seed);
    auto res = deposit(in, rng);
    ASSERT_TRUE(res.ok()) << "seed " << seed << ": " << res.status().ToString();
    SCOPED_TRACE("seed " + std::to_string(seed));
    check_packing(*res, in.width, in.height, 5, 30);
  }
}

TEST(Deposition, SmallGrainsScaleFree) {
  // R_av = 0.25 mm (the scene default): same protocol in SI units, same
  // dimensionless outcome as R_av = 1.
  const double delta = 0.5;
  DepositionInput small = box(0.25e-3, delta, 40, 80), unit = box(1.0, delta, 40, 80);
  Rng a(99), b(99);
  auto rs = deposit(small, a);
  auto ru = deposit(unit, b);
  ASSERT_TRUE(rs.ok()) << rs.status().ToString();
  ASSERT_TRUE(ru.ok()) << ru.status().ToString();
  const double rmax_s = 0.25e-3 * 1.5, rmax_u = 1.5;
  const Measured ms = check_packing(*rs, small.width, small.height, 10 * rmax_s, 60 * rmax_s);
  const Measured mu = check_packing(*ru, unit.width, unit.height, 10 * rmax_u, 60 * rmax_u);
  std::printf("[deposition] R_av=0.25e-3: N=%zu z=%.4f phi=%.4f; R_av=1: N=%zu z=%.4f phi=%.4f\n", rs->x.size(),
              ms.z, ms.phi, ru->x.size(), mu.z, mu.phi);
  // The radius and drop sequences are the same numbers scaled, so only
  // round-off separates the two geometries.
  EXPECT_EQ(rs->x.size(), ru->x.size());
  EXPECT_NEAR(ms.phi, mu.phi, 1e-6);
  EXPECT_NEAR(ms.z, mu.z, 1e-6);
}

TEST(Deposition, FullSizeBoxIsFast) {
  // The study's box (docs/physics.md, Packing and pistons): W = 100 Rmax,
  // H = 200 Rmax, delta = 0.5 (~11k disks).
  const double delta = 0.5, rmax = 1.5;
  DepositionInput in = box(1.0, delta, 100, 200);
  Rng rng(2024);
  const auto t0 = std::chrono::steady_clock::now();
  auto res = deposit(in, rng);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(res.ok()) << res.status().ToString();
  const Measured m = check_packing(*res, in.width, in.height, 10 * rmax, 190 * rmax);
  std::printf("[deposition] full box 100x200 Rmax delta=0.5: N=%zu in %.3f s; z=%.4f phi=%.4f\n", res->x.size(),
              secs, m.z, m.phi);
  EXPECT_GT(res->x.size(), 9000u);
  const Band b = band_for(delta);
  EXPECT_GE(m.z, b.z_lo);
  EXPECT_LE(m.z, b.z_hi);
  EXPECT_GE(m.phi, b.phi_lo);
  EXPECT_LE(m.phi, b.phi_hi);
#ifdef NDEBUG
  EXPECT_LT(secs, 2.0);  // the budget is "well under a second"; 2 s leaves room for a loaded machine
#endif
}

// --- determinism ----------------------------------------------------------

bool bitwise_equal(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

TEST(Deposition, SameSeedBitwiseIdenticalDifferentSeedDiffers) {
  for (double delta : {0.0, 0.5}) {
    DepositionInput in = box(1.0, delta, 40, 80);
    Rng r1(7), r2(7), r3(8);
    auto a = deposit(in, r1), b = deposit(in, r2), c = deposit(in, r3);
    ASSERT_TRUE(a.ok() && b.ok() && c.ok());
    EXPECT_TRUE(bitwise_equal(a->x, b->x));
    EXPECT_TRUE(bitwise_equal(a->y, b->y));
    EXPECT_TRUE(bitwise_equal(a->r, b->r));
    EXPECT_EQ(a->support_a, b->support_a);
    EXPECT_EQ(a->support_b, b->support_b);
    EXPECT_EQ(r1.state(), r2.state());
    EXPECT_FALSE(bitwise_equal(a->x, c->x));
  }
}

// --- scripted drops: exact geometry and ties --------------------------------

// Sets rng so that its next uniform() returns k * 2^-53 exactly, by inverting
// the xoshiro256** output function for the word it reads (s[1]). Used only
// from next_radius, which deposit() calls right before it draws the drop x.
std::uint64_t inverse_odd(std::uint64_t a) {
  std::uint64_t x = a;  // correct to 3 bits for odd a; Newton doubles them
  for (int i = 0; i < 5; ++i) x *= 2 - a * x;
  return x;
}
void force_next_uniform(Rng& rng, std::uint64_t k) {
  const std::uint64_t v = k << 11;
  const std::uint64_t t = inverse_odd(9) * v;
  const std::uint64_t rotr7 = (t >> 7) | (t << 57);
  auto s = rng.state();
  s[1] = inverse_odd(5) * rotr7;
  rng.set_state(s);
}

// next_radius for monodisperse radius 1 whose first drops land at xs (exact
// dyadic fractions of width), then random ones.
std::function<double(Rng&)> scripted(std::vector<double> xs, double width) {
  auto i = std::make_shared<std::size_t>(0);
  return [xs = std::move(xs), width, i](Rng& rng) {
    if (*i < xs.size()) {
      const double u = xs[(*i)++] / width;
      const auto k = static_cast<std::uint64_t>(std::ldexp(u, 53));
      force_next_uniform(rng, k);
      Rng probe = rng;
      EXPECT_EQ(probe.uniform(0.0, width), xs[*i - 1]);
    }
    return 1.0;
  };
}

TEST(Deposition, ScriptedExactTiesAndPeriodicWrap) {
  const double w = 32.0, s3 = std::sqrt(3.0);
  DepositionInput in;
  in.width = w;
  in.height = 4.0;
  in.next_radius = scripted({16, 20, 18, 17, 0, 0, 19, 18}, w);
  Rng rng(5);
  auto res = deposit(in, rng);
  ASSERT_TRUE(res.ok()) << res.status().ToString();
  const Deposit& d = *res;
  // The 8th drop rests in the pocket at (18, 1 + 2 sqrt 3), top 5.46 > 4.
  ASSERT_EQ(d.x.size(), 7u);
  auto expect = [&](std::size_t i, double x, double y, std::int32_t a, std::int32_t b) {
    SCOPED_TRACE("disk " + std::to_string(i));
    EXPECT_NEAR(d.x[i], x, 1e-12);
    EXPECT_NEAR(d.y[i], y, 1e-12);
    EXPECT_EQ(d.support_a[i], a);
    EXPECT_EQ(d.support_b[i], b);
  };
  expect(0, 16, 1, -1, -2);
  expect(1, 20, 1, -1, -2);
  expect(2, 18, 1, -1, -2);          // exact fit: touches 0 and 1 side-on
  expect(3, 17, 1 + s3, 0, 2);       // fell into a pocket touching two at once
  expect(4, 0, 1, -1, -2);           // dropped at exactly x = 0
  EXPECT_EQ(d.x[4], 0.0);
  // Dropped exactly on top of disk 4 (dx == 0): the rng picks a side; it
  // rolls onto the floor at x = 2 or at x = -2 wrapped to 30.
  EXPECT_TRUE(d.x[5] == 2.0 || d.x[5] == 30.0) << d.x[5];
  EXPECT_EQ(d.y[5], 1.0);
  EXPECT_EQ(d.support_a[5], 4);
  EXPECT_EQ(d.support_b[5], -1);
  expect(6, 19, 1 + s3, 1, 2);
  check_packing(d, w, in.height, 0, in.height);
}

TEST(Deposition, ExactlyOnTopPicksBothSidesAcrossSeeds) {
  // Drop twice at x = 30 (W = 32): the second disk sits exactly on the first
  // and must roll to 28 or to 32, which wraps to exactly 0. Both must occur
  // over seeds (the coin is the rng's), and every x stays in [0, W).
  const double w = 32.0;
  bool left = false, right = false;
  for (std::uint64_t seed = 0; seed < 24; ++seed) {
    DepositionInput in;
    in.width = w;
    in.height = 2.5;
    in.next_radius = scripted({30, 30}, w);
    Rng rng(seed);
    auto res = deposit(in, rng);
    ASSERT_TRUE(res.ok()) << res.status().ToString();
    ASSERT_GE(res->x.size(), 2u);
    EXPECT_EQ(res->x[0], 30.0);
    EXPECT_EQ(res->y[1], 1.0);
    if (res->x[1] == 28.0) left = true;
    else if (res->x[1] == 0.0) right = true;
    else ADD_FAILURE() << "x = " << res->x[1];
    check_packing(*res, w, in.height, 0, in.height);
  }
  EXPECT_TRUE(left);
  EXPECT_TRUE(right);
}

TEST(Deposition, MonodisperseOnOrderedRowGrowsTriangularCrystal) {
  // A full floor row (16 disks of radius 1 touching, periodic in W = 32)
  // makes every pocket an exact site of one triangular lattice; a disk needs
  // both lower neighbours to rest at a site, so no vacancy can be buried and
  // the pile must be that perfect crystal.
  const double w = 32.0, h = 40.0, s3 = std::sqrt(3.0);
  std::vector<double> row;
  for (int i = 0; i < 16; ++i) row.push_back(1.0 + 2.0 * i);
  DepositionInput in;
  in.width = w;
  in.height = h;
  in.next_radius = scripted(row, w);
  Rng rng(11);
  auto res = deposit(in, rng);
  ASSERT_TRUE(res.ok()) << res.status().ToString();
  const Deposit& d = *res;
  int off_lattice = 0;
  for (std::size_t i = 0; i < d.x.size(); ++i) {
    const double layer = (d.y[i] - 1.0) / s3;
    const long k = std::lround(layer);
    double u = d.x[i] - 1.0 - (k % 2 ? 1.0 : 0.0);
    u -= 2.0 * std::round(u / 2.0);
    if (std::abs(layer - k) > 1e-9 || std::abs(u) > 1e-9) {
      ++off_lattice;
      ADD_FAILURE() << "disk " << i << " off the lattice at (" << d.x[i] << ", " << d.y[i] << "), supports "
                    << d.support_a[i] << ", " << d.support_b[i];
    }
  }
  EXPECT_EQ(off_lattice, 0);
  // Ten lattice periods in y, away from floor and surface: the triangular
  // density exactly, and six contacts per disk.
  const double ylo = 1.0 + 5 * s3, yhi = 1.0 + 15 * s3;
  const Measured m = check_packing(d, w, h, ylo, yhi);
  std::printf("[deposition] ordered row: N=%zu z=%.4f phi=%.6f (triangular %.6f)\n", d.x.size(), m.z, m.phi,
              kPi / (2 * s3));
  EXPECT_NEAR(m.phi, kPi / (2 * s3), 1e-9);
  EXPECT_DOUBLE_EQ(m.z, 6.0);
}

// --- input errors -------------------------------------------------------------

void expect_invalid(const DepositionInput& in, const std::string& field) {
  Rng rng(1);
  auto res = deposit(in, rng);
  ASSERT_FALSE(res.ok()) << "expected an error naming " << field << " (width " << in.width << ", height "
                         << in.height << ", max_grains " << in.max_grains << ")";
  EXPECT_EQ(res.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(res.status().message().find(field), std::string::npos) << res.status().message();
}

TEST(Deposition, BadInputsAreInvalidArgumentNamingTheField) {
  const DepositionInput good = box(1.0, 0.5, 20, 20);
  for (double w : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    DepositionInput in = good;
    in.width = w;
    expect_invalid(in, "width");
  }
  for (double h : {0.0, -3.0, std::nan("")}) {
    DepositionInput in = good;
    in.height = h;
    expect_invalid(in, "height");
  }
  {
    DepositionInput in = good;
    in.next_radius = nullptr;
    expect_invalid(in, "next_radius");
  }
  for (double r : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    DepositionInput in = good;
    in.next_radius = [r](Rng&) { return r; };
    expect_invalid(in, "next_radius");
  }
  {
    // A box narrower than 4 Rmax (docs/physics.md, Numerically hard cases).
    DepositionInput in = good;
    in.next_radius = [](Rng&) { return 1.0; };
    in.width = 3.9;
    expect_invalid(in, "width");
  }
  {
    DepositionInput in = good;
    in.max_grains = 10;  // the box needs ~100
    expect_invalid(in, "max_grains");
  }
  {
    DepositionInput in = good;
    in.max_grains = -1;
    expect_invalid(in, "max_grains");
  }
}

TEST(Deposition, NarrowBoxPeriodicImages) {
  // W = 4 Rmax: a disk can touch both periodic images of a neighbour.
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    DepositionInput in = box(1.0, 0.5, 4, 60);
    Rng rng(seed);
    auto res = deposit(in, rng);
    ASSERT_TRUE(res.ok()) << res.status().ToString();
    check_packing(*res, in.width, in.height, 0, in.height);
  }
}

TEST(Deposition, PileLowerThanOneDiskIsEmpty) {
  DepositionInput in = box(1.0, 0.0, 10, 1.5);  // the first disk's top is at 2 > 1.5
  Rng rng(3);
  auto res = deposit(in, rng);
  ASSERT_TRUE(res.ok()) << res.status().ToString();
  EXPECT_TRUE(res->x.empty());
}

}  // namespace
}  // namespace granlab
