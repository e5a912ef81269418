// The extrapolated first guess (System::guess_state / learn_guess): the
// last state's non-affine move, applied again only while the strain keeps
// its direction, by grain identity, across the periodic side, and capped
// for grains that were rearranging. The springs it loads are those of
// displace(), tested in test_external_move.cc.
#include <cmath>

#include "test_helpers.h"

namespace granlab {
namespace {

using testing::grid_layout;
using testing::make;

struct Fixture {
  Scene sc;
  System sys;
  double w;
  static Scene scene() {
    Scene s;
    s.mu = 0.5;
    s.polydispersity = 0.0;
    s.r_av = 1e-3;
    s.extrapolate_guess = true;
    return s;
  }
  Fixture() : sc(scene()), sys(make(sc, grid_layout(6, 6, 1e-3, 3))), w(sys.width()) {}
  // Index now of the sample disk with this id.
  std::size_t at(std::int64_t id) const {
    const State& s = sys.state();
    for (std::size_t k = 0; k < s.n_sample; ++k)
      if (s.p.id[k] == id) return k;
    ADD_FAILURE() << "no sample disk " << id;
    return 0;
  }
};

TEST(Guess, RepeatsTheLastMoveOnlyWhileTheStrainKeepsItsDirection) {
  Fixture f;
  State& s = f.sys.mutable_state();
  const std::int64_t a = s.p.id[0], b = s.p.id[1];
  f.sys.guess_state(+1);  // first state: nothing learnt yet, nothing moves
  s.p.x[f.at(a)] += 2e-6;
  s.p.y[f.at(a)] -= 1e-6;
  f.sys.learn_guess();
  const double xa = s.p.x[f.at(a)], ya = s.p.y[f.at(a)], xb = s.p.x[f.at(b)];
  f.sys.guess_state(+1);
  EXPECT_NEAR(s.p.x[f.at(a)] - xa, 2e-6, 1e-18);
  EXPECT_NEAR(s.p.y[f.at(a)] - ya, -1e-6, 1e-18);
  EXPECT_EQ(s.p.x[f.at(b)], xb);
  f.sys.learn_guess();  // this state's non-affine move was its guess...
  const double xa2 = s.p.x[f.at(a)];
  f.sys.guess_state(+1);  // ...which is the next state's guess again
  EXPECT_NEAR(s.p.x[f.at(a)] - xa2, 2e-6, 1e-18);
  s.p.x[f.at(a)] += 3e-6;
  f.sys.learn_guess();
  const double xa3 = s.p.x[f.at(a)];
  f.sys.guess_state(-1);  // the strain turned: the loading move is not a guess for unloading
  EXPECT_EQ(s.p.x[f.at(a)], xa3);
}

TEST(Guess, AGrainThatCrossedThePeriodicSideMovedOnlyALittle) {
  Fixture f;
  State& s = f.sys.mutable_state();
  const std::int64_t a = s.p.id[0];
  s.p.x[f.at(a)] = f.w - 1e-6;
  f.sys.refresh_forces();
  f.sys.guess_state(+1);
  s.p.x[f.at(a)] = 1e-6;  // crossed x = W by 2e-6
  f.sys.learn_guess();
  f.sys.guess_state(+1);
  const double x = s.p.x[f.at(a)];
  EXPECT_NEAR(std::fmod(x + f.w, f.w), 3e-6, 1e-12) << "moved by " << x - 1e-6;
}

TEST(Guess, ARearrangingGrainIsExtrapolatedByATenthOfItsRadiusAtMost) {
  Fixture f;
  State& s = f.sys.mutable_state();
  const std::int64_t a = s.p.id[0];
  const double r = s.p.r[f.at(a)];
  f.sys.guess_state(+1);
  s.p.y[f.at(a)] += 0.5 * r;
  f.sys.learn_guess();
  const double y = s.p.y[f.at(a)];
  f.sys.guess_state(+1);
  EXPECT_NEAR(s.p.y[f.at(a)] - y, 0.1 * r, 1e-15);
}

}  // namespace
}  // namespace granlab
