#include "granula/diagnostics/stiffest_mode.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace granula::diagnostics {
namespace {

/// The scene's contact network: the pairs of owned grains closer than a quarter of the smaller
/// radius (touching now or about to), read from the half list at every product (nothing
/// stored: at the set-up of a large bed the run's arrays are all there, and a stored network
/// would add to them), and the wall candidates as close, stored (few: the grains at a wall;
/// their normal is the gap's gradient, costly to redo). Single precision in the iterated
/// vectors and the wall links (an estimate of the top eigenvalue needs no more; the sums are
/// in double).
template <int D>
class Network {
 public:
  using VF = Eigen::Matrix<float, D, 1>;
  using VV = std::vector<VF, Eigen::aligned_allocator<VF>>;
  struct KC {
    Real k, c;
  };

  explicit Network(const ModeInput<D>& in)
      : in_(in),
        s_(*in.store),
        n_(in.store->n_owned),
        // (A law of constant stiffness is k itself: no call per link of the network.)
        stiffness_(in.law->constant_stiffness ? nullptr : in.law->stiffness) {
    for (const auto& mat : *in.materials) smin_ = std::min(smin_, mat.shell);
    // One material and one mass: every pair link has the same k and c (computed once).
    const auto& im = s_.inv_mass;
    uniform_ = in.pairs->size() == 1;
    for (std::size_t i = 1; i < n_ && uniform_; ++i) uniform_ = im[i] == im[0] && s_.radius[i] == s_.radius[0];
    kc_one_ = uniform_ ? pair_kc(0, 0) : KC{0, 0};
    build_wall_links();
  }
  std::size_t size() const { return n_; }

  /// y = A u, A = M^-1/2 K M^-1/2 (or the dashpots C); a pair adds to both grains.
  void apply(const VV& u, VV& y, bool damping) const {
    const auto& im = s_.inv_mass;
    for (auto& v : y) v.setZero();
    for_each_pair([&](std::size_t i, std::uint32_t j, const Vec<D>& nl, const KC& kc) {
      const Real si = std::sqrt(im[i]), sj = std::sqrt(im[j]);
      const Real rel = nl.dot(u[i].template cast<Real>()) * si - nl.dot(u[j].template cast<Real>()) * sj;
      const Real kr = (damping ? kc.c : kc.k) * rel;
      y[i] += ((kr * si) * nl).template cast<float>();
      y[j] -= ((kr * sj) * nl).template cast<float>();
    });
    for (const WallLink& l : wlinks_) {
      const Vec<D> nl = l.n.template cast<Real>();
      const Real si = std::sqrt(im[l.i]);
      const Real kr = static_cast<Real>(damping ? l.c : l.k) * nl.dot(u[l.i].template cast<Real>()) * si;
      y[l.i] += ((kr * si) * nl).template cast<float>();
    }
  }

 private:
  struct WallLink {
    std::uint32_t i;
    Eigen::Matrix<float, D, 1> n;
    float k, c;
  };

