// The contact law as a composition of model types (docs/physics.md, Contact
// law), evaluated by one function for every caller: the scalar force loop
// (forces.h), the vector pass (forces_simd.h) and the measurements
// (measure.cc). A model is
//
//   ContactModel<Damping, Tangential, kRotation, kWeighted>
//
//   Damping     the normal law's damping form and the tangential damping it
//               implies: StudyViscous (the study's gamma terms) or
//               TsujiRestitution (restitution damping);
//   Tangential  Frictionless, or MindlinCoulomb<Limit>, a Mindlin spring
//               capped by Coulomb's limit, where Limit says how the cap is
//               taken: CoulombBranch (an if, for scalar code) or
//               CoulombSelect (selects, for vector lanes; the same bits);
//   kRotation   the surfaces' spin enters the tangential slip;
//   kWeighted   a clump's member contact is scaled by its weight.
//
// A scene's Features choose the model in one place, ModelFor below; the force
// kernels are instantiated per Features through visit_features. A new
// tangential law is one new Tangential type and one line of ModelFor.
//
// Everything is always inlined, for the reason contact_kernel.h gives: the
// vector pass is compiled for a wider ISA than the rest of the program.
#pragma once

#include <type_traits>
#include <utility>

#include "dem/contact_kernel.h"

namespace granlab {

#define GRANLAB_KERNEL [[gnu::always_inline]] static inline

// The effects of a scene that change the force loop's memory traffic or its
// arithmetic (docs/architecture.md, Pay only for what a scene asks).
struct Features {
  bool rotation = false;     // omega/torque exist and enter the kernel
  bool tangential = false;   // mu > 0: per-pair spring history
  bool tsuji = false;        // restitution damping instead of the study's gamma
  bool weighted = false;     // clumps: member contacts scaled by s.pair_w
  constexpr bool operator==(const Features&) const = default;
};

// Features as four bits, for the vector pass's entry (forces_args.h) and for
// visit_features.
constexpr unsigned feature_bits(Features f) {
  return (f.rotation ? 1u : 0u) | (f.tangential ? 2u : 0u) | (f.tsuji ? 4u : 0u) | (f.weighted ? 8u : 0u);
}
constexpr Features features_from_bits(unsigned b) {
  return Features{(b & 1u) != 0, (b & 2u) != 0, (b & 4u) != 0, (b & 8u) != 0};
}
inline constexpr unsigned kFeatureCombinations = 16;

// Calls fn.template operator()<F>() for the Features F with these bits: the
// one dispatch from a runtime choice to a compiled model. The vector pass
// calls the bits form, so that its translation unit evaluates no inline
// function at run time that another one could share (contact_kernel.h).
template <class Fn, unsigned... kBits>
decltype(auto) visit_feature_bits_impl(unsigned bits, Fn&& fn, std::integer_sequence<unsigned, kBits...>) {
  using R = decltype(fn.template operator()<features_from_bits(0)>());
  if constexpr (std::is_void_v<R>) {
    ((bits == kBits ? (fn.template operator()<features_from_bits(kBits)>(), true) : false) || ...);
  } else {
    R r{};
    ((bits == kBits ? (r = fn.template operator()<features_from_bits(kBits)>(), true) : false) || ...);
    return r;
  }
}
template <class Fn>
decltype(auto) visit_feature_bits(unsigned bits, Fn&& fn) {
  return visit_feature_bits_impl(bits, std::forward<Fn>(fn),
                                 std::make_integer_sequence<unsigned, kFeatureCombinations>{});
}
template <class Fn>
decltype(auto) visit_features(Features f, Fn&& fn) {
  return visit_feature_bits(feature_bits(f), std::forward<Fn>(fn));
}

// What a force evaluation needs besides the pair: the law's constants and
// the step over which the spring advances (0: evaluate without advancing).
struct ContactLaw {
  ContactParams cp;
  double tsuji_tangential_ratio = 1.0;  // eta_s / eta_n
};

// The damping forms. `eta` is the pair's Tsuji coefficient (unused by the
// study's form); `q` = xi^(1/4) is computed by the normal law for the
// tangential damping of Tsuji's form.
struct StudyViscous {
  static constexpr bool kTsuji = false;
  GRANLAB_KERNEL double normal(const ContactLaw& l, double sq, double xi, double xidot, double, double&) {
    return normal_force_study(sq, xi, xidot, l.cp.kn, l.cp.gamma_n);
  }
  GRANLAB_KERNEL double tangential_damping(const ContactLaw& l, double sq, double, double, double xsdot) {
    return tangential_damping_study(sq, l.cp.gamma_s, xsdot);
  }
};
struct TsujiRestitution {
  static constexpr bool kTsuji = true;
  GRANLAB_KERNEL double normal(const ContactLaw& l, double sq, double xi, double xidot, double eta, double& q) {
    q = tsuji_q(xi);
    return normal_force_tsuji(sq, xi, q, xidot, eta, l.cp.kn);
  }
  GRANLAB_KERNEL double tangential_damping(const ContactLaw& l, double, double q, double eta, double xsdot) {
    return tangential_damping_tsuji(l.tsuji_tangential_ratio, eta, q, xsdot);
  }
};

// How the Coulomb cap is taken.
struct CoulombBranch {
  GRANLAB_KERNEL double cap(double& xs, double xsdot, double dt, double sq, double damp, double fn, double ks,
                            double mu) {
    return tangential_force(xs, xsdot, dt, sq, damp, fn, ks, mu);
  }
};
struct CoulombSelect {
  GRANLAB_KERNEL double cap(double& xs, double xsdot, double dt, double sq, double damp, double fn, double ks,
                            double mu) {
    return tangential_force_select(xs, xsdot, dt, sq, damp, fn, ks, mu);
  }
};

// The tangential laws.
struct Frictionless {
  static constexpr bool kHistory = false;
};
template <class Limit>
struct MindlinCoulomb {
  static constexpr bool kHistory = true;
  GRANLAB_KERNEL double force(const ContactLaw& l, double& xs, double xsdot, double dt, double sq, double damp,
                              double fn) {
    return Limit::cap(xs, xsdot, dt, sq, damp, fn, l.cp.ks, l.cp.mu);
  }
};

// One contact's geometry and kinematics: n = (nx, ny) from i to j, overlap
// xi, sq = sqrt(xi R_eff), (dvx, dvy) = v_j - v_i, spin = R_i omega_i +
// R_j omega_j (rotation only).
struct ContactKinematics {
  double nx, ny, xi, sq, dvx, dvy, spin;
};

// The force on j (fx, fy; i gets the opposite), its signed tangential
// magnitude f (F_s on j = -f t; torques f R) and the normal magnitude fn,
// the last unweighted.
struct PairForce {
  double fx, fy, f, fn;
};

template <class Damping, class Tangential, bool kRotation, bool kWeighted>
struct ContactModel {
  using damping = Damping;
  using tangential = Tangential;
  static constexpr bool kRotates = kRotation;
  static constexpr bool kWeights = kWeighted;
  static constexpr bool kHistory = Tangential::kHistory;

