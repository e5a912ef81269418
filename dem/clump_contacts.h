// How two clumps touch. Member disks of a clump overlap each other, so two
// clumps can touch through several member pairs at one place: at beta -> 0
// the three members nearly coincide and two clumps touch through nine
// member contacts at one point, nine times a disk's stiffness. granlab's
// treatment (summarised in docs/physics.md, Clumps):
//
// Member contacts between the same two bodies whose Hertz contact patches
// overlap are one physical contact. Each member contact k (overlap xi_k,
// patch half-width a_k = sqrt(R_eff xi_k), contact point c_k) gets the weight
//     w_k = xi_k / sum_l K_kl xi_l,  K_kl = (1 - (d_kl / (a_k + a_l))^2)^2 for
//     d_kl = |c_k - c_l| < a_k + a_l, else 0 (K_kk = 1),
// and its force and torque are scaled by w_k. Nine coincident contacts then
// act as one (w = 1/9 each); contacts at distinct places (a corner in the
// notch between two members) keep w = 1; a contact that opens or closes has
// xi = 0 and changes no other weight, so forces stay continuous. Each
// member pair keeps its own spring history; the weights act on momentum
// pairwise (equal and opposite), so momentum is conserved exactly.
#pragma once

#include <cstdint>
#include <vector>

#include "dem/state.h"

namespace granlab {

// Groups s.pairs by body pair (s.group_start/s.group_entry); call after the
// pair list changes (rebuild, restore).
void group_clump_pairs(State& s);

// Weights of every member contact (1 for open contacts and lone contacts),
// written to w (resized to s.pairs.size()). With `representative`, also marks
// for each closed contact whether it stands for its physical contact (the
// deepest of the contacts whose patches overlap it; ties to the lower
// index), so that counts (Z, contact angles) count physical contacts once.
void clump_contact_weights(const State& s, double width, std::vector<double>& w,
                           std::vector<char>* representative = nullptr);

}  // namespace granlab
