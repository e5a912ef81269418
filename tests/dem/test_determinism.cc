// Pinned determinism (as Box2D pins its own): small scenes run through the
// protocol's first states, and the hash of the state they end in written
// here. Any change to what the core computes, down to the last bit, changes
// a hash; updating one is then a deliberate act, reviewed with the reason in
// the commit (a refactor must leave them alone). The hash covers positions,
// velocities, angles, springs and time (System::state_hash).
#include <gtest/gtest.h>

#include <cinttypes>
#include <cstdio>

#include "dem/protocol.h"
#include "test_helpers.h"

namespace granlab {
namespace {

class StopAfterStates : public ProtocolObserver {
 public:
  explicit StopAfterStates(int n) : n_(n) {}
  void on_state(const StateRecord&) override {}
  bool should_stop() override { return ++seen_ >= n_; }

 private:
  int n_, seen_ = 0;
};

std::uint64_t hash_after_states(const Scene& s, int states) {
  auto pr = Protocol::create(s);
  EXPECT_TRUE(pr.ok()) << pr.status().ToString();
  if (!pr.ok()) return 0;
  StopAfterStates obs(states);
  EXPECT_TRUE(pr->run(obs).ok());
  const std::uint64_t h = pr->system().state_hash();
  std::printf("state hash 0x%016" PRIx64 " (%s)\n", h, pr->system().pipeline().c_str());
  return h;
}

Scene small(double mu, bool rotation, double angularity) { return testing::small_box(12, 32, mu, rotation, angularity); }

// Damped dynamics with a check every 200 steps to a force ratio of 1e-4
// (the defaults until FIRE): these pins have not moved since before FIRE
// existed.
Scene damped(Scene s) {
  s.relaxation = Relaxation::kDamped;
  s.relax_check_every = 200;
  s.relax_tol = 1e-4;
  return s;
}

TEST(PinnedDeterminism, NonRotatingDisks) {
  EXPECT_EQ(hash_after_states(damped(small(0.5, false, 0.0)), 30), 0xf8af448f6fd2df8cull);
}

TEST(PinnedDeterminism, RotatingDisks) {
  EXPECT_EQ(hash_after_states(damped(small(1.0, true, 0.0)), 30), 0xdea7e7871b6e5f17ull);
}

TEST(PinnedDeterminism, Clumps) {
  EXPECT_EQ(hash_after_states(damped(small(0.5, true, 0.5)), 6), 0xd373240ae1a5c71eull);
}

// FIRE, the default relaxation.
TEST(PinnedDeterminism, NonRotatingDisksFire) {
  EXPECT_EQ(hash_after_states(small(0.5, false, 0.0), 30), 0xfc717b6e46fb7b6dull);
}

TEST(PinnedDeterminism, RotatingDisksFire) {
  EXPECT_EQ(hash_after_states(small(1.0, true, 0.0), 30), 0xc12aae787bfc5331ull);
}

TEST(PinnedDeterminism, ClumpsFire) {
  EXPECT_EQ(hash_after_states(small(0.5, true, 0.5), 6), 0xc991675f4b419b0bull);
}

}  // namespace
}  // namespace granlab
