// granula::contact — the registry of contact laws: the one place that lists them. The contact
// loop is built for every combination of the lists below (src/contact/force_loop_*.cpp), the
// case reader takes its choices from their names, and the rest of the program (the stiffest
// mode, the elastic energy, the fixed-point sums' reference force, step matching) asks the
// normal law in use through NormalLaw instead of testing its name.
//
// Adding a normal law: its struct in laws.hpp (name, force, stiffness, energy, damping,
// constant_stiffness), one entry in NormalLaws, a test (docs/architecture.md, "How to add
// things"). A friction law: its struct (name, enabled, scale, divisor, slips, rounding_floor,
// project, capped), one entry in FrictionLaws, a test.
// Depends on: core.
#pragma once
#include <string>
#include <vector>

#include "granula/contact/laws.hpp"
#include "granula/core/error.hpp"

namespace granula::contact {

template <class... T>
struct LawList {};

using NormalLaws = LawList<LinearSpring, HertzSpring, ConeSpring>;
using FrictionLaws = LawList<NoFriction, ExactFriction, RegularizedFriction, CappedFriction, SpringFriction>;

/// f.template operator()<T>() for each T of the list, in order.
template <class List, class Fn>
void for_each_law(Fn&& f) {
  [&]<class... T>(LawList<T...>) { (f.template operator()<T>(), ...); }(List{});
}

/// The names of a list's laws, in order.
template <class List>
std::vector<std::string> law_names() {
  std::vector<std::string> out;
  for_each_law<List>([&]<class T>() { out.emplace_back(T::name); });
  return out;
}

/// A normal law as the rest of the program sees it: its name and its functions of (k, delta).
struct NormalLaw {
  const char* name;
  Real (*force)(Real k, Real delta);
  Real (*stiffness)(Real k, Real delta);  ///< dF/d delta
  Real (*energy)(Real k, Real delta);     ///< the stored elastic energy (the integral of the force)
  bool constant_stiffness;                ///< a fixed contact frequency (step matching needs it)
  Real (*damping)(Real c, Real delta);    ///< the dashpot's coefficient from c = 2 zeta sqrt(k' m_eff)
  Real stiffness_scale;                   ///< k' / k: stiffness(1, 1)
};

/// The damping ratio zeta (ContactOptions' dashpot, c = 2 zeta sqrt(k' m_eff) times the law's
/// damping(c, delta)) whose normal impact rebounds with the restitution e, for this normal law
/// (src/contact/restitution.cpp). The linear law: the closed form -ln e / sqrt(pi^2 + ln^2 e).
/// A law whose dashpot scales as its stiffness (Hertz: c delta^(1/4), the dashpot of Tsuji et
/// al. 1992 that LIGGGHTS' hertz and EDEM use) has a restitution that does not depend on the
/// impact speed, and zeta is solved for it: bisection on the impact x'' = -F(x) - c(x) x' in
/// units where m_eff = k = v = 1 (RK4, 2e-4 of a unit time a step), to 1e-10 in e. e in (0, 1];
/// e = 1 gives 0. Throws InputError for e outside it.
Real zeta_for_restitution(const NormalLaw& law, Real e);

/// The normal law of that name; an unknown name is an InputError that lists the known ones.
inline const NormalLaw& normal_law(const std::string& name) {
  static const std::vector<NormalLaw> laws = [] {
    std::vector<NormalLaw> v;
    for_each_law<NormalLaws>([&]<class N>() {
      v.push_back(NormalLaw{N::name, &N::force, &N::stiffness, &N::energy, N::constant_stiffness, &N::damping,
                            N::stiffness(1, 1)});
    });
    return v;
  }();
  for (const NormalLaw& l : laws)
    if (name == l.name) return l;
  std::string known;
  for (const NormalLaw& l : laws) known += (known.empty() ? "" : " | ") + std::string(l.name);
  throw InputError("unknown normal law '" + name + "' (" + known + ")");
}

/// Checks that a friction law of that name exists (an InputError listing the known ones).
inline void friction_law(const std::string& name) {
  const std::vector<std::string> names = law_names<FrictionLaws>();
  std::string known;
  for (const std::string& n : names) {
    if (n == name) return;
    known += (known.empty() ? "" : " | ") + n;
  }
  throw InputError("unknown friction law '" + name + "' (" + known + ")");
}

}  // namespace granula::contact