  KC law_kc(const particles::PairParams& pp, Real rmin, Real meff) const {
    const Real k =
        stiffness_ ? stiffness_(pp.k, smin_ * rmin) : pp.k;  // (at the shell's overlap: Hertz's designed limit)
    return KC{k, pp.two_zeta * std::sqrt(k * meff)};
  }
  KC pair_kc(std::size_t i, std::uint32_t j) const {
    const Real imi = s_.inv_mass[i], imj = s_.inv_mass[j];
    const Real mi = 1 / imi, mj = 1 / imj;
    // A fixed grain (inverse mass 0; never two of them in a pair): m_eff is the other's mass.
    const Real meff = imi == 0 || imj == 0 ? 1 / (imi + imj) : mi * mj / (mi + mj);
    return law_kc((*in_.pairs)(s_.material[i], s_.material[j]), std::min(s_.radius[i], s_.radius[j]), meff);
  }
  /// For each linked pair (i, j), fn(i, j, n, kc): n the unit vector from i to j.
  template <class Fn>
  void for_each_pair(Fn&& fn) const {
    const auto& off = in_.list->offsets();
    const auto& nb = in_.list->partners();
    const auto& X = s_.x;
    const auto& rad = s_.radius;
    for (std::size_t i = 0; i < n_ && off.size() > n_; ++i)
      for (std::uint32_t q = off[i]; q < off[i + 1]; ++q) {
        const std::uint32_t j = nb[q];
        if (j >= n_) continue;
        const Vec<D> d = X[j] - X[i];
        const Real dist = d.norm(), rmin = std::min(rad[i], rad[j]);
        if (dist <= 0 || dist - rad[i] - rad[j] > 0.25 * rmin) continue;
        const KC kc = uniform_ ? kc_one_ : pair_kc(i, j);
        fn(i, j, Vec<D>(d / dist), kc);
      }
  }
  void build_wall_links() {
    const auto& woff = in_.list->wall_offsets();
    const auto& wid = in_.list->wall_ids();
    for (std::size_t i = 0; i < n_ && woff.size() > n_; ++i)
      for (std::uint32_t q = woff[i]; q < woff[i + 1]; ++q) {
        const auto& w = (*in_.walls)[wid[q]];
        const Vec<D>& x = s_.x[i];
        const Real r = s_.radius[i];
        if (w.gap(x, in_.t) - r > 0.25 * r) continue;
        Vec<D> g;  // the wall normal: the gradient of the gap
        const Real e = 1e-6 * r;
        for (int c = 0; c < D; ++c) {
          Vec<D> dx = Vec<D>::Zero();
          dx(c) = e;
          g(c) = (w.gap(x + dx, in_.t) - w.gap(x - dx, in_.t)) / (2 * e);
        }
        if (!(g.norm() > 0)) continue;
        const KC kc = law_kc((*in_.pairs)(s_.material[i], w.material), r, 1 / s_.inv_mass[i]);
        wlinks_.push_back({static_cast<std::uint32_t>(i), g.normalized().template cast<float>(),
                           static_cast<float>(kc.k), static_cast<float>(kc.c)});
      }
  }

  const ModeInput<D>& in_;
  const particles::Store<D>& s_;
  std::size_t n_;
  Real (*stiffness_)(Real, Real);
  Real smin_ = 1;
  bool uniform_ = false;
  KC kc_one_{0, 0};
  std::vector<WallLink> wlinks_;
};

/// Lanczos from a fixed pseudo-random start: the largest Ritz value of the tridiagonal T_k
/// converges to the top eigenvalue from below, in far fewer products with A than the power
/// iteration (which crawls where the top of the spectrum is dense, as in a large packing).
/// No reorthogonalisation (only the largest Ritz value is wanted, and a lost orthogonality
/// only repeats it). The Ritz vector, for the mode's damping, from a second pass that
/// regenerates the same Lanczos vectors. Vectors in single precision, sums in double.
template <int D>
class Lanczos {
 public:
  using VV = typename Network<D>::VV;
  static constexpr int kMax = 150;

  explicit Lanczos(const Network<D>& net) : net_(net), n_(net.size()), v_(n_), vprev_(n_), w_(n_) {}

  /// The top eigenvalue's Ritz vector into u (its Ritz value > 0), or false.
  bool top_vector(VV& u) {
    const int k = pass(kMax, nullptr, nullptr);
    if (!(top_ritz(k, nullptr) > 0)) return false;
    Eigen::VectorXd y;
    top_ritz(k, &y);
    const std::vector<Real> ritz(y.data(), y.data() + k);
    u.resize(n_);
    pass(k, &ritz, &u);
    return true;
  }
  static Real dot(const VV& p, const VV& q) {
    Real s = 0;
    for (std::size_t i = 0; i < p.size(); ++i) s += p[i].template cast<Real>().dot(q[i].template cast<Real>());
    return s;
  }

