#include "granula/clumps/clumps.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <unordered_map>

namespace granula::clumps {

template <int D>
Ori<D> identity_orientation() {
  Ori<D> q = Ori<D>::Zero();
  if constexpr (D == 3) q(0) = 1;
  return q;
}

template <int D>
Mat<D> rotation(const Ori<D>& q) {
  if constexpr (D == 2) {
    const Real c = std::cos(q(0)), s = std::sin(q(0));
    Mat<D> R;
    R << c, -s, s, c;
    return R;
  } else {
    return Eigen::Quaterniond(q(0), q(1), q(2), q(3)).toRotationMatrix();
  }
}

template <int D>
Ori<D> orientation_of(const Mat<D>& R) {
  Ori<D> q;
  if constexpr (D == 2) {
    q(0) = std::atan2(R(1, 0), R(0, 0));
  } else {
    const Eigen::Quaterniond e(R);
    q << e.w(), e.x(), e.y(), e.z();
    q.normalize();
  }
  return q;
}

namespace {

/// dq/dt of the orientation for the world angular velocity w.
template <int D>
Ori<D> dq_dt(const Ori<D>& q, const Ang<D>& w) {
  Ori<D> d;
  if constexpr (D == 2) {
    d(0) = w(0);
  } else {
    const Eigen::Vector3d qv(q(1), q(2), q(3));
    const Eigen::Vector3d wv(w(0), w(1), w(2));
    const Eigen::Vector3d dv = q(0) * wv + wv.cross(qv);
    d << -wv.dot(qv), dv(0), dv(1), dv(2);
    d *= 0.5;
  }
  return d;
}

template <int D>
Ori<D> normalized(const Ori<D>& q) {
  if constexpr (D == 2)
    return q;
  else
    return q / q.norm();
}

}  // namespace

// ---------------------------------------------------------------------------------------

template <int D>
int System<D>::add_template(Template<D> t) {
  templates.push_back(std::move(t));
  return static_cast<int>(templates.size()) - 1;
}

template <int D>
Ang<D> System<D>::angular_momentum(std::size_t b) const {
  const Template<D>& t = templates[bodies.tmpl[b]];
  if constexpr (D == 2) {
    return t.inertia(0) * bodies.w[b];
  } else {
    const Mat<D> R = rotation<D>(bodies.q[b]);
    return R * t.inertia.cwiseProduct(R.transpose() * bodies.w[b]);
  }
}

template <int D>
void System<D>::sync_L() {
  for (std::size_t b = 0; b < bodies.size(); ++b) bodies.L[b] = angular_momentum(b);
}

template <int D>
void System<D>::sync_w() {
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    const Template<D>& t = templates[bodies.tmpl[b]];
    if constexpr (D == 2) {
      bodies.w[b] = bodies.L[b] / t.inertia(0);
    } else {
      const Mat<D> R = rotation<D>(bodies.q[b]);
      bodies.w[b] = R * (R.transpose() * bodies.L[b]).cwiseQuotient(t.inertia);
    }
  }
}

template <int D>
void System<D>::add(particles::Store<D>& s, Id id, int ti, const Vec<D>& x, const Ori<D>& q, const Vec<D>& v,
                    const Ang<D>& w) {
  const Template<D>& t = templates.at(ti);
  const Ori<D> qn = normalized<D>(q);
  const Mat<D> R = rotation<D>(qn);
  for (std::size_t m = 0; m < t.size(); ++m) {
    const Vec<D> r = R * t.offset[m];
    const Real mm = t.member_mass[m];
    s.push_back(id + static_cast<Id>(m), t.material, t.radius[m], 1 / mm,
                1 / (inertia_factor(D) * mm * t.radius[m] * t.radius[m]), x + r, v + cross<D>(w, r), w);
    s.clump.back() = id;
  }
  bodies.id.push_back(id);
  bodies.tmpl.push_back(ti);
  bodies.x.push_back(x);
  bodies.v.push_back(v);
  bodies.q.push_back(qn);
  bodies.w.push_back(w);
  bodies.L.push_back(Ang<D>::Zero());
  bodies.f.push_back(Vec<D>::Zero());
  bodies.tq.push_back(Ang<D>::Zero());
  bodies.flags.push_back(0);
  bodies.L.back() = angular_momentum(bodies.size() - 1);
}

