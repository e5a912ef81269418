// Contacts that only touch (the deposit's tangencies) count in Z, the contact
// angles and S, whatever sign floating point gave their overlap; and the
// multi-cut line estimate of sigma_xx.
#include <cmath>

#include "dem/clump_contacts.h"
#include "dem/math_constants.h"
#include "dem/measure.h"
#include "dem/protocol.h"
#include "test_helpers.h"

namespace granlab {
namespace {

using testing::make;
using testing::undamped_scene;

// A hand-built Visscher–Bolsterli pile: rows of equal disks, each grain in
// the notch between two of the row below (centres 2.4 r apart in a row, so
// grains of one row do not touch; rows 1.6 r apart, so notch contacts are
// tangent: 1.2^2 + 1.6^2 = 2^2). Bottom row: piston; top row: piston.
Layout vb_pile(int per_row, int rows, double r) {
  Layout l;
  l.width = per_row * 2.4 * r;
  for (int row = 0; row < rows; ++row)
    for (int k = 0; k < per_row; ++k) {
      GrainSpec g;
      g.r = r;
      g.x = (k + 0.5 * (row % 2)) * 2.4 * r + 0.1 * r;
      g.y = r + row * 1.6 * r;
      g.group = row == 0 ? 1 : (row == rows - 1 ? 2 : 0);
      l.grains.push_back(g);
    }
  return l;
}

TEST(TouchingContacts, AHandBuiltPileHasZFourAndTwoContactAngles) {
  const int per_row = 12, rows = 8;
  Scene s = undamped_scene(0.3, false);
  System sys = make(s, vb_pile(per_row, rows, 1.3e-3));
  // The tangencies come out of floating point on both sides of zero: the
  // test is only meaningful if some of them have xi <= 0.
  int negative = 0, touching = 0;
  for (std::size_t k = 0; k < sys.state().pairs.size(); ++k) {
    const ContactForce c = contact_at(sys, k);
    touching += c.touching;
    const Pair& pr = sys.state().pairs[k];
    const auto& p = sys.state().p;
    const double d = std::hypot(p.x[pr.j] - p.x[pr.i] + pr.shift, p.y[pr.j] - p.y[pr.i]);
    negative += c.touching && pr.sumr - d <= 0.0;
  }
  ASSERT_GT(negative, 0) << "no tangency rounded to a gap: pick other numbers";
  EXPECT_EQ(touching, 2 * per_row * (rows - 1));
  MeasureParams mp;
  mp.h0 = sample_height(sys);
  auto m = measure(sys, mp);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->coordination, 4.0) << "two grains below, two above";
  EXPECT_EQ(m->contacts, 2 * per_row * (rows - 1));
  EXPECT_EQ(m->rattlers, 0);
  // Normals at +-atan(1.2/1.6) = +-36.87 degrees from the vertical: two bins
  // of 5 degrees, equally filled.
  int filled = 0;
  for (auto c : m->angle_counts) {
    if (c == 0) continue;
    ++filled;
    EXPECT_EQ(c, static_cast<std::uint64_t>(per_row * (rows - 1)));
  }
  EXPECT_EQ(filled, 2);
  EXPECT_NEAR(m->entropy, std::log(2.0), 1e-12);
  // Round-off overlaps of ~1e-15 carry round-off forces.
  EXPECT_LT(std::fabs(m->sigma_yy), 1e-6) << "tangencies carry no force";
  EXPECT_LT(m->overlap_max, 1e-12);
}

TEST(TouchingContacts, AGapBeyondTheToleranceIsNoContact) {
  Scene s = undamped_scene(0.3, false);
  Layout l = vb_pile(12, 6, 1.3e-3);
  for (GrainSpec& g : l.grains) g.y *= 1.0 + 1e-6;  // rows pulled apart by ~1e-6 r
  System sys = make(s, l);
  MeasureParams mp;
  mp.h0 = sample_height(sys);
  auto m = measure(sys, mp);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->contacts, 0);
  EXPECT_EQ(m->coordination, 0.0);
}

TEST(TouchingContacts, TheDepositIsAboutFourfoldCoordinated) {
  // docs/physics.md, Packing and pistons: a VB grain rests on two others and
  // carries two on average.
  Scene s;
  s.width_rmax = 30;
  s.height_rmax = 60;
  s.mu = 0.3;
  auto sys = System::build(s);
  ASSERT_TRUE(sys.ok()) << sys.status().ToString();
  MeasureParams mp;
  mp.h0 = sample_height(*sys);
  auto m = measure(*sys, mp);
  ASSERT_TRUE(m.ok());
  EXPECT_GT(m->coordination, 3.5);
  EXPECT_LT(m->coordination, 4.5);
  EXPECT_GT(m->contacts, 0);
}

// sigma_xx two ways in a static state. The mean of the line over all cut
// positions is the pair sum of F_x dx over every contact crossing the cuts /
// (W h t); Love–Weber counts the same for contacts between sample grains, but
// only the sample grain's side (x_c - x_g) of a contact with a piston grain.
// So line = LW + B within the line's sampling error, with B the piston
// grains' side of the boundary contacts, computed here from the contacts.
class StopAfter : public ProtocolObserver {
 public:
  explicit StopAfter(int n) : n_(n) {}
  void on_state(const StateRecord& r) override { last = r; }
  bool should_stop() override { return ++seen_ >= n_; }
  StateRecord last;

 private:
  int n_, seen_ = 0;
};