 private:
  void start(VV& v) const {
    std::uint64_t seed = 0x9E3779B97F4A7C15ULL;
    Real nn = 0;
    for (auto& e : v)
      for (int c = 0; c < D; ++c) {
        seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
        e(c) = static_cast<float>(static_cast<Real>(seed >> 11) / 9007199254740992.0 - 0.5);
        nn += static_cast<Real>(e(c)) * e(c);
      }
    const Real sc = 1 / std::sqrt(nn);
    for (auto& e : v) e = (e.template cast<Real>() * sc).template cast<float>();
  }
  Real top_ritz(int k, Eigen::VectorXd* vec) const {
    const Eigen::VectorXd diag = Eigen::Map<const Eigen::VectorXd>(alpha_.data(), k);
    const Eigen::VectorXd sub = Eigen::Map<const Eigen::VectorXd>(beta_.data(), std::max(k - 1, 0));
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es;
    es.computeFromTridiagonal(diag, sub, vec ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
    if (vec) *vec = es.eigenvectors().col(k - 1);
    return es.eigenvalues()(k - 1);
  }
  /// One pass. The first (no ritz) builds T and stops once its top Ritz value settles (1e-4
  /// relative over 10 steps: 5e-5 in the frequency) or at kMax; with ritz, regenerates the same
  /// vectors and accumulates sum_j ritz[j] v_j into acc. Returns the steps taken.
  int pass(int steps, const std::vector<Real>* ritz, VV* acc) {
    Real last = -1;
    start(v_);
    for (auto& e : vprev_) e.setZero();
    if (acc)
      for (auto& e : *acc) e.setZero();
    Real b_prev = 0;
    for (int j = 0; j < steps; ++j) {
      if (acc)
        for (std::size_t i = 0; i < n_; ++i)
          (*acc)[i] =
              ((*acc)[i].template cast<Real>() + (*ritz)[j] * v_[i].template cast<Real>()).template cast<float>();
      net_.apply(v_, w_, false);
      const Real a = dot(w_, v_);
      for (std::size_t i = 0; i < n_; ++i)
        w_[i] =
            (w_[i].template cast<Real>() - a * v_[i].template cast<Real>() - b_prev * vprev_[i].template cast<Real>())
                .template cast<float>();
      const Real b = std::sqrt(dot(w_, w_));
      if (!ritz) {
        alpha_.push_back(a);
        beta_.push_back(b);
        if ((j + 1) % 10 == 0 || j + 1 == steps || !(b > 1e-12 * std::abs(a))) {
          const Real lambda = top_ritz(j + 1, nullptr);
          if (std::abs(lambda - last) <= 1e-4 * lambda) return j + 1;
          last = lambda;
        }
      }
      if (!(b > 1e-12 * std::abs(a)) || j + 1 == steps) return j + 1;  // an invariant subspace, or done
      std::swap(vprev_, v_);
      for (std::size_t i = 0; i < n_; ++i) v_[i] = (w_[i].template cast<Real>() / b).template cast<float>();
      b_prev = b;
    }
    return steps;
  }

  const Network<D>& net_;
  std::size_t n_;
  std::vector<Real> alpha_, beta_;  ///< T_k: diagonal alpha, off-diagonal beta
  VV v_, vprev_, w_;
};

}  // namespace

template <int D>
NetworkMode network_mode(const ModeInput<D>& in) {
  NetworkMode out;
  if (in.store->n_owned == 0 || !in.law) return out;
  const Network<D> net(in);
  using L = Lanczos<D>;
  // (An empty network: the first Lanczos product is zero, lambda 0, and the estimate stays out.)
  typename L::VV u;
  {  // (its three vectors go before w comes: at the set-up of a large bed this is the peak)
    L lz(net);
    if (!lz.top_vector(u)) return out;
  }
  typename L::VV w(net.size());
  // The Rayleigh quotient of the Ritz vector, not the Ritz value: in single precision a
  // Lanczos run past an invariant subspace (a single contact) overshoots the top eigenvalue
  // by ~1e-6, the quotient of an actual vector cannot.
  const Real uu = L::dot(u, u);
  net.apply(u, w, false);
  const Real lambda = L::dot(u, w) / uu;
  if (!(lambda > 0)) return out;
  net.apply(u, w, true);
  const Real uc = L::dot(u, w);
  out.omega = std::sqrt(lambda);
  out.gd = uc / uu;
  return out;
}

template <int D>
integrate::Mode stiffest_mode(const ModeInput<D>& in) {
  // The stiffest mode: the largest pair stiffness between the two lightest grains
  // (m_eff = m_min / 2), those to come included (expect_grains); its damping = viscosity +
  // dashpot 2 zeta omega.
  const auto& s = *in.store;
  const auto& pairs = *in.pairs;
  Real mmin = in.expected_mmin;
  for (std::size_t i = 0; i < s.n_owned; ++i) mmin = std::min(mmin, 1 / s.inv_mass[i]);
  mmin = -in.domain->max_all(-mmin);
  const bool expected = in.expected_mmin < std::numeric_limits<Real>::max();
  Real kmax = 0, zeta_at = 0, eta_min = std::numeric_limits<Real>::max();
  const std::vector<char>* gm = in.grain_materials && !in.grain_materials->empty() ? in.grain_materials : nullptr;
  auto grain = [&](int a) { return !gm || (a < static_cast<int>(gm->size()) && (*gm)[a]); };
  for (int a = 0; a < pairs.size(); ++a)
    for (int b = 0; b < pairs.size(); ++b)
      if ((grain(a) || grain(b)) && pairs(a, b).k > kmax) {
        kmax = pairs(a, b).k;
        zeta_at = pairs(a, b).zeta;
      }
  for (const auto& m : *in.materials) eta_min = std::min(eta_min, m.viscosity);
  if (in.law && !in.law->constant_stiffness) {
    // A stiffening law (Hertz): its stiffness at the overlap of one shell thickness (the
    // designed limit).
    Real smin = 1, rmin = std::min(in.r_max, in.expected_rmin);  // (expected_rmin: the largest double if none)
    for (const auto& m : *in.materials) smin = std::min(smin, m.shell);
    for (std::size_t i = 0; i < s.n_owned; ++i) rmin = std::min(rmin, s.radius[i]);
    rmin = -in.domain->max_all(-rmin);  // (every rank the same mode)
    kmax = in.law->stiffness(kmax, smin * rmin);
  }
  integrate::Mode m;
  // (a single grain has no partner but walls: m_eff = m)
  m.omega = std::sqrt(kmax / (in.global_count > 1 || expected ? mmin / 2 : mmin));
  m.eta = eta_min;
  m.gd = 2 * zeta_at * m.omega;
  m.pair_omega = m.omega;
  // Many contacts per grain raise the highest mode above one contact's: a 1D chain reaches
  // omega^2 = 4 k/m (2 x the pair's 2 k/m), a hexagonal 2D packing 6 k/m, an fcc one 8 k/m.
  // So the pair rule above is a floor; the scene's own contact network gives the highest
  // eigenvalue of M^-1/2 K M^-1/2 (normal springs; friction has no spring) and that mode's
  // damping by the Rayleigh quotient of the dashpots. The larger estimate wins. Owned
  // particles only (check runs serially; across ranks each rank's sub-network is a lower
  // bound and the max is taken).
  const NetworkMode net = network_mode(in);
  const Real omega_net = in.domain->max_all(net.omega);
  if (omega_net > m.omega) {
    m.omega = omega_net;
    m.gd = in.domain->max_all(net.omega == omega_net ? net.gd : 0);
  }
  return m;
}

template NetworkMode network_mode<2>(const ModeInput<2>&);
template NetworkMode network_mode<3>(const ModeInput<3>&);
template integrate::Mode stiffest_mode<2>(const ModeInput<2>&);
template integrate::Mode stiffest_mode<3>(const ModeInput<3>&);

}  // namespace granula::diagnostics