template <int D>
Real System<D>::max_bound() const {
  Real b = 0;
  for (const auto& t : templates) b = std::max(b, t.bound);
  return b;
}

template <int D>
Real System<D>::max_extent() const {
  Real b = 0;
  for (const auto& t : templates) b = std::max(b, t.extent);
  return b;
}

template <int D>
void System<D>::pin_members(particles::Store<D>& s) const {
  std::unordered_map<Id, std::size_t> at;
  for (std::size_t b = 0; b < bodies.size(); ++b) at.emplace(bodies.id[b], b);
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    if (s.clump[i] < 0) continue;
    const auto it = at.find(s.clump[i]);
    if (it == at.end()) throw std::logic_error("clumps: a member ball without its body on this rank");
    s.x[i] = bodies.x[it->second];
  }
}

namespace {
template <class V>
using elem_of = typename std::decay_t<V>::value_type;
}

template <int D>
void System<D>::migrate(const parallel::Domain<D>& dom) {
  if (dom.size() == 1) return;
  std::size_t rec = 0;
  bodies.for_each_field([&](auto& vec) { rec += sizeof(elem_of<decltype(vec)>); });
  const std::size_t nd = (rec + sizeof(double) - 1) / sizeof(double);
  std::vector<double> out;
  std::vector<char> keep(bodies.size(), 1), buf(nd * sizeof(double));
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    if (dom.owns(bodies.x[b])) continue;
    keep[b] = 0;
    std::fill(buf.begin(), buf.end(), 0);
    char* p = buf.data();
    bodies.for_each_field([&](auto& vec) {
      std::memcpy(p, static_cast<const void*>(&vec[b]), sizeof(vec[b]));
      p += sizeof(vec[b]);
    });
    const std::size_t o = out.size();
    out.resize(o + nd);
    std::memcpy(out.data() + o, buf.data(), nd * sizeof(double));
  }
  remove(keep);
  const std::vector<double> all = dom.gather_all(out);  // collective, even with nothing to send
  for (std::size_t o = 0; o + nd <= all.size(); o += nd) {
    std::memcpy(buf.data(), all.data() + o, nd * sizeof(double));
    Vec<D> x;
    {  // the centre of mass: the third field
      const char* p = buf.data() + sizeof(Id) + sizeof(int);
      std::memcpy(static_cast<void*>(&x), p, sizeof(x));
    }
    if (!dom.owns(x)) continue;
    const char* p = buf.data();
    bodies.for_each_field([&](auto& vec) {
      vec.emplace_back();
      std::memcpy(static_cast<void*>(&vec.back()), p, sizeof(vec.back()));
      p += sizeof(vec.back());
    });
  }
}

template <int D>
void System<D>::remove(const std::vector<char>& keep) {
  std::size_t k = 0;
  const std::size_t n = bodies.size();
  for (std::size_t b = 0; b < n; ++b) {
    if (!keep[b]) continue;
    if (k != b) bodies.for_each_field([&](auto& vec) { vec[k] = vec[b]; });
    ++k;
  }
  bodies.for_each_field([&](auto& vec) { vec.resize(k); });
}

template <int D>
void System<D>::attach(particles::Store<D>& s) {
  std::unordered_map<Id, std::size_t> at;
  for (std::size_t b = 0; b < bodies.size(); ++b) at.emplace(bodies.id[b], b);
  struct M {
    std::size_t b;
    Id m;
    std::uint32_t i;
  };
  std::vector<M> mem;
  std::vector<std::size_t> count(bodies.size(), 0);
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    if (s.clump[i] < 0) continue;
    const auto it = at.find(s.clump[i]);
    if (it == at.end()) throw std::logic_error("clumps: a member ball without its body on this rank");
    mem.push_back(M{it->second, s.id[i] - s.clump[i], static_cast<std::uint32_t>(i)});
    ++count[it->second];
  }
  // Bodies whose members were all removed go too; a partial body is a bug.
  std::vector<char> keep(bodies.size(), 1);
  bool drop = false;
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    if (count[b] == templates[bodies.tmpl[b]].size()) continue;
    if (count[b] != 0) throw std::logic_error("clumps: body " + std::to_string(bodies.id[b]) + " lost some members");
    keep[b] = 0;
    drop = true;
  }
  if (drop) {
    std::vector<std::size_t> new_index(bodies.size(), 0);
    std::size_t k = 0;
    for (std::size_t b = 0; b < bodies.size(); ++b)
      if (keep[b]) new_index[b] = k++;
    for (auto& m : mem) m.b = new_index[m.b];
    remove(keep);
  }
  std::sort(mem.begin(), mem.end(), [](const M& a, const M& b) { return a.b != b.b ? a.b < b.b : a.m < b.m; });
  bodies.ms.assign(bodies.size() + 1, 0);
  bodies.mi.resize(mem.size());
  for (std::size_t k = 0; k < mem.size(); ++k) {
    bodies.mi[k] = mem[k].i;
    ++bodies.ms[mem[k].b + 1];
  }
  for (std::size_t b = 0; b < bodies.size(); ++b) bodies.ms[b + 1] += bodies.ms[b];
  bodies.rel.resize(mem.size());
  scatter(s);
}

