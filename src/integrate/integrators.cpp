#include "granula/integrate/integrators.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

#include "avx512_passes.hpp"
#include "granula/core/error.hpp"
#include "granula/core/simd.hpp"
#include "passes.hpp"

namespace granula::integrate {

namespace {

/// The store's arrays as raw pointers, and the body terms of the equations of motion. Taken
/// after each force evaluation (it may grow f, tq and the ghosts): through the Store's vectors
/// the compiler reloads each array's address after every store; these it keeps in registers.
/// kVisc false: no material has a viscosity (eta = 0), and its terms are left out (the same
/// values in a finite state: F/m + g - 0 u is F/m + g, whose sign of zero cannot be -0 where F
/// comes from the integer force sums; an infinite u, a blow-up either way, gave NaN for inf).
template <int D, bool kVisc = true>
struct View {
  Vec<D>* x;
  Vec<D>* v;
  Ang<D>* w;
  Vec<D>* x0;
  Vec<D>* v0;
  Ang<D>* w0;
  Vec<D>* sum_v;
  Ang<D>* sum_w;
  const Vec<D>* f;
  const Ang<D>* tq;
  const Real* im;
  const Real* ii;
  const int* mat;
  const Real* eta;
  Vec<D> g;
  View(particles::Store<D>& s, const BodyTerms<D>& b)
      : x(s.x.data()),
        v(s.v.data()),
        w(s.w.data()),
        x0(s.x0.data()),
        v0(s.v0.data()),
        w0(s.w0.data()),
        sum_v(s.sum_v.data()),
        sum_w(s.sum_w.data()),
        f(s.f.data()),
        tq(s.tq.data()),
        im(s.inv_mass.data()),
        ii(s.inv_inertia.data()),
        mat(s.material.data()),
        eta(b.eta.data()),
        g(b.gravity) {}
  Vec<D> dv(std::size_t i) const {
    if constexpr (kVisc) return f[i] * im[i] + g - eta[mat[i]] * v[i];
    return f[i] * im[i] + g;
  }
  Ang<D> dw(std::size_t i) const {
    if constexpr (kVisc) return tq[i] * ii[i] - eta[mat[i]] * w[i];
    return tq[i] * ii[i];
  }
};

/// An array's first double (null where it is empty: tq without rotation).
template <class V>
Real* first(V& a) {
  return a.empty() ? nullptr : a.data()->data();
}

/// scan_pass's terms of one grain (the scalar loops after the last whole eight): |y|'s bits,
/// and |u|^2's.
inline std::int64_t abs_bits(Real y) {
  return std::bit_cast<std::int64_t>(y) & std::numeric_limits<std::int64_t>::max();
}
template <int D>
inline std::int64_t norm2_bits(const Vec<D>& u) {
  Real q = u(0) * u(0) + u(1) * u(1);
  if constexpr (D == 3) q = q + u(2) * u(2);
  return std::bit_cast<std::int64_t>(q);
}

/// The AVX-512 passes' state over one step (rk2_of, verlet_of): whether they run (on), the
/// arrays, gravity's patterns, the grains they take (8 blocks; the scalar loops take the rest,
/// from start) and the maxima so far, with the scalar loops' grains added one at a time.
template <int D>
struct FastStep {
  bool on = false;
  bool built = false;  ///< x_build is of this store (the displacement is formed)
  std::size_t blocks = 0, start = 0;
  std::int64_t big = 0, vm = 0, dm = 0;
  Real gpat[8 * D] = {};
  std::uint8_t smask[3] = {0, 0, 0};  ///< per vector c, the lanes of periodic components (BodyTerms::snap_axis)
  avx512::StepArrays arr{};
  FastStep(particles::Store<D>& s, const BodyTerms<D>& b, bool can, const StepMaxima* maxima) {
    const std::size_t n = s.n_owned;
    on = can && maxima && n > 0 && simd::supported(b.isa) == simd::Isa::Avx512;
    built = s.x_build.size() == n;
    if (!on) return;
    for (int q = 0; q < 8 * D; ++q) gpat[q] = b.gravity(q % D);
    for (int c = 0; c < D; ++c)  // lane q of vector c holds component (8 c + q) % D
      for (int q = 0; q < 8; ++q)
        if (b.snap_axis[static_cast<std::size_t>((8 * c + q) % D)]) smask[c] |= static_cast<std::uint8_t>(1u << q);
    arr = avx512::StepArrays{s.x.data()->data(),
                             s.v.data()->data(),
                             s.w.data()->data(),
                             s.v0.data()->data(),
                             b.rotation ? s.w0.data()->data() : nullptr,
                             s.f.data()->data(),
                             first(s.tq),
                             s.inv_mass.data(),
                             s.inv_inertia.data(),
                             s.material.data(),
                             b.eta.data(),
                             nullptr,
                             built ? s.x_build.data()->data() : nullptr,
                             b.snap_magic,
                             smask};
    blocks = n / 8;
    start = 8 * blocks;
  }
  /// After a force evaluation (it may have grown f and tq).
  void reload(particles::Store<D>& s) {
    arr.f = s.f.data()->data();
    arr.tq = first(s.tq);
  }
  /// Grain i of the scalar loops: its x's terms, its v's and w's.
  void add_x(const particles::Store<D>& s, std::size_t i) {
    for (int c = 0; c < D; ++c) big = std::max(big, abs_bits(s.x[i](c)));
    if (built) dm = std::max(dm, norm2_bits<D>(s.x[i] - s.x_build[i].template cast<Real>()));
  }
  void add_vw(const particles::Store<D>& s, std::size_t i) {
    for (int c = 0; c < D; ++c) big = std::max(big, abs_bits(s.v[i](c)));
    for (int c = 0; c < kAngDim<D>; ++c) big = std::max(big, abs_bits(s.w[i](c)));
    vm = std::max(vm, norm2_bits<D>(s.v[i]));
  }
  void finish(StepMaxima* maxima) const {
    if (on)
      *maxima = StepMaxima{true, built, static_cast<std::uint64_t>(big), static_cast<std::uint64_t>(vm),
                           static_cast<std::uint64_t>(dm)};
  }
};

/// The midpoint rule; with ec, also the scaled max-norm difference to the Euler step
/// y0 + h f(y0) it contains: x: h (v_mid - v0), v: h (a_mid - a0), r w: r h (al_mid - al0).
/// kEc: with the error estimate (ec non-null); kClumps: with rigid bodies (b.bodies). Built
/// for each, so that the fixed step without clumps carries no test of either per grain.
template <int D, bool kEc, bool kClumps, bool kVisc>
Real rk2_of(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, const ErrorControl* ec,
            StepMaxima* maxima) {
  const std::size_t n = s.n_owned;
  s.x0.resize(s.size());  // ghosts too: their positions at t (Rhs::forces, step matching)
  s.v0.resize(n);
  s.w0.resize(n);
  if constexpr (kEc) {
    s.sum_v.resize(n);
    s.sum_w.resize(n);
  }
  // (members of rigid clumps follow their body: kClumps)
  const bool rot = b.rotation;
  const Real hh = 0.5 * h;
  rhs.forces(t, ForceCall{}.staged(true, false, 0, h));
  Real v2 = 0;  // the largest |v_mid|^2 (ForceCall::v2_owned)
  // The AVX-512 passes (fixed step, without clumps), which also form the new state's maxima.
  FastStep<D> fs(s, b, !kEc && !kClumps, maxima);
  if (fs.blocks > 0) avx512::rk2_first<D, kVisc>(fs.arr, s.x0.data()->data(), fs.blocks, fs.gpat, hh, rot, v2);
  const std::size_t start = fs.start;  // the first grain of the scalar loops
  {
    const View<D, kVisc> d(s, b);
    for (std::size_t i = start; i < n; ++i) {
      d.x0[i] = d.x[i];  // clump members too: their positions at t (Rhs::forces, step matching)
      if constexpr (kClumps)
        if (s.clump[i] >= 0) continue;
      const Vec<D> a = d.dv(i);
      if constexpr (kEc) d.sum_v[i] = a;
      d.v0[i] = d.v[i];
      d.x[i] = d.x0[i] + b.grid_step(hh * d.v0[i]);
      d.v[i] = d.v0[i] + hh * a;
      if constexpr (!kClumps) v2 = std::max(v2, d.v[i].squaredNorm());  // (not passed with bodies)
      if (rot) {
        const Ang<D> al = d.dw(i);
        if constexpr (kEc) d.sum_w[i] = al;
        d.w0[i] = d.w[i];
        d.w[i] = d.w0[i] + hh * al;
      }
    }
  }
  if constexpr (kClumps) b.bodies->rk2_half(s, b, h);
  for (std::size_t g = n; g < s.size(); ++g) s.x0[g] = s.x[g];  // the ghosts at t too, as their owners' x0
  // (with rigid bodies, their members' v are set after the loop: not known)
  rhs.forces(t + 0.5 * h, ForceCall{h, kClumps ? -1 : v2}.staged(false, true, h, h));
  const View<D, kVisc> d(s, b);
  Real err = 0;
  if (fs.blocks > 0) {
    fs.reload(s);
    avx512::rk2_second<D, kVisc>(fs.arr, s.x0.data()->data(), fs.blocks, fs.gpat, h, rot, fs.big, fs.vm, fs.dm);
  }
  for (std::size_t i = start; i < n; ++i) {
    if constexpr (kClumps)
      if (s.clump[i] >= 0) continue;
    const Vec<D> a = d.dv(i);
    if constexpr (kEc) {
      const Vec<D> ex = h * (d.v[i] - d.v0[i]), ev = h * (a - d.sum_v[i]);
      for (int c = 0; c < D; ++c) {
        const Real xn = d.x0[i](c) + h * d.v[i](c), vn = d.v0[i](c) + h * a(c);
        const Real sx = ec->atol + ec->rtol * std::max(std::abs(d.x0[i](c)), std::abs(xn));
        const Real sv = ec->atol + ec->rtol * std::max(std::abs(d.v0[i](c)), std::abs(vn));
        err = std::max({err, std::abs(ex(c)) / sx, std::abs(ev(c)) / sv});
      }
    }
    d.x[i] = d.x0[i] + b.grid_step(h * d.v[i]);
    d.v[i] = d.v0[i] + h * a;
    if (rot) {
      const Ang<D> al = d.dw(i);
      if constexpr (kEc) {
        const Real r = s.radius[i];
        const Ang<D> ew = (r * h) * (al - d.sum_w[i]);
        for (int c = 0; c < kAngDim<D>; ++c) {
          const Real sw = ec->atol + ec->rtol * r * std::max(std::abs(d.w0[i](c)), std::abs(d.w0[i](c) + h * al(c)));
          err = std::max(err, std::abs(ew(c)) / sw);
        }
      }
      d.w[i] = d.w0[i] + h * al;
    }
    // A non-finite state must never pass as a small error.
    if (kEc && !(d.x[i].allFinite() && d.v[i].allFinite())) err = std::numeric_limits<Real>::infinity();
    if (fs.on) {
      fs.add_x(s, i);
      fs.add_vw(s, i);
    }
  }
  fs.finish(maxima);
  if constexpr (kClumps) err = std::max(err, b.bodies->rk2_full(s, b, h, ec));
  return err;
}

/// Does any material have a viscosity (View's kVisc)?
template <int D>
bool viscous(const BodyTerms<D>& b) {
  return std::any_of(b.eta.begin(), b.eta.end(), [](Real e) { return e != 0; });
}

}  // namespace

namespace passes {

template <int D>
Real rk2(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, const ErrorControl* ec,
         StepMaxima* maxima) {
  if (b.bodies)
    return ec ? rk2_of<D, true, true, true>(s, rhs, b, t, h, ec, maxima)
              : rk2_of<D, false, true, true>(s, rhs, b, t, h, ec, maxima);
  if (viscous(b))
    return ec ? rk2_of<D, true, false, true>(s, rhs, b, t, h, ec, maxima)
              : rk2_of<D, false, false, true>(s, rhs, b, t, h, ec, maxima);
  return ec ? rk2_of<D, true, false, false>(s, rhs, b, t, h, ec, maxima)
            : rk2_of<D, false, false, false>(s, rhs, b, t, h, ec, maxima);
}

/// Velocity Verlet. The artificial viscosity is linear in the velocity, so the second half
/// kick treats it implicitly (trapezoidal): the decay exp(-eta t) is then second order too.
/// Velocity-dependent contact forces (dashpot, friction) see the velocity predicted at the
/// new time, v_{n+1/2} + (h/2) a_n (second order; the half-step velocity alone, as most DEM
/// codes use, lags by h/2 and makes the dashpot's restitution first order). The springs of
/// the contact history (a tangential spring, EPSD's rolling spring) integrate the half-step
/// velocities v0, w0 instead, as the positions do (contact::ForceInput::v_half): adding h times
/// the predicted slip made them first order and damped a sticking contact. Members of rigid
/// clumps see their body's half-step velocity.
template <int D, bool kClumps, bool kVisc>
void verlet_of(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, StepMaxima* maxima) {
  const std::size_t n = s.n_owned;
  // Sized with the ghosts: the force call's ghost refresh may fill theirs (contact::
  // ForceInput::v_half), and it must not move the arrays the passes below hold pointers into.
  s.v0.resize(s.size());
  if (b.rotation) s.w0.resize(s.size());
  const bool rot = b.rotation;
  const Real hh = 0.5 * h;
  Real v2 = 0;  // the largest |predicted v|^2 (ForceCall::v2_owned)
  // The AVX-512 passes (without clumps), which also form the state's maxima; w0 is written
  // only with rotation, so without it w stays as it is.
  FastStep<D> fs(s, b, !kClumps, maxima);
  if (fs.blocks > 0) avx512::verlet_first<D, kVisc>(fs.arr, fs.blocks, fs.gpat, hh, h, rot, v2, fs.big, fs.dm);
  const std::size_t start = fs.start;  // the first grain of the scalar loops
  {
    const View<D, kVisc> d(s, b);
    for (std::size_t i = start; i < n; ++i) {
      if constexpr (kClumps)
        if (s.clump[i] >= 0) continue;
      const Vec<D> a = hh * d.dv(i);
      d.v0[i] = d.v[i] + a;                                             // v_{n+1/2}
      d.v[i] = d.v0[i] + a;                                             // predicted v_{n+1}, for the forces only
      if constexpr (!kClumps) v2 = std::max(v2, d.v[i].squaredNorm());  // (not passed with bodies)
      if (rot) {
        const Ang<D> al = hh * d.dw(i);
        d.w0[i] = d.w[i] + al;
        d.w[i] = d.w0[i] + al;
      }
      d.x[i] += b.grid_step(h * d.v0[i]);
      if (fs.on) fs.add_x(s, i);
    }
  }
  if constexpr (kClumps) {
    b.bodies->verlet_drift(s, b, h);
    // The members move with their body's half-step velocities: v0, w0 (the springs' velocities,
    // contact::ForceInput::v_half) are those.
    for (std::size_t i = 0; i < n; ++i)
      if (s.clump[i] >= 0) {
        s.v0[i] = s.v[i];
        if (rot) s.w0[i] = s.w[i];
      }
  }
  rhs.forces(t + h, ForceCall{h, kClumps ? -1 : v2}.staged(true, true, h, h));
  if constexpr (kClumps) b.bodies->verlet_kick(s, b, h);
  // The implicit damping factor per material (the same bits as per grain, one division
  // each); the scratch keeps its capacity, so no step after the first allocates.
  static thread_local std::vector<Real> damp_of;
  damp_of.resize(b.eta.size());
  for (std::size_t m = 0; m < b.eta.size(); ++m) damp_of[m] = 1 / (1 + 0.5 * h * b.eta[m]);
  const View<D, kVisc> d(s, b);
  const Real* damp = damp_of.data();
  if (fs.blocks > 0) {
    fs.reload(s);
    fs.arr.damp = damp;
    avx512::verlet_second<D, kVisc>(fs.arr, fs.blocks, fs.gpat, hh, rot, fs.big, fs.vm);
  }
  for (std::size_t i = start; i < n; ++i) {
    if constexpr (kClumps)
      if (s.clump[i] >= 0) continue;
    if constexpr (kVisc) {
      const Real k = damp[d.mat[i]];
      d.v[i] = (d.v0[i] + hh * (d.f[i] * d.im[i] + d.g)) * k;
      if (rot) d.w[i] = (d.w0[i] + hh * (d.tq[i] * d.ii[i])) * k;
    } else {  // (the factor is 1 exactly)
      d.v[i] = d.v0[i] + hh * (d.f[i] * d.im[i] + d.g);
      if (rot) d.w[i] = d.w0[i] + hh * (d.tq[i] * d.ii[i]);
    }
    if (fs.on) fs.add_vw(s, i);
  }
  fs.finish(maxima);
}

template <int D>
void verlet(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, StepMaxima* maxima) {
  if (b.bodies)
    verlet_of<D, true, true>(s, rhs, b, t, h, maxima);
  else if (viscous(b))
    verlet_of<D, false, true>(s, rhs, b, t, h, maxima);
  else
    verlet_of<D, false, false>(s, rhs, b, t, h, maxima);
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
    rhs.forces(ts[k], ForceCall{}.staged(k == 0, k == 3, wgt[k] * (h / 6), h));
    if (clumps) b.bodies->rk4_stage(s, b, k, h);
    const View<D> d(s, b);  // (after the evaluation: it may grow f and tq)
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
        if (k == 0)
          s.sum_w[i] = kw;
        else
          s.sum_w[i] += wgt[k] * kw;
      }
      if (k < 3) {
        s.x[i] = s.x0[i] + b.grid_step(c[k] * kx);
        s.v[i] = s.v0[i] + c[k] * kv;
        if (b.rotation) s.w[i] = s.w0[i] + c[k] * kw;
      } else {
        s.x[i] = s.x0[i] + b.grid_step((h / 6) * s.sum_x[i]);
        s.v[i] = s.v0[i] + (h / 6) * s.sum_v[i];
        if (b.rotation) s.w[i] = s.w0[i] + (h / 6) * s.sum_w[i];
      }
    }
  }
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

template Real rk2<2>(particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real, const ErrorControl*, StepMaxima*);
template Real rk2<3>(particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real, const ErrorControl*, StepMaxima*);
template void verlet<2>(particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real, StepMaxima*);
template void verlet<3>(particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real, StepMaxima*);
template void rk4<2>(particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real);
template void rk4<3>(particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real);
template void restore<2>(particles::Store<2>&, const BodyTerms<2>&);
template void restore<3>(particles::Store<3>&, const BodyTerms<3>&);

}  // namespace passes
}  // namespace granula::integrate