// The piston grains' side of the boundary contacts' pair sum, / (W h t):
// F_x times the x arm from the contact point to the piston grain's centre
// (a clump's body centre: the line sides a grain by it).
double boundary_term(const System& sys, double height, double t) {
  const State& st = sys.state();
  const bool clumps = sys.scene().clumps();
  std::vector<double> w;
  if (clumps) clump_contact_weights(st, sys.width(), w, nullptr);
  auto centre_x = [&](std::int32_t q) { return clumps ? st.b.x[q / 3] : st.p.x[q]; };
  double b = 0;
  for (std::size_t k = 0; k < st.pairs.size(); ++k) {
    const Pair& q = st.pairs[k];
    const bool i_s = static_cast<std::size_t>(q.i) < st.n_sample, j_s = static_cast<std::size_t>(q.j) < st.n_sample;
    if (i_s == j_s) continue;  // sample-sample (or never: piston-piston)
    const ContactForce c = contact_at(sys, k);
    if (c.xi <= 0) continue;
    const double fx = (c.fn * c.nx + c.f * c.ny) * (clumps ? w[k] : 1.0);  // on j
    const double xc = st.p.x[q.i] + (st.p.r[q.i] - 0.5 * c.xi) * c.nx;     // i's image
    b += j_s ? fx * (xc - centre_x(q.i)) : fx * (centre_x(q.j) + q.shift - xc);
  }
  return b / (sys.width() * height * t);
}

Scene stress_scene(double angularity) {
  Scene s;
  s.width_rmax = angularity > 0 ? 20 : 30;  // clumps cost 3 members each
  s.height_rmax = 2 * s.width_rmax;
  s.mu = 0.3;
  s.angularity = angularity;
  s.rotation = angularity > 0;  // clumps always rotate
  return s;
}

void expect_line_equals_love_weber_plus_boundary(const Scene& s, bool boundary_term_needed) {
  auto pr = Protocol::create(s);
  ASSERT_TRUE(pr.ok()) << pr.status().ToString();
  StopAfter obs(41);  // the deposit and 40 loading states: eps = 0.05
  ASSERT_TRUE(pr->run(obs).ok());
  const System& sys = pr->system();
  const StateMeasure& m = obs.last.m;
  ASSERT_GT(m.sigma_yy, 1e8);
  ASSERT_EQ(m.line_cuts, static_cast<std::int64_t>(std::floor(s.width_rmax / 2)));
  const double b = boundary_term(sys, m.height, 2 * s.r_av);
  ASSERT_GT(m.sigma_xx_line_err, 0.0);
  EXPECT_GT(b, 0.0) << "boundary contacts in the piston notches push outwards";
  EXPECT_NEAR(m.sigma_xx_line, m.lw_xx + b, 3.0 * m.sigma_xx_line_err)
      << "line " << m.sigma_xx_line << " +- " << m.sigma_xx_line_err << ", LW " << m.lw_xx << ", boundary " << b;
  // And the boundary term is what separates them: without it they differ
  // by more than the error at this box size.
  if (boundary_term_needed) {
    EXPECT_GT(std::fabs(m.sigma_xx_line - m.lw_xx), m.sigma_xx_line_err);
  }
}

TEST(StressTwoWays, LineAndLoveWeberAgreeWithinTheLinesErrorOnceTheBoundaryTermIsCounted) {
  expect_line_equals_love_weber_plus_boundary(stress_scene(0.0), true);
}

// A clump across a cut carries force across it inside its rigid body; the
// line must side clumps by their body centres for it to count.
TEST(StressTwoWays, ForClumpsTooWhenAClumpIsSidedByItsBodyCentre) {
  expect_line_equals_love_weber_plus_boundary(stress_scene(0.62), false);
}

// The union area of a clump's three unit member disks (the porosity's grain
// area). Where the three disks share no point (beta >= sqrt(3)/2) inclusion-
// exclusion is exact with the pairwise lenses alone; below, the union is
// star-shaped about the centroid, which lies inside every disk, and its area
// is 1/2 the integral of the squared ray exit distance, a method independent
// of the chord integral under test. Tolerance 1e-6 of the area: the chord
// integral's Simpson sum converges only as h^1.5 (square-root ends), and
// porosities are reported to 1e-3.
double lens_area(double d) { return 2.0 * std::acos(d / 2.0) - 0.5 * d * std::sqrt(4.0 - d * d); }

double union_area_by_rays(double beta) {
  const double rho = 2.0 * beta / std::sqrt(3.0);  // centres' distance from the centroid
  const int n = 200000;
  double sum = 0;
  for (int q = 0; q < n; ++q) {
    const double th = 2.0 * kPi * (q + 0.5) / n;
    double r = 0;
    for (int m = 0; m < 3; ++m) {
      const double a = kPi / 2 + 2 * kPi / 3 * m;
      const double cu = rho * std::cos(a - th);  // centre . ray direction
      r = std::max(r, cu + std::sqrt(cu * cu - rho * rho + 1.0));
    }
    sum += 0.5 * r * r;
  }
  return sum * 2.0 * kPi / n;
}

TEST(ClumpArea, EqualsInclusionExclusionWhereNoPointIsInAllThreeDisks) {
  for (double beta : {0.87, 0.9, 0.95, 1.0})
    EXPECT_NEAR(clump_union_area(beta), 3.0 * kPi - 3.0 * lens_area(2.0 * beta), 1e-6 * 3.0 * kPi) << "beta " << beta;
}

TEST(ClumpArea, EqualsTheRadialIntegralWhereTheDisksOverlapDeeply) {
  for (double beta : {0.05, 0.25, 0.62, 0.8}) {
    const double a = clump_union_area(beta);
    EXPECT_NEAR(a, union_area_by_rays(beta), 1e-6 * a) << "beta " << beta;
    EXPECT_GT(a, kPi);
    // Pairwise lenses alone remove the triple region three times, not twice.
    EXPECT_GT(a, 3.0 * kPi - 3.0 * lens_area(2.0 * beta) + 1e-3);
  }
}

}  // namespace
}  // namespace granlab
