#include "granula/integrate/integrators.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "granula/core/error.hpp"

namespace granula::integrate {

Scheme parse_scheme(const std::string& n) {
  if (n == "rk2" || n == "rk2_midpoint" || n == "midpoint") return Scheme::RK2;
  if (n == "verlet" || n == "velocity_verlet") return Scheme::Verlet;
  if (n == "rk4") return Scheme::RK4;
  if (n == "rk2_adaptive") return Scheme::RK2Adaptive;
  throw InputError("unknown integrator '" + n + "' (rk2 | verlet | rk4 | rk2_adaptive)");
}
const char* scheme_name(Scheme s) {
  switch (s) {
    case Scheme::RK2: return "rk2";
    case Scheme::Verlet: return "verlet";
    case Scheme::RK4: return "rk4";
    case Scheme::RK2Adaptive: return "rk2_adaptive";
  }
  return "?";
}
int force_evaluations(Scheme s) { return s == Scheme::RK4 ? 4 : (s == Scheme::Verlet ? 1 : 2); }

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

/// The midpoint rule without error control and without clumps (the common fixed step): the
/// same operations in the same order as rk2 below, on raw pointers, so that the compiler keeps
/// the arrays' addresses in registers instead of reloading them after every store.
template <int D>
void rk2_plain(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h) {
  const std::size_t n = s.n_owned;
  s.x0.resize(s.size());  // ghosts too: their positions at t (Rhs::forces, step matching)
  s.v0.resize(n);
  s.w0.resize(n);
  const Vec<D> g = b.gravity;
  const Real* __restrict eta = b.eta.data();
  const int* __restrict mat = s.material.data();
  const Real* __restrict im = s.inv_mass.data();
  const Real* __restrict ii = s.inv_inertia.data();
  const bool rot = b.rotation;
  const Real hh = 0.5 * h;
  rhs.forces(t);
  {
    Vec<D>* __restrict X = s.x.data();
    Vec<D>* __restrict V = s.v.data();
    Ang<D>* __restrict W = s.w.data();
    Vec<D>* __restrict X0 = s.x0.data();
    Vec<D>* __restrict V0 = s.v0.data();
    Ang<D>* __restrict W0 = s.w0.data();
    const Vec<D>* __restrict F = s.f.data();
    const Ang<D>* __restrict T = s.tq.data();
    for (std::size_t i = 0; i < n; ++i) {
      const Real e = eta[mat[i]];
      X0[i] = X[i];
      const Vec<D> a = F[i] * im[i] + g - e * V[i];
      V0[i] = V[i];
      X[i] = X0[i] + hh * V0[i];
      V[i] = V0[i] + hh * a;
      if (rot) {
        const Ang<D> al = T[i] * ii[i] - e * W[i];
        W0[i] = W[i];
        W[i] = W0[i] + hh * al;
      }
    }
    for (std::size_t k = n; k < s.size(); ++k) X0[k] = X[k];  // the ghosts at t too, as their owners' x0
  }
  rhs.forces(t + 0.5 * h, h);
  Vec<D>* __restrict X = s.x.data();
  Vec<D>* __restrict V = s.v.data();
  Ang<D>* __restrict W = s.w.data();
  const Vec<D>* __restrict X0 = s.x0.data();
  const Vec<D>* __restrict V0 = s.v0.data();
  const Ang<D>* __restrict W0 = s.w0.data();
  const Vec<D>* __restrict F = s.f.data();
  const Ang<D>* __restrict T = s.tq.data();
  for (std::size_t i = 0; i < n; ++i) {
    const Real e = eta[mat[i]];
    const Vec<D> a = F[i] * im[i] + g - e * V[i];
    X[i] = X0[i] + h * V[i];
    V[i] = V0[i] + h * a;
    if (rot) {
      const Ang<D> al = T[i] * ii[i] - e * W[i];
      W[i] = W0[i] + h * al;
    }
  }
}

/// The midpoint rule; with ec, also the scaled max-norm difference to the Euler step
/// y0 + h f(y0) it contains: x: h (v_mid - v0), v: h (a_mid - a0), r w: r h (al_mid - al0).
template <int D>
Real rk2(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h,
         const ErrorControl* ec = nullptr) {
  const std::size_t n = s.n_owned;
  s.x0.resize(s.size());  // ghosts too: their positions at t (Rhs::forces, step matching)
  s.v0.resize(n);
  s.w0.resize(n);
  const Deriv<D> d{s, b};
  if (ec) {
    s.sum_v.resize(n);
    s.sum_w.resize(n);
  }
  const bool clumps = b.bodies != nullptr;  // members of rigid clumps follow their body
  rhs.forces(t);
  for (std::size_t i = 0; i < n; ++i) {
    s.x0[i] = s.x[i];  // clump members too: their positions at t (Rhs::forces, step matching)
    if (clumps && s.clump[i] >= 0) continue;
    const Vec<D> a = d.dv(i);
    if (ec) s.sum_v[i] = a;
    s.v0[i] = s.v[i];
    s.x[i] = s.x0[i] + (0.5 * h) * s.v0[i];
    s.v[i] = s.v0[i] + (0.5 * h) * a;
    if (b.rotation) {
      const Ang<D> al = d.dw(i);
      if (ec) s.sum_w[i] = al;
      s.w0[i] = s.w[i];
      s.w[i] = s.w0[i] + (0.5 * h) * al;
    }
  }
  if (clumps) b.bodies->rk2_half(s, b, h);
  for (std::size_t g = n; g < s.size(); ++g) s.x0[g] = s.x[g];  // the ghosts at t too, as their owners' x0
  rhs.forces(t + 0.5 * h, h);
  Real err = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (clumps && s.clump[i] >= 0) continue;
    const Vec<D> a = d.dv(i);
    if (ec) {
      const Vec<D> ex = h * (s.v[i] - s.v0[i]), ev = h * (a - s.sum_v[i]);
      for (int c = 0; c < D; ++c) {
        const Real xn = s.x0[i](c) + h * s.v[i](c), vn = s.v0[i](c) + h * a(c);
        const Real sx = ec->atol + ec->rtol * std::max(std::abs(s.x0[i](c)), std::abs(xn));
        const Real sv = ec->atol + ec->rtol * std::max(std::abs(s.v0[i](c)), std::abs(vn));
        err = std::max({err, std::abs(ex(c)) / sx, std::abs(ev(c)) / sv});
      }
    }
    s.x[i] = s.x0[i] + h * s.v[i];
    s.v[i] = s.v0[i] + h * a;
    if (b.rotation) {
      const Ang<D> al = d.dw(i);
      if (ec) {
        const Real r = s.radius[i];
        const Ang<D> ew = (r * h) * (al - s.sum_w[i]);
        for (int c = 0; c < kAngDim<D>; ++c) {
          const Real sw = ec->atol + ec->rtol * r * std::max(std::abs(s.w0[i](c)), std::abs(s.w0[i](c) + h * al(c)));
          err = std::max(err, std::abs(ew(c)) / sw);
        }
      }
      s.w[i] = s.w0[i] + h * al;
    }
    // A non-finite state must never pass as a small error.
    if (ec && !(s.x[i].allFinite() && s.v[i].allFinite())) err = std::numeric_limits<Real>::infinity();
  }
  if (clumps) err = std::max(err, b.bodies->rk2_full(s, b, h, ec));
  return err;
}