  // Advances the spring `xs` (tangential laws with history) by the slip over
  // dt. `eta` is the pair's Tsuji coefficient, `wk` its clump weight.
  GRANLAB_KERNEL PairForce evaluate(const ContactLaw& l, double dt, const ContactKinematics& c,
                                    [[maybe_unused]] double& xs, double eta, [[maybe_unused]] double wk) {
    const double xidot = -(c.dvx * c.nx + c.dvy * c.ny);
    [[maybe_unused]] double q = 0.0;
    const double fn = Damping::normal(l, c.sq, c.xi, xidot, eta, q);
    PairForce out{fn * c.nx, fn * c.ny, 0.0, fn};
    if constexpr (kWeighted) {
      out.fx *= wk;
      out.fy *= wk;
    }
    if constexpr (kHistory) {
      const double tx = -c.ny, ty = c.nx;
      double xsdot = c.dvx * tx + c.dvy * ty;
      if constexpr (kRotation) xsdot -= c.spin;
      const double damp = Damping::tangential_damping(l, c.sq, q, eta, xsdot);
      out.f = Tangential::force(l, xs, xsdot, dt, c.sq, damp, fn);
      if constexpr (kWeighted) out.f *= wk;
      out.fx -= out.f * tx;
      out.fy -= out.f * ty;
    }
    return out;
  }
};

// The one place where a scene's Features become a model. `Limit` is the
// caller's way of taking the Coulomb cap.
template <Features F, class Limit = CoulombBranch>
using ModelFor = ContactModel<std::conditional_t<F.tsuji, TsujiRestitution, StudyViscous>,
                              std::conditional_t<F.tangential, MindlinCoulomb<Limit>, Frictionless>, F.rotation,
                              F.weighted>;

#undef GRANLAB_KERNEL

}  // namespace granlab
