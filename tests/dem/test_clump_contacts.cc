// Member-contact weights of clumps (clump_contacts.h) on hand-made
// geometries: coincident contacts act as one, distinct contacts stay whole,
// a contact that just closes changes nothing.
#include "dem/clump_contacts.h"

#include <gtest/gtest.h>

#include <cmath>

namespace granlab {
namespace {

// Two bodies of three unit disks each, members at the given centres; every
// inter-body member pair is in the list (as the pair list would have it).
State two_bodies(const double (&c)[6][2]) {
  State s;
  for (int m = 0; m < 6; ++m) {
    s.p.x.push_back(c[m][0]);
    s.p.y.push_back(c[m][1]);
    s.p.r.push_back(1.0);
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 3; j < 6; ++j) s.pairs.push_back(Pair{i, j, 0.0, 2.0, std::sqrt(0.5)});
  group_clump_pairs(s);
  return s;
}

TEST(ClumpContacts, NineCoincidentMemberContactsActAsOne) {
  const State s = two_bodies({{0, 0}, {0, 0}, {0, 0}, {1.9, 0}, {1.9, 0}, {1.9, 0}});
  ASSERT_EQ(s.group_start.size(), 2u) << "one body pair";
  std::vector<double> w;
  std::vector<char> rep;
  clump_contact_weights(s, 100.0, w, &rep);
  double sum = 0;
  int reps = 0;
  for (std::size_t k = 0; k < 9; ++k) {
    EXPECT_DOUBLE_EQ(w[k], 1.0 / 9.0);
    sum += w[k];
    reps += rep[k];
  }
  EXPECT_DOUBLE_EQ(sum, 1.0) << "the body pair carries exactly one contact's force";
  EXPECT_EQ(reps, 1) << "counted once";
  EXPECT_EQ(rep[0], 1) << "ties go to the lowest index";
}

TEST(ClumpContacts, ContactsAtDistinctPlacesKeepFullWeight) {
  // A member of body 1 sits in the notch between members 0 and 1 of body 0:
  // two overlaps of 0.076 whose contact points lie ~0.9 apart, far beyond
  // the patch half-widths sqrt(0.5 * 0.076) = 0.195.
  const State s = two_bodies({{-0.9, 0}, {0.9, 0}, {0, -5}, {0, 1.7}, {0, 9}, {0, 9}});
  std::vector<double> w;
  std::vector<char> rep;
  clump_contact_weights(s, 100.0, w, &rep);
  // Pairs (0,3) and (1,3) are k = 0 and k = 3.
  EXPECT_EQ(w[0], 1.0);
  EXPECT_EQ(w[3], 1.0);
  EXPECT_EQ(rep[0], 1);
  EXPECT_EQ(rep[3], 1);
}

TEST(ClumpContacts, AContactThatJustClosesChangesNoOtherWeight) {
  // Member 3 overlaps member 0 by 0.1; member 4 touches member 1 (at the same
  // place as member 0) with an overlap of 1e-12.
  const State s = two_bodies({{0, 0}, {0, 0}, {0, -30}, {1.9, 0}, {2.0 - 1e-12, 0}, {0, 30}});
  std::vector<double> w;
  clump_contact_weights(s, 100.0, w);
  // k = 0: (0,3); k = 1: (0,4) xi 1e-12; k = 3: (1,3); k = 4: (1,4).
  // Members 0 and 1 coincide, so (0,3) and (1,3) are one contact (1/2 each),
  // and the barely closed (0,4), (1,4) move them by ~1e-11 only.
  EXPECT_NEAR(w[0], 0.5, 1e-10);
  EXPECT_NEAR(w[3], 0.5, 1e-10);
  EXPECT_LT(w[1] * 1e-12, 1e-20) << "its force vanishes with its overlap";
}

TEST(ClumpContacts, PeriodicImagesOfContactPointsAreCompared) {
  // The coincident geometry straddling x = 0 of a box of width 10, member 1
  // stored in the other image than members 0 and 2: its contact points lie
  // a box width away and must be compared with the minimum image.
  State s = two_bodies({{9.95, 0}, {-0.05, 0}, {9.95, 0}, {1.85, 0}, {1.85, 0}, {1.85, 0}});
  for (std::size_t k = 0; k < s.pairs.size(); ++k) s.pairs.set_shift(k, s.pairs[k].i == 1 ? 0.0 : 10.0);  // x_j + shift - x_i = 1.9 for all
  std::vector<double> w;
  clump_contact_weights(s, 10.0, w);
  for (std::size_t k = 0; k < 9; ++k) EXPECT_NEAR(w[k], 1.0 / 9.0, 1e-12) << k;
}

}  // namespace
}  // namespace granlab