template <int D>
void System<D>::scatter(particles::Store<D>& s) {
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    const Template<D>& t = templates[bodies.tmpl[b]];
    const Mat<D> R = rotation<D>(bodies.q[b]);
    const Vec<D> X = bodies.x[b], V = bodies.v[b];
    const Ang<D> W = bodies.w[b];
    for (std::uint32_t k = bodies.ms[b]; k < bodies.ms[b + 1]; ++k) {
      const Vec<D> r = R * t.offset[k - bodies.ms[b]];
      bodies.rel[k] = r;
      const std::uint32_t i = bodies.mi[k];
      s.x[i] = X + r;
      s.v[i] = V + cross<D>(W, r);
      s.w[i] = W;
    }
  }
}

template <int D>
void System<D>::gather(const particles::Store<D>& s, bool ball_torques) {
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    Vec<D> F = Vec<D>::Zero();
    Ang<D> T = Ang<D>::Zero();
    for (std::uint32_t k = bodies.ms[b]; k < bodies.ms[b + 1]; ++k) {
      const std::uint32_t i = bodies.mi[k];
      F += s.f[i];
      T += cross<D>(bodies.rel[k], s.f[i]);
      if (ball_torques) T += s.tq[i];
    }
    bodies.f[b] = F;
    bodies.tq[b] = T;
  }
}

template <int D>
Vec<D> System<D>::accel(std::size_t b, const integrate::BodyTerms<D>& t) const {
  const Template<D>& tp = templates[bodies.tmpl[b]];
  return bodies.f[b] * (1 / tp.mass) + t.gravity - t.eta[tp.material] * bodies.v[b];
}

template <int D>
Ang<D> System<D>::alpha(std::size_t b, const integrate::BodyTerms<D>& t) const {
  const Template<D>& tp = templates[bodies.tmpl[b]];
  const Real eta = t.eta[tp.material];
  if constexpr (D == 2) {
    return bodies.tq[b] / tp.inertia(0) - eta * bodies.w[b];
  } else {
    const Mat<D> R = rotation<D>(bodies.q[b]);
    const Ang<D> wb = R.transpose() * bodies.w[b];
    const Ang<D> Tb = R.transpose() * bodies.tq[b];
    const Ang<D> dwb = (Tb - wb.cross(tp.inertia.cwiseProduct(wb))).cwiseQuotient(tp.inertia);
    return R * dwb - eta * bodies.w[b];
  }
}

template <int D>
void System<D>::save_start() {
  bodies.x0 = bodies.x;
  bodies.v0 = bodies.v;
  bodies.q0 = bodies.q;
  bodies.w0 = bodies.w;
}

template <int D>
void System<D>::rk2_half(particles::Store<D>& s, const integrate::BodyTerms<D>& t, Real h) {
  gather(s, t.rotation);
  save_start();
  const std::size_t n = bodies.size();
  bodies.sv.resize(n);
  bodies.sw.resize(n);
  for (std::size_t b = 0; b < n; ++b) {
    const Vec<D> a = accel(b, t);
    const Ang<D> al = alpha(b, t);
    const Ori<D> dq = dq_dt<D>(bodies.q[b], bodies.w[b]);
    bodies.sv[b] = a;
    bodies.sw[b] = al;
    bodies.x[b] = bodies.x0[b] + (0.5 * h) * bodies.v0[b];
    bodies.v[b] = bodies.v0[b] + (0.5 * h) * a;
    bodies.q[b] = normalized<D>(bodies.q0[b] + (0.5 * h) * dq);
    bodies.w[b] = bodies.w0[b] + (0.5 * h) * al;
  }
  scatter(s);
}

