// The run ETA (common/remaining_time.h) on hand-computed wall-time profiles.
#include <gtest/gtest.h>

#include "common/remaining_time.h"

namespace granlab {
namespace {

// A U-shaped cycle of 10 states: slow at both ends, as at full size.
const std::vector<double> kCycle = {8, 4, 2, 1, 1, 1, 1, 2, 4, 8};  // 32 s

TEST(RunEta, FromTheSecondCycleOnThePreviousCycleIsTheModel) {
  RunWalls w;
  w.cycles_planned = 4;
  w.states_per_cycle = 10;
  w.cycle = 2;
  w.previous = kCycle;
  w.current = {9, 5, 2};  // three states into cycle 2
  // Rest of cycle 2 as cycle 1 from state 3 on: 1+1+1+1+2+4+8 = 18; cycles 3 and 4: 2 x 32.
  EXPECT_DOUBLE_EQ(remaining_wall_s(w), 18.0 + 64.0);
  // Past the previous cycle's length: only the later cycles are left.
  w.current.assign(12, 1.0);
  EXPECT_DOUBLE_EQ(remaining_wall_s(w), 64.0);
  // In the last cycle, at its last state: nothing left.
  w.cycle = 4;
  w.current.assign(10, 1.0);
  EXPECT_DOUBLE_EQ(remaining_wall_s(w), 0.0);
}

TEST(RunEta, TheFirstCycleUsesTheLowerOfTheRecentAndTheOverallMean) {
  RunWalls w;
  w.cycles_planned = 2;
  w.states_per_cycle = 40;
  w.cycle = 1;
  // One slow state, then 12 at 1 s: the last ten average 1 s, so 27 + 40 states
  // at 1 s are left (the mean since the start, 112/13 s, would say 577 s).
  w.current = {100};
  w.current.insert(w.current.end(), 12, 1.0);
  EXPECT_DOUBLE_EQ(remaining_wall_s(w), 27.0 + 40.0);
  // The slow unloading tail: 12 states at 1 s, then 3 at 10 s. The last ten
  // average 3.7 s, the mean since the start (42/15 = 2.8 s) is the guess.
  w.current.assign(12, 1.0);
  w.current.insert(w.current.end(), 3, 10.0);
  EXPECT_DOUBLE_EQ(remaining_wall_s(w), (42.0 / 15.0) * (25.0 + 40.0));
}

TEST(RunEta, UnknownWithoutALengthOrATimedState) {
  RunWalls w;
  w.states_per_cycle = 10;
  w.cycle = 1;
  w.current = {1, 1};
  w.cycles_planned = 0;  // until_stationary
  EXPECT_LT(remaining_wall_s(w), 0);
  w.cycles_planned = 3;
  w.current = {0};  // the initial state takes no steps
  EXPECT_LT(remaining_wall_s(w), 0);
  w.current.clear();
  EXPECT_LT(remaining_wall_s(w), 0);
}

}  // namespace
}  // namespace granlab
