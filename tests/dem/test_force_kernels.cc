// Every force kernel this CPU can run gives the same bits as the fused scalar
// loop, for every composition of effects: same positions, velocities, spins,
// forces and spring histories after thousands of steps with list rebuilds,
// sliding contacts and contacts opening and closing. That is what makes the
// choice of kernel a pure speed decision (a job resumed on another machine
// continues the same trajectory).
#include <cstring>
#include <vector>

#include "test_helpers.h"

namespace granlab {
namespace {

using namespace testing;  // granlab::testing, the core tests' builders

// A compressed, jittered arrangement with random velocities and spins large
// enough that contacts slide, open and close and the list is rebuilt.
Layout agitated_layout(int nx, int ny, double r, std::uint64_t seed) {
  testing::GridLayout o;
  o.spacing = 0.97;
  o.y_squeeze = 1.0;
  o.delta = 0.4;
  o.jitter = 0.1;
  o.speed = 0.2;
  o.spin = 200.0;
  return testing::grid_layout(nx, ny, r, seed, o);
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}

class ForceKernels : public ::testing::TestWithParam<Bodies> {};

TEST_P(ForceKernels, EveryAvailableKernelGivesTheScalarLoopsBits) {
  const auto kernels = available_force_kernels();
  ASSERT_FALSE(kernels.empty());
  ASSERT_EQ(kernels.front(), ForceKernel::kScalar);
  if (kernels.size() == 1) GTEST_SKIP() << "only the scalar kernel runs on this CPU/build";
  const Bodies c = GetParam();
  Scene s = c.scene();
  s.gamma_n = 2e-7;  // the study's viscous terms, so they are exercised too
  s.gamma_s = 2e-7;
  const Layout l = agitated_layout(16, 16, 1e-3, 7);

  System ref = make(s, l);
  ASSERT_TRUE(ref.set_force_kernel(ForceKernel::kScalar).ok());
  ASSERT_TRUE(ref.run(3000).ok());
  ASSERT_GT(ref.state().rebuilds, 2) << "the case must rebuild the list";
  ASSERT_GT(ref.contacts(), 0);
  for (ForceKernel k : kernels) {
    if (k == ForceKernel::kScalar) continue;
    System sys = make(s, l);
    ASSERT_TRUE(sys.set_force_kernel(k).ok());
    EXPECT_NE(sys.pipeline().find(std::string("kernel=") + force_kernel_name(k)), std::string::npos);
    ASSERT_TRUE(sys.run(3000).ok());
    const ParticleArrays &a = ref.state().p, &b = sys.state().p;
    EXPECT_TRUE(same_bits(a.x, b.x)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(a.y, b.y)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(a.vx, b.vx)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(a.vy, b.vy)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(a.fx, b.fx)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(a.fy, b.fy)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(a.omega, b.omega)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(a.torque, b.torque)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(ref.state().history, sys.state().history)) << force_kernel_name(k);
    EXPECT_TRUE(same_bits(ref.state().b.theta, sys.state().b.theta)) << force_kernel_name(k);
    EXPECT_EQ(ref.state_hash(), sys.state_hash()) << force_kernel_name(k);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Compositions, ForceKernels,
    ::testing::Values(Bodies{"frictionless", 0.0, false, 0.0},
                      Bodies{"frictionless_rotating", 0.0, true, 0.0},
                      Bodies{"nonrotating", 0.5, false, 0.0},
                      Bodies{"rotating", 0.5, true, 0.0},
                      Bodies{"rotating_restitution", 0.5, true, 0.0, Damping::kRestitution},
                      Bodies{"nonrotating_restitution", 0.3, false, 0.0, Damping::kRestitution},
                      Bodies{"rotating_cundall", 0.5, true, 0.0, Damping::kCundall},
                      Bodies{"clumps", 0.5, true, 0.5},
                      Bodies{"clumps_restitution", 0.5, true, 0.5, Damping::kRestitution}),
    bodies_name);

TEST(ForceKernels, TheDefaultIsTheBestAvailableAndNamedInThePipeline) {
  System sys = make(undamped_scene(0.3, true), agitated_layout(6, 6, 1e-3, 1));
  EXPECT_EQ(sys.force_kernel(), best_force_kernel());
  EXPECT_NE(sys.pipeline().find(std::string("kernel=") + force_kernel_name(best_force_kernel())), std::string::npos);
  ASSERT_TRUE(sys.set_force_kernel(ForceKernel::kScalar).ok());
  EXPECT_NE(sys.pipeline().find("kernel=scalar"), std::string::npos);
}

}  // namespace
}  // namespace granlab