/// Velocity Verlet. The artificial viscosity is linear in the velocity, so the second half
/// kick treats it implicitly (trapezoidal): the decay exp(-eta t) is then second order too.
/// Velocity-dependent contact forces (dashpot, friction) see the velocity predicted at the
/// new time, v_{n+1/2} + (h/2) a_n (second order; the half-step velocity alone, as most DEM
/// codes use, lags by h/2 and makes the dashpot's restitution first order). Members of
/// rigid clumps see their body's half-step velocity.
template <int D>
void verlet(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h) {
  const std::size_t n = s.n_owned;
  s.v0.resize(n);
  if (b.rotation) s.w0.resize(n);
  const Deriv<D> d{s, b};
  const bool clumps = b.bodies != nullptr;
  for (std::size_t i = 0; i < n; ++i) {
    if (clumps && s.clump[i] >= 0) continue;
    const Vec<D> a = (0.5 * h) * d.dv(i);
    s.v0[i] = s.v[i] + a;  // v_{n+1/2}
    s.v[i] = s.v0[i] + a;  // predicted v_{n+1}, for the forces only
    if (b.rotation) {
      const Ang<D> al = (0.5 * h) * d.dw(i);
      s.w0[i] = s.w[i] + al;
      s.w[i] = s.w0[i] + al;
    }
    s.x[i] += h * s.v0[i];
  }
  if (clumps) b.bodies->verlet_drift(s, b, h);
  rhs.forces(t + h, h);
  if (clumps) b.bodies->verlet_kick(s, b, h);
  // The implicit damping factor per material (the same bits as per grain, one division
  // each); the scratch keeps its capacity, so no step after the first allocates.
  static thread_local std::vector<Real> damp_of;
  damp_of.resize(b.eta.size());
  for (std::size_t m = 0; m < b.eta.size(); ++m) damp_of[m] = 1 / (1 + 0.5 * h * b.eta[m]);
  for (std::size_t i = 0; i < n; ++i) {
    if (clumps && s.clump[i] >= 0) continue;
    const Real damp = damp_of[s.material[i]];
    s.v[i] = (s.v0[i] + (0.5 * h) * (s.f[i] * s.inv_mass[i] + b.gravity)) * damp;
    if (b.rotation) s.w[i] = (s.w0[i] + (0.5 * h) * (s.tq[i] * s.inv_inertia[i])) * damp;
  }
}