template <int D>
Real System<D>::rk2_full(particles::Store<D>& s, const integrate::BodyTerms<D>& t, Real h,
                         const integrate::ErrorControl* ec) {
  gather(s, t.rotation);
  Real err = 0;
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    const Vec<D> a = accel(b, t);
    const Ang<D> al = alpha(b, t);
    const Ori<D> dq = dq_dt<D>(bodies.q[b], bodies.w[b]);
    if (ec) {  // as for balls: x, v and the rim speed extent |w|
      const Real ext = templates[bodies.tmpl[b]].extent;
      const Vec<D> ex = h * (bodies.v[b] - bodies.v0[b]), ev = h * (a - bodies.sv[b]);
      const Ang<D> ew = (ext * h) * (al - bodies.sw[b]);
      for (int c = 0; c < D; ++c) {
        const Real sx = ec->atol + ec->rtol * std::abs(bodies.x0[b](c));
        const Real sv = ec->atol + ec->rtol * std::abs(bodies.v0[b](c));
        err = std::max({err, std::abs(ex(c)) / sx, std::abs(ev(c)) / sv});
      }
      for (int c = 0; c < kAngDim<D>; ++c)
        err = std::max(err, std::abs(ew(c)) / (ec->atol + ec->rtol * ext * std::abs(bodies.w0[b](c))));
    }
    bodies.x[b] = bodies.x0[b] + h * bodies.v[b];
    bodies.v[b] = bodies.v0[b] + h * a;
    bodies.q[b] = normalized<D>(bodies.q0[b] + h * dq);
    bodies.w[b] = bodies.w0[b] + h * al;
    if (ec && !(bodies.x[b].allFinite() && bodies.v[b].allFinite())) err = std::numeric_limits<Real>::infinity();
  }
  sync_L();
  scatter(s);
  return err;
}

namespace {
/// sin and cos of a rotation sub-step's half angle: the Taylor series to x^7 / x^8 (truncation
/// below 2.5e-17 relative for |x| <= 2e-3, i.e. at the rounding level) where the angle is as
/// small as it is in a stable step, libm beyond.
inline void small_sincos(Real x, Real& s, Real& c) {
  if (std::abs(x) <= 2e-3) {
    const Real x2 = x * x;
    s = x * (1 - x2 / 6 * (1 - x2 / 20 * (1 - x2 / 42)));
    c = 1 - x2 / 2 * (1 - x2 / 12 * (1 - x2 / 30 * (1 - x2 / 56)));
  } else {
    s = std::sin(x);
    c = std::cos(x);
  }
}
}  // namespace

template <int D>
void System<D>::verlet_drift(particles::Store<D>& s, const integrate::BodyTerms<D>& t, Real h) {
  gather(s, t.rotation);  // the forces of the last evaluation (they travel with the members)
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    const Template<D>& tp = templates[bodies.tmpl[b]];
    const Real eta = t.eta[tp.material];
    bodies.v[b] += (0.5 * h) * (bodies.f[b] * (1 / tp.mass) + t.gravity - eta * bodies.v[b]);
    bodies.L[b] += (0.5 * h) * (bodies.tq[b] - eta * bodies.L[b]);
    bodies.x[b] += h * bodies.v[b];
    if constexpr (D == 2) {
      bodies.q[b](0) += h * bodies.L[b](0) / tp.inertia(0);
    } else {
      // Free rotation split along the principal axes (NO_SQUISH): x h/2, y h/2, z h, y h/2, x h/2.
      Eigen::Quaterniond q(bodies.q[b](0), bodies.q[b](1), bodies.q[b](2), bodies.q[b](3));
      Eigen::Vector3d Lb = q.toRotationMatrix().transpose() * bodies.L[b];
      const int axis[5] = {0, 1, 2, 1, 0};
      const Real frac[5] = {0.5, 0.5, 1, 0.5, 0.5};
      // 0.5 frac h / I per axis, off the sub-rotations' dependency chain.
      const Eigen::Vector3d half_h_inv_I = (0.5 * h) * tp.inertia.cwiseInverse();
      for (int k = 0; k < 5; ++k) {
        // A rotation by phi about body axis a: q <- q (cos phi/2, sin phi/2 e_a), and the
        // body-frame L turns back by phi in the plane of the other two axes (b, c).
        const int a = axis[k], b1 = (a + 1) % 3, c1 = (a + 2) % 3;
        const Real half = frac[k] * half_h_inv_I(a) * Lb(a);
        Real sh, ch;
        small_sincos(half, sh, ch);
        Eigen::Quaterniond qa(ch, 0, 0, 0);
        qa.vec()(a) = sh;
        q = q * qa;
        const Real c = 1 - 2 * sh * sh, sn = 2 * sh * ch;  // cos phi, sin phi
        const Real lb = Lb(b1), lc = Lb(c1);
        Lb(b1) = c * lb + sn * lc;
        Lb(c1) = c * lc - sn * lb;
      }
      q.normalize();
      bodies.q[b] << q.w(), q.x(), q.y(), q.z();
    }
  }
  sync_w();
  scatter(s);
}

