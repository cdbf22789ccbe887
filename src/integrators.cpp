#include "granula/integrate/integrators.hpp"

#include "granula/core/error.hpp"

namespace granula::integrate {

Scheme parse_scheme(const std::string& n) {
  if (n == "rk2" || n == "rk2_midpoint" || n == "midpoint") return Scheme::RK2;
  if (n == "verlet" || n == "velocity_verlet") return Scheme::Verlet;
  if (n == "rk4") return Scheme::RK4;
  throw InputError("unknown integrator '" + n + "' (rk2 | verlet | rk4)");
}
const char* scheme_name(Scheme s) {
  switch (s) {
    case Scheme::RK2: return "rk2";
    case Scheme::Verlet: return "verlet";
    case Scheme::RK4: return "rk4";
  }
  return "?";
}
int force_evaluations(Scheme s) { return s == Scheme::RK4 ? 4 : (s == Scheme::RK2 ? 2 : 1); }

namespace {

template <int D>
struct Deriv {
  const particles::Store<D>& s;
  const BodyTerms<D>& b;
  Vec<D> dv(std::size_t i) const {
    return s.f[i] * s.inv_mass[i] + b.gravity - b.eta[s.material[i]] * s.v[i];
  }
  Ang<D> dw(std::size_t i) const {
    return s.tq[i] * s.inv_inertia[i] - b.eta[s.material[i]] * s.w[i];
  }
};

template <int D>
void rk2(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h) {
  const std::size_t n = s.n_owned;
  s.x0.resize(n);
  s.v0.resize(n);
  s.w0.resize(n);
  const Deriv<D> d{s, b};
  rhs.forces(t);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec<D> a = d.dv(i);
    s.x0[i] = s.x[i];
    s.v0[i] = s.v[i];
    s.x[i] = s.x0[i] + (0.5 * h) * s.v0[i];
    s.v[i] = s.v0[i] + (0.5 * h) * a;
    if (b.rotation) {
      const Ang<D> al = d.dw(i);
      s.w0[i] = s.w[i];
      s.w[i] = s.w0[i] + (0.5 * h) * al;
    }
  }
  rhs.forces(t + 0.5 * h);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec<D> a = d.dv(i);
    s.x[i] = s.x0[i] + h * s.v[i];
    s.v[i] = s.v0[i] + h * a;
    if (b.rotation) s.w[i] = s.w0[i] + h * d.dw(i);
  }
}

/// Velocity Verlet. The artificial viscosity is linear in the velocity, so the second half
/// kick treats it implicitly (trapezoidal): the decay exp(-eta t) is then second order too.
/// Velocity-dependent contact forces (dashpot, friction) see the half-step velocity.
template <int D>
void verlet(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h) {
  const std::size_t n = s.n_owned;
  const Deriv<D> d{s, b};
  for (std::size_t i = 0; i < n; ++i) {
    s.v[i] += (0.5 * h) * d.dv(i);
    if (b.rotation) s.w[i] += (0.5 * h) * d.dw(i);
    s.x[i] += h * s.v[i];
  }
  rhs.forces(t + h);
  for (std::size_t i = 0; i < n; ++i) {
    const Real damp = 1 / (1 + 0.5 * h * b.eta[s.material[i]]);
    s.v[i] = (s.v[i] + (0.5 * h) * (s.f[i] * s.inv_mass[i] + b.gravity)) * damp;
    if (b.rotation) s.w[i] = (s.w[i] + (0.5 * h) * (s.tq[i] * s.inv_inertia[i])) * damp;
  }
}

template <int D>
void rk4(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h) {
  const std::size_t n = s.n_owned;
  s.x0.resize(n);
  s.v0.resize(n);
  s.w0.resize(n);
  s.sum_x.resize(n);
  s.sum_v.resize(n);
  s.sum_w.resize(n);
  const Deriv<D> d{s, b};
  for (std::size_t i = 0; i < n; ++i) {
    s.x0[i] = s.x[i];
    s.v0[i] = s.v[i];
    s.w0[i] = s.w[i];
  }
  const Real c[4] = {0.5 * h, 0.5 * h, h, 0};
  const Real wgt[4] = {1, 2, 2, 1};
  const Real ts[4] = {t, t + 0.5 * h, t + 0.5 * h, t + h};
  for (int k = 0; k < 4; ++k) {
    rhs.forces(ts[k]);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec<D> kx = s.v[i];
      const Vec<D> kv = d.dv(i);
      if (k == 0) {
        s.sum_x[i] = kx;
        s.sum_v[i] = kv;
      } else {
        s.sum_x[i] += wgt[k] * kx;
        s.sum_v[i] += wgt[k] * kv;
      }
      Ang<D> kw = Ang<D>::Zero();
      if (b.rotation) {
        kw = d.dw(i);
        if (k == 0) s.sum_w[i] = kw; else s.sum_w[i] += wgt[k] * kw;
      }
      if (k < 3) {
        s.x[i] = s.x0[i] + c[k] * kx;
        s.v[i] = s.v0[i] + c[k] * kv;
        if (b.rotation) s.w[i] = s.w0[i] + c[k] * kw;
      } else {
        s.x[i] = s.x0[i] + (h / 6) * s.sum_x[i];
        s.v[i] = s.v0[i] + (h / 6) * s.sum_v[i];
        if (b.rotation) s.w[i] = s.w0[i] + (h / 6) * s.sum_w[i];
      }
    }
  }
}

}  // namespace

template <int D>
void step(Scheme scheme, particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real dt) {
  switch (scheme) {
    case Scheme::RK2: rk2(s, rhs, b, t, dt); break;
    case Scheme::Verlet: verlet(s, rhs, b, t, dt); break;
    case Scheme::RK4: rk4(s, rhs, b, t, dt); break;
  }
}

template <int D>
void prime(Scheme scheme, Rhs<D>& rhs, Real t) {
  if (scheme == Scheme::Verlet) rhs.forces(t);
}

template void step<2>(Scheme, particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real);
template void step<3>(Scheme, particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real);
template void prime<2>(Scheme, Rhs<2>&, Real);
template void prime<3>(Scheme, Rhs<3>&, Real);

}  // namespace granula::integrate