/// Velocity Verlet without clumps: verlet's operations in the same order on raw pointers
/// (rk2_plain).
template <int D>
void verlet_plain(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h) {
  const std::size_t n = s.n_owned;
  s.v0.resize(n);
  if (b.rotation) s.w0.resize(n);
  const Vec<D> g = b.gravity;
  const Real* __restrict eta = b.eta.data();
  const int* __restrict mat = s.material.data();
  const Real* __restrict im = s.inv_mass.data();
  const Real* __restrict ii = s.inv_inertia.data();
  const bool rot = b.rotation;
  const Real hh = 0.5 * h;
  {
    Vec<D>* __restrict X = s.x.data();
    Vec<D>* __restrict V = s.v.data();
    Ang<D>* __restrict W = s.w.data();
    Vec<D>* __restrict V0 = s.v0.data();
    Ang<D>* __restrict W0 = rot ? s.w0.data() : nullptr;
    const Vec<D>* __restrict F = s.f.data();
    const Ang<D>* __restrict T = s.tq.data();
    for (std::size_t i = 0; i < n; ++i) {
      const Real e = eta[mat[i]];
      const Vec<D> a = hh * (F[i] * im[i] + g - e * V[i]);
      V0[i] = V[i] + a;  // v_{n+1/2}
      V[i] = V0[i] + a;  // predicted v_{n+1}, for the forces only
      if (rot) {
        const Ang<D> al = hh * (T[i] * ii[i] - e * W[i]);
        W0[i] = W[i] + al;
        W[i] = W0[i] + al;
      }
      X[i] += h * V0[i];
    }
  }
  rhs.forces(t + h, h);
  static thread_local std::vector<Real> damp_of;
  damp_of.resize(b.eta.size());
  for (std::size_t m = 0; m < b.eta.size(); ++m) damp_of[m] = 1 / (1 + 0.5 * h * b.eta[m]);
  const Real* __restrict DF = damp_of.data();
  Vec<D>* __restrict V = s.v.data();
  Ang<D>* __restrict W = s.w.data();
  const Vec<D>* __restrict V0 = s.v0.data();
  const Ang<D>* __restrict W0 = rot ? s.w0.data() : nullptr;
  const Vec<D>* __restrict F = s.f.data();
  const Ang<D>* __restrict T = s.tq.data();
  for (std::size_t i = 0; i < n; ++i) {
    const Real damp = DF[mat[i]];
    V[i] = (V0[i] + hh * (F[i] * im[i] + g)) * damp;
    if (rot) W[i] = (W0[i] + hh * (T[i] * ii[i])) * damp;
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
  const bool clumps = b.bodies != nullptr;
  for (int k = 0; k < 4; ++k) {
    rhs.forces(ts[k]);
    if (clumps) b.bodies->rk4_stage(s, b, k, h);
    for (std::size_t i = 0; i < n; ++i) {
      if (clumps && s.clump[i] >= 0) continue;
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
    case Scheme::RK2:
    case Scheme::RK2Adaptive:
      if (b.bodies) rk2(s, rhs, b, t, dt);
      else rk2_plain(s, rhs, b, t, dt);
      break;
    case Scheme::Verlet:
      if (b.bodies) verlet(s, rhs, b, t, dt);
      else verlet_plain(s, rhs, b, t, dt);
      break;
    case Scheme::RK4: rk4(s, rhs, b, t, dt); break;
  }
}

template <int D>
void prime(Scheme scheme, Rhs<D>& rhs, Real t) {
  if (scheme == Scheme::Verlet) rhs.forces(t);
}

template <int D>
Real rk2_embedded(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real dt,
                  const ErrorControl& ec) {
  return rk2(s, rhs, b, t, dt, &ec);
}

template <int D>
void restore(particles::Store<D>& s, const BodyTerms<D>& b) {
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    if (b.bodies && s.clump[i] >= 0) continue;
    s.x[i] = s.x0[i];
    s.v[i] = s.v0[i];
    if (b.rotation) s.w[i] = s.w0[i];
  }
  if (b.bodies) b.bodies->restore(s);
}

template Real rk2_embedded<2>(particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real, const ErrorControl&);
template Real rk2_embedded<3>(particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real, const ErrorControl&);
template void restore<2>(particles::Store<2>&, const BodyTerms<2>&);
template void restore<3>(particles::Store<3>&, const BodyTerms<3>&);
template void step<2>(Scheme, particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real);
template void step<3>(Scheme, particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real);
template void prime<2>(Scheme, Rhs<2>&, Real);
template void prime<3>(Scheme, Rhs<3>&, Real);

}  // namespace granula::integrate
