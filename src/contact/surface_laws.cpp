// Rolling resistance and cohesion (include/granula/contact/rolling_cohesion.hpp): the models the
// materials imply, the history kind EPSD needs, and JKR's closed forms.
#include <cmath>
#include <string>
#include <vector>

#include "granula/contact/history.hpp"
#include "granula/contact/rolling_cohesion.hpp"
#include "granula/core/error.hpp"

namespace granula::contact {

SurfaceModels surface_models(const std::vector<particles::Material>& m, const std::string& rolling) {
  SurfaceModels out;
  bool sjkr = false, jkr = false;
  for (const particles::Material& x : m) {
    if (x.rolling_friction > 0) out.rolling = rolling;
    sjkr |= x.cohesion_energy_density > 0;
    jkr |= x.surface_energy > 0;
  }
  if (sjkr && jkr)
    throw InputError(
        "materials give both cohesion_energy_density (simplified JKR) and surface_energy (JKR): one cohesion "
        "model a run");
  if (sjkr) out.cohesion = "sjkr";
  if (jkr) out.cohesion = "jkr";
  return out;
}

std::string history_kind(const ContactOptions& o, const std::vector<particles::Material>& m) {
  bool rolling = false, jkr = false;
  for (const particles::Material& x : m) {
    rolling |= x.rolling_friction > 0 && o.rolling == "epsd";
    jkr |= x.surface_energy > 0;
  }
  const bool spring = o.friction == "spring" || history_has(o.history, "spring");
  if (!rolling && !jkr) return o.history;
  std::string kind = spring ? "spring" : "";
  if (rolling) kind += std::string(kind.empty() ? "" : "+") + "rolling";
  if (jkr) kind += std::string(kind.empty() ? "" : "+") + "jkr";
  if (o.history != "none" && o.history != "spring" && o.history != kind)
    throw InputError("rolling = \"epsd\" and JKR keep their state in the contact history; it takes no other");
  return kind;
}

Real jkr_neck(Real es, Real R, Real w) { return -0.75 * std::cbrt(kPi * kPi * w * w * R / (es * es)); }

Real jkr_force(Real es, Real R, Real w, Real delta, Real* a_out) {
  // delta = a^2 / R - c sqrt(a), c = sqrt(2 pi w / E*): with s = sqrt(a), g(s) = s^4 - R c s -
  // R delta = 0. On the stable branch (s above s_n = (R c / 4)^(1/3), where g' = 4 s^3 - R c > 0)
  // g is increasing and convex, so Newton's iterates from a point where g >= 0 fall monotonically
  // onto the root: s0 = (R c)^(1/3) + (R max(delta, 0))^(1/4) is one ((a + b)^4 >= a^3 (a + b) + b^4).
  if (a_out) *a_out = 0;
  if (!(delta > jkr_neck(es, R, w))) return 0;
  const Real c = std::sqrt(2 * kPi * w / es);
  const Real rc = R * c;
  Real s = std::cbrt(rc) + std::sqrt(std::sqrt(R * std::max<Real>(delta, 0)));
  const Real sn = std::cbrt(0.25 * rc);
  for (int it = 0; it < 100; ++it) {
    const Real s3 = s * s * s;
    const Real g = s3 * s - rc * s - R * delta;
    const Real step = g / (4 * s3 - rc);
    const Real next = std::max(s - step, sn);
    if (!(next < s)) break;  // (monotone: no further progress is the root, to rounding)
    s = next;
  }
  const Real a = s * s, a3 = a * a * a;
  if (a_out) *a_out = a;
  return 4 * es * a3 / (3 * R) - std::sqrt(8 * kPi * w * es * a3);
}

}  // namespace granula::contact
