// The force-ratio criterion at no load (docs/physics.md, Relaxation
// criteria). Below jamming a strain step is taken up by rearrangement: the
// relaxed state carries no stress, its contact forces are round-off, and the
// ratio of net to mean contact force is one of two numbers of order 1e-15 N
// that no relaxation brings below the tolerance. Such a state is static once
// its grains are at rest; a gas of moving grains is not.
#include <gtest/gtest.h>

#include <cmath>

#include "dem/relax.h"
#include "protocol_fixture.h"
#include "test_helpers.h"

namespace granlab {
namespace {

using namespace protocol_test;

// mu = 0.1 packs below jamming after the deposit: at 30 x 60 Rmax, seed 4,
// the first loading states end at sigma_yy ~ 1e-13 MPa.
Scene below_jamming(double floor_overlap) {
  Scene s = parse_or_die(R"({"width_rmax": 30, "height_rmax": 60, "polydispersity": 0.5, "mu": 0.1, "seed": 4,
                             "cycles": 1, "relax_max_steps": 60000})");
  s.relax_floor_overlap = floor_overlap;
  return s;
}

StateRecord first_loading_state(const Scene& s) {
  auto p = Protocol::create(s);
  EXPECT_TRUE(p.ok()) << p.status().ToString();
  Collector c;
  c.stop = [](const Collector& col) { return col.states.size() >= 2; };
  EXPECT_TRUE(p->run(c).ok());
  EXPECT_EQ(c.states.size(), 2u);
  return c.states.back();
}

TEST(RelaxNoLoad, AStateBelowJammingEndsStaticWithItsGrainsAtRest) {
  const StateRecord r = first_loading_state(below_jamming(1e-9));
  EXPECT_TRUE(r.converged) << "criterion " << r.criterion << " after " << r.steps << " steps";
  EXPECT_LT(std::fabs(r.m.sigma_yy), 1.0) << "Pa: the state carries no load";
  EXPECT_GT(r.m.contacts, 0);
  // At rest: below the elastic energy of one contact at the floor overlap
  // (0.4 k_n sqrt(R_av/2) (1e-9 R_av)^2.5 = 2.4e-21 J), per sample grain.
  EXPECT_LT(r.m.kinetic, 2.4e-21 * r.m.n_grains);
}

TEST(RelaxNoLoad, WithoutTheFloorTheSameRestingStateNeverConverges) {
  const StateRecord r = first_loading_state(below_jamming(0.0));
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.steps, 60000);
  EXPECT_GT(r.criterion, 1e-3) << "a ratio of round-off";
  EXPECT_LT(std::fabs(r.m.sigma_yy), 1.0);
  EXPECT_LT(r.m.kinetic, 2.4e-21 * r.m.n_grains) << "the grains are at rest all the same";
}

// Grains apart (no contact): at rest they are static; moving, a gas.
TEST(RelaxNoLoad, GrainsWithoutContactsAreStaticOnlyAtRest) {
  Scene s = below_jamming(1e-9);
  testing::GridLayout apart;
  apart.spacing = 1.5;
  apart.speed = 0.0;
  const System still = testing::make(s, testing::grid_layout(6, 6, 1e-3, 1, apart));
  EXPECT_EQ(relax_criterion(still), 0.0);
  apart.speed = 1e-3;
  const System gas = testing::make(s, testing::grid_layout(6, 6, 1e-3, 1, apart));
  EXPECT_TRUE(std::isinf(relax_criterion(gas)));
}

}  // namespace
}  // namespace granlab