template <int D>
void System<D>::verlet_kick(particles::Store<D>& s, const integrate::BodyTerms<D>& t, Real h) {
  gather(s, t.rotation);
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    const Template<D>& tp = templates[bodies.tmpl[b]];
    const Real damp = 1 / (1 + 0.5 * h * t.eta[tp.material]);
    bodies.v[b] = (bodies.v[b] + (0.5 * h) * (bodies.f[b] * (1 / tp.mass) + t.gravity)) * damp;
    bodies.L[b] = (bodies.L[b] + (0.5 * h) * bodies.tq[b]) * damp;
  }
  sync_w();
  scatter(s);
}

template <int D>
void System<D>::rk4_stage(particles::Store<D>& s, const integrate::BodyTerms<D>& t, int k, Real h) {
  gather(s, t.rotation);
  const std::size_t n = bodies.size();
  if (k == 0) {
    save_start();
    bodies.sx.resize(n);
    bodies.sv.resize(n);
    bodies.sq.resize(n);
    bodies.sw.resize(n);
  }
  const Real c[4] = {0.5 * h, 0.5 * h, h, 0};
  const Real wgt[4] = {1, 2, 2, 1};
  for (std::size_t b = 0; b < n; ++b) {
    const Vec<D> kx = bodies.v[b], kv = accel(b, t);
    const Ori<D> kq = dq_dt<D>(bodies.q[b], bodies.w[b]);
    const Ang<D> kw = alpha(b, t);
    if (k == 0) {
      bodies.sx[b] = kx, bodies.sv[b] = kv, bodies.sq[b] = kq, bodies.sw[b] = kw;
    } else {
      bodies.sx[b] += wgt[k] * kx, bodies.sv[b] += wgt[k] * kv, bodies.sq[b] += wgt[k] * kq;
      bodies.sw[b] += wgt[k] * kw;
    }
    if (k < 3) {
      bodies.x[b] = bodies.x0[b] + c[k] * kx;
      bodies.v[b] = bodies.v0[b] + c[k] * kv;
      bodies.q[b] = normalized<D>(bodies.q0[b] + c[k] * kq);
      bodies.w[b] = bodies.w0[b] + c[k] * kw;
    } else {
      bodies.x[b] = bodies.x0[b] + (h / 6) * bodies.sx[b];
      bodies.v[b] = bodies.v0[b] + (h / 6) * bodies.sv[b];
      bodies.q[b] = normalized<D>(bodies.q0[b] + (h / 6) * bodies.sq[b]);
      bodies.w[b] = bodies.w0[b] + (h / 6) * bodies.sw[b];
    }
  }
  if (k == 3) sync_L();
  scatter(s);
}

template <int D>
void System<D>::restore(particles::Store<D>& s) {
  bodies.x = bodies.x0;
  bodies.v = bodies.v0;
  bodies.q = bodies.q0;
  bodies.w = bodies.w0;
  sync_L();
  scatter(s);
}

template <int D>
Real System<D>::kinetic_energy() const {
  Real e = 0;
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    e += 0.5 * templates[bodies.tmpl[b]].mass * bodies.v[b].squaredNorm();
    e += 0.5 * bodies.w[b].dot(angular_momentum(b));
  }
  return e;
}

template Ori<2> identity_orientation<2>();
template Ori<3> identity_orientation<3>();
template Mat<2> rotation<2>(const Ori<2>&);
template Mat<3> rotation<3>(const Ori<3>&);
template Ori<2> orientation_of<2>(const Mat<2>&);
template Ori<3> orientation_of<3>(const Mat<3>&);
template class System<2>;
template class System<3>;

}  // namespace granula::clumps
