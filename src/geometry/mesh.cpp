#include "granula/geometry/mesh.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <tuple>
#include <utility>

#include "granula/core/error.hpp"

namespace granula::geometry {

Vec<3> triangle_closest(const Vec<3>& x, const Vec<3>& a, const Vec<3>& b, const Vec<3>& c, Feature& f) {
  using K = Feature::Kind;
  const Vec<3> ab = b - a, ac = c - a, ax = x - a;
  const Real d1 = ab.dot(ax), d2 = ac.dot(ax);
  if (d1 <= 0 && d2 <= 0) {
    f = {K::Vertex, 0, 0};
    return a;
  }
  const Vec<3> bx = x - b;
  const Real d3 = ab.dot(bx), d4 = ac.dot(bx);
  if (d3 >= 0 && d4 <= d3) {
    f = {K::Vertex, 1, 1};
    return b;
  }
  const Real vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    f = {K::Edge, 0, 1};
    return a + ab * (d1 / (d1 - d3));
  }
  const Vec<3> cx = x - c;
  const Real d5 = ab.dot(cx), d6 = ac.dot(cx);
  if (d6 >= 0 && d5 <= d6) {
    f = {K::Vertex, 2, 2};
    return c;
  }
  const Real vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    f = {K::Edge, 0, 2};
    return a + ac * (d2 / (d2 - d6));
  }
  const Real va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    f = {K::Edge, 1, 2};
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  }
  f = {K::Face, 0, 0};
  const Real den = 1 / (va + vb + vc);
  return a + ab * (vb * den) + ac * (vc * den);
}

TriMesh::TriMesh(std::vector<V3> vertices, std::vector<Tri> tris, std::string source)
    : v_(std::move(vertices)), t_(std::move(tris)), source_(std::move(source)) {
  if (t_.empty()) throw InputError(source_ + ": the mesh has no triangles");
  check_and_connect();
  build_grid();
}

namespace {
std::string vtx(const Vec<3>& p) {
  return "(" + format_number(p(0)) + ", " + format_number(p(1)) + ", " + format_number(p(2)) + ")";
}
}  // namespace

void TriMesh::check_and_connect() {
  // Weld vertices with equal coordinates (a file lists each triangle's own corners).
  std::map<std::tuple<Real, Real, Real>, std::uint32_t> index;
  std::vector<V3> welded;
  std::vector<std::uint32_t> map(v_.size());
  for (std::size_t i = 0; i < v_.size(); ++i) {
    const V3& p = v_[i];
    if (!p.allFinite()) throw InputError(source_ + ": vertex " + std::to_string(i + 1) + " is not finite");
    auto [it, fresh] =
        index.emplace(std::make_tuple(p(0) + 0.0, p(1) + 0.0, p(2) + 0.0), static_cast<std::uint32_t>(welded.size()));
    if (fresh) welded.push_back(p);
    map[i] = it->second;
  }
  v_ = std::move(welded);
  n_.resize(t_.size());
  for (std::size_t t = 0; t < t_.size(); ++t) {
    for (auto& k : t_[t]) k = map.at(k);
    const V3 &a = v_[t_[t][0]], &b = v_[t_[t][1]], &c = v_[t_[t][2]];
    const V3 cr = (b - a).cross(c - a);
    const Real e2 = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    // Degenerate: two corners coincide, or the three are collinear (area below 1e-10 of the
    // longest edge's square: a sliver no contact normal can be formed on).
    if (t_[t][0] == t_[t][1] || t_[t][1] == t_[t][2] || t_[t][0] == t_[t][2] || !(cr.norm() > 1e-10 * e2))
      throw InputError(source_ + ": triangle " + std::to_string(t + 1) + " is degenerate (corners " + vtx(a) + ", " +
                       vtx(b) + ", " + vtx(c) + ": " + (cr.norm() > 0 ? "collinear" : "two coincide") +
                       "); remove it or mend the mesh");
    n_[t] = cr.normalized();
  }
  // Edges: each of at most two triangles (a manifold surface, with or without a boundary).
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::pair<std::uint32_t, bool>>> edges;
  for (std::size_t t = 0; t < t_.size(); ++t)
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t p = t_[t][e], q = t_[t][(e + 1) % 3];
      edges[{std::min(p, q), std::max(p, q)}].push_back({static_cast<std::uint32_t>(t), p < q});
    }
  closed_ = true;
  oriented_ = true;
  for (const auto& [key, users] : edges) {
    if (users.size() > 2) {
      std::string who;
      for (const auto& u : users) who += (who.empty() ? "" : ", ") + std::to_string(u.first + 1);
      throw InputError(source_ + ": triangle " + std::to_string(users[2].first + 1) + " makes the edge " +
                       vtx(v_[key.first]) + " - " + vtx(v_[key.second]) + " non-manifold (shared by triangles " + who +
                       "; an edge may border at most two)");
    }
    if (users.size() == 2 && users[0].first == users[1].first)
      throw InputError(source_ + ": triangle " + std::to_string(users[0].first + 1) + " is degenerate");
    if (users.size() == 2) {
      // The same two corners: a duplicated triangle.
      const Tri &a = t_[users[0].first], &b = t_[users[1].first];
      std::array<std::uint32_t, 3> sa = a, sb = b;
      std::sort(sa.begin(), sa.end());
      std::sort(sb.begin(), sb.end());
      if (sa == sb)
        throw InputError(source_ + ": triangle " + std::to_string(users[1].first + 1) + " repeats triangle " +
                         std::to_string(users[0].first + 1) + " (the same corners)");
      if (users[0].second == users[1].second) oriented_ = false;
    } else {
      closed_ = false;
    }
  }
  if (!closed_) oriented_ = false;
}

void TriMesh::build_grid() {
  lo_ = V3::Constant(std::numeric_limits<Real>::max());
  hi_ = V3::Constant(std::numeric_limits<Real>::lowest());
  Real edge = 0;
  for (const Tri& t : t_) {
    for (auto k : t) {
      lo_ = lo_.cwiseMin(v_[k]);
      hi_ = hi_.cwiseMax(v_[k]);
    }
    edge += std::max({(v_[t[1]] - v_[t[0]]).norm(), (v_[t[2]] - v_[t[1]]).norm(), (v_[t[0]] - v_[t[2]]).norm()});
  }
  // Cells about a triangle's longest edge (the mean), coarsened until there are at most about
  // four cells a triangle.
  h_ = std::max(edge / static_cast<Real>(t_.size()), 1e-9 * (hi_ - lo_).norm());
  const double max_cells = 4.0 * static_cast<double>(t_.size()) + 64;
  for (;;) {
    double cells = 1;
    for (int d = 0; d < 3; ++d) cells *= std::floor((hi_(d) - lo_(d)) / h_) + 1;
    if (cells <= max_cells) break;
    h_ *= 1.25;
  }
  std::int64_t nc = 1;
  for (int d = 0; d < 3; ++d) {
    dims_[d] = static_cast<std::int64_t>(std::floor((hi_(d) - lo_(d)) / h_)) + 1;
    nc *= dims_[d];
  }
  auto cell_range = [&](const V3& a, const V3& b, std::array<std::int64_t, 3>& c0, std::array<std::int64_t, 3>& c1) {
    for (int d = 0; d < 3; ++d) {
      c0[d] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((a(d) - lo_(d)) / h_)), 0, dims_[d] - 1);
      c1[d] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((b(d) - lo_(d)) / h_)), 0, dims_[d] - 1);
    }
  };
  std::vector<std::uint32_t> count(static_cast<std::size_t>(nc) + 1, 0);
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<std::uint32_t> fill;
    if (pass == 1) {
      for (std::size_t c = 0; c < static_cast<std::size_t>(nc); ++c) count[c + 1] += count[c];
      start_ = count;
      items_.resize(count.back());
      fill.assign(start_.begin(), start_.end() - 1);
    }
    for (std::size_t t = 0; t < t_.size(); ++t) {
      V3 a = v_[t_[t][0]], b = a;
      for (auto k : t_[t]) {
        a = a.cwiseMin(v_[k]);
        b = b.cwiseMax(v_[k]);
      }
      std::array<std::int64_t, 3> c0, c1;
      cell_range(a, b, c0, c1);
      for (std::int64_t z = c0[2]; z <= c1[2]; ++z)
        for (std::int64_t y = c0[1]; y <= c1[1]; ++y)
          for (std::int64_t x = c0[0]; x <= c1[0]; ++x) {
            const auto c = static_cast<std::size_t>((z * dims_[1] + y) * dims_[0] + x);
            if (pass == 0)
              ++count[c + 1];
            else
              items_[fill[c]++] = static_cast<std::uint32_t>(t);
          }
    }
  }
}

Vec<3> TriMesh::closest(std::uint32_t t, const V3& x, Feature& f) const {
  return triangle_closest(x, v_[t_[t][0]], v_[t_[t][1]], v_[t_[t][2]], f);
}

void TriMesh::near(const V3& x, Real rq, std::vector<std::uint32_t>& out) const {
  out.clear();
  std::array<std::int64_t, 3> c0, c1;
  for (int d = 0; d < 3; ++d) {
    if (x(d) + rq < lo_(d) || x(d) - rq > hi_(d)) return;  // the query box misses the mesh's
    c0[d] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((x(d) - rq - lo_(d)) / h_)), 0, dims_[d] - 1);
    c1[d] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((x(d) + rq - lo_(d)) / h_)), 0, dims_[d] - 1);
  }
  for (std::int64_t z = c0[2]; z <= c1[2]; ++z)
    for (std::int64_t y = c0[1]; y <= c1[1]; ++y)
      for (std::int64_t xx = c0[0]; xx <= c1[0]; ++xx) {
        const auto c = static_cast<std::size_t>((z * dims_[1] + y) * dims_[0] + xx);
        out.insert(out.end(), items_.begin() + start_[c], items_.begin() + start_[c + 1]);
      }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
}

Vec<3> TriMesh::closest_point(const V3& x) const {
  // Rings of cells around the cell nearest x (Chebyshev distance k), until no cell beyond the
  // rings seen can hold a nearer point: a point of a cell outside the cube of rings < k lies,
  // along some axis d, at least gap_d from x (the cube's face), and along every other axis at
  // least x's distance outside the mesh's box.
  std::array<std::int64_t, 3> c0;
  V3 out;
  for (int d = 0; d < 3; ++d) {
    c0[d] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((x(d) - lo_(d)) / h_)), 0, dims_[d] - 1);
    out(d) = std::max({lo_(d) - x(d), Real(0), x(d) - hi_(d)});
  }
  Real best = std::numeric_limits<Real>::max();
  V3 near_p = x;
  for (std::int64_t k = 0;; ++k) {
    if (k > 0) {
      Real lb2 = std::numeric_limits<Real>::max();
      bool beyond = false;
      for (int d = 0; d < 3; ++d) {
        const std::int64_t a = c0[d] - (k - 1), b = c0[d] + (k - 1);
        Real gap = std::numeric_limits<Real>::max();
        if (a > 0) gap = std::min(gap, x(d) - (lo_(d) + static_cast<Real>(a) * h_));
        if (b < dims_[d] - 1) gap = std::min(gap, lo_(d) + static_cast<Real>(b + 1) * h_ - x(d));
        if (a <= 0 && b >= dims_[d] - 1) continue;  // no cell beyond the cube along d
        beyond = true;
        gap = std::max(gap, Real(0));
        Real o2 = gap * gap;
        for (int e = 0; e < 3; ++e)
          if (e != d) o2 += out(e) * out(e);
        lb2 = std::min(lb2, o2);
      }
      if (!beyond || lb2 >= best) break;
    }
    std::array<std::int64_t, 3> lo_c, hi_c;
    for (int d = 0; d < 3; ++d) {
      lo_c[d] = std::max<std::int64_t>(c0[d] - k, 0);
      hi_c[d] = std::min<std::int64_t>(c0[d] + k, dims_[d] - 1);
    }
    for (std::int64_t z = lo_c[2]; z <= hi_c[2]; ++z)
      for (std::int64_t y = lo_c[1]; y <= hi_c[1]; ++y)
        for (std::int64_t xx = lo_c[0]; xx <= hi_c[0]; ++xx) {
          const std::int64_t cheb = std::max({std::abs(xx - c0[0]), std::abs(y - c0[1]), std::abs(z - c0[2])});
          if (cheb != k) continue;
          const auto c = static_cast<std::size_t>((z * dims_[1] + y) * dims_[0] + xx);
          for (std::uint32_t q = start_[c]; q < start_[c + 1]; ++q) {
            Feature f;
            const V3 p = closest(items_[q], x, f);
            const Real d2 = (p - x).squaredNorm();
            if (d2 < best) {
              best = d2;
              near_p = p;
            }
          }
        }
  }
  return near_p;
}

// ---- files ----

namespace {

Vec<3> place(const Vec<3>& p, const MeshPlacement& m, const Eigen::Matrix3d& R) {
  return R * (m.scale * p) + m.translate;
}

struct Soup {
  std::vector<Vec<3>> v;
  std::vector<TriMesh::Tri> t;
  void add(const Vec<3>& a, const Vec<3>& b, const Vec<3>& c) {
    const auto n = static_cast<std::uint32_t>(v.size());
    v.push_back(a);
    v.push_back(b);
    v.push_back(c);
    t.push_back({n, n + 1, n + 2});
  }
};

void read_binary_stl(const std::string& path, const std::string& bytes, Soup& s) {
  std::uint32_t n = 0;
  std::memcpy(&n, bytes.data() + 80, 4);
  for (std::uint32_t k = 0; k < n; ++k) {
    const char* rec = bytes.data() + 84 + 50 * static_cast<std::size_t>(k);
    float f[12];
    std::memcpy(f, rec, sizeof f);
    Vec<3> p[3];
    for (int j = 0; j < 3; ++j) p[j] = Vec<3>(f[3 + 3 * j], f[4 + 3 * j], f[5 + 3 * j]);
    s.add(p[0], p[1], p[2]);
  }
}

void read_ascii_stl(const std::string& path, const std::string& bytes, Soup& s) {
  // solid (facet normal .. / outer loop / vertex x3 / endloop / endfacet)* endsolid, possibly
  // several solids: a keyword out of its place, or a file that ends before its 'endsolid'
  // (cut short: a copy or a download that stopped), is an error with its line.
  std::istringstream in(bytes);
  std::string line;
  int lineno = 0, corners = 0;
  enum class At { Outside, Solid, Facet, Loop, FacetEnd } at = At::Outside;
  Vec<3> p[3];
  auto fail = [&](const std::string& why) { throw InputError(path, lineno, "", why); };
  auto expect = [&](bool ok, const std::string& word, const char* where) {
    if (!ok) fail("'" + word + "' " + where);
  };
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ls(line);
    std::string word;
    if (!(ls >> word)) continue;
    if (word == "solid") {
      expect(at == At::Outside, word, "inside a solid (its 'endsolid' is missing)");
      at = At::Solid;
    } else if (word == "facet") {
      expect(at == At::Solid, word,
             at == At::Outside ? "before 'solid'" : "inside a facet (its 'endfacet' is missing)");
      at = At::Facet;
    } else if (word == "outer") {
      expect(at == At::Facet, word, "outside a facet, or a second loop in one");
      at = At::Loop;
    } else if (word == "vertex") {
      expect(at == At::Loop, word, "outside an 'outer loop'");
      if (corners == 3) fail("a facet with more than three vertices (STL facets are triangles)");
      double a, b, c;
      if (!(ls >> a >> b >> c)) fail("'vertex' needs three numbers");
      p[corners++] = Vec<3>(a, b, c);
    } else if (word == "endloop") {
      expect(at == At::Loop, word, "without its 'outer loop'");
      if (corners != 3) fail("a facet with " + std::to_string(corners) + " vertices (STL facets are triangles)");
      s.add(p[0], p[1], p[2]);
      corners = 0;
      at = At::FacetEnd;
    } else if (word == "endfacet") {
      expect(
          at == At::FacetEnd, word,
          at == At::Facet || at == At::Loop ? "before its loop's three vertices and 'endloop'" : "without its 'facet'");
      at = At::Solid;
    } else if (word == "endsolid") {
      if (at == At::Facet || at == At::Loop || at == At::FacetEnd) fail("'endsolid' inside a facet");
      expect(at == At::Solid, word, "without its 'solid'");
      at = At::Outside;
    } else {
      fail("'" + word + "' is not an ASCII STL keyword");
    }
  }
  if (at == At::Facet || at == At::Loop || at == At::FacetEnd) fail("the file ends inside a facet");
  if (at == At::Solid) fail("the file ends without 'endsolid' (cut short?)");
}

void read_obj(const std::string& path, const std::string& bytes, Soup& s) {
  std::istringstream in(bytes);
  std::string line;
  int lineno = 0;
  std::vector<Vec<3>> verts;
  auto fail = [&](const std::string& why) { throw InputError(path, lineno, "", why); };
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ls(line);
    std::string word;
    if (!(ls >> word) || word[0] == '#') continue;
    if (word == "v") {
      double a, b, c;
      if (!(ls >> a >> b >> c)) fail("'v' needs three numbers");
      verts.emplace_back(a, b, c);
    } else if (word == "f") {
      std::vector<std::size_t> idx;
      std::string tok;
      while (ls >> tok) {
        long k = 0;
        try {
          k = std::stol(tok.substr(0, tok.find('/')));
        } catch (const std::exception&) {
          fail("'" + tok + "' is not a vertex index");
        }
        if (k < 0) k += static_cast<long>(verts.size()) + 1;  // relative index
        if (k < 1 || k > static_cast<long>(verts.size()))
          fail("vertex index " + tok + " is not among the " + std::to_string(verts.size()) + " vertices so far");
        idx.push_back(static_cast<std::size_t>(k - 1));
      }
      if (idx.size() < 3) fail("a face needs at least three vertices");
      for (std::size_t j = 1; j + 1 < idx.size(); ++j) s.add(verts[idx[0]], verts[idx[j]], verts[idx[j + 1]]);
    }
    // Other records (vn, vt, o, g, s, usemtl, mtllib) carry nothing a wall needs.
  }
}

}  // namespace

// ---- inside a closed mesh -----------------------------------------------------------------

InsideTest::InsideTest(std::shared_ptr<const TriMesh> mesh) : mesh_(std::move(mesh)) {
  const TriMesh& m = *mesh_;
  y0_ = m.lo()(1);
  z0_ = m.lo()(2);
  const Real ly = std::max<Real>(m.hi()(1) - y0_, 1e-300), lz = std::max<Real>(m.hi()(2) - z0_, 1e-300);
  // Some 2 triangles a cell on average, at most 1024 x 1024 cells.
  const Real cells = std::clamp<Real>(static_cast<Real>(m.size()) / 2, 1, 1 << 20);
  const Real h = std::sqrt(ly * lz / cells);
  ny_ = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::ceil(ly / h)), 1, 1024);
  nz_ = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::ceil(lz / h)), 1, 1024);
  hy_ = ly / static_cast<Real>(ny_);
  hz_ = lz / static_cast<Real>(nz_);
  auto cell = [&](Real y, Real z, std::int64_t& iy, std::int64_t& iz) {
    iy = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((y - y0_) / hy_)), 0, ny_ - 1);
    iz = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((z - z0_) / hz_)), 0, nz_ - 1);
  };
  std::vector<std::vector<std::uint32_t>> bins(static_cast<std::size_t>(ny_ * nz_));
  for (std::uint32_t t = 0; t < m.size(); ++t) {
    const auto& tr = m.triangles()[t];
    Real ylo = m.vertices()[tr[0]](1), yhi = ylo, zlo = m.vertices()[tr[0]](2), zhi = zlo;
    for (const std::uint32_t k : tr) {
      ylo = std::min(ylo, m.vertices()[k](1));
      yhi = std::max(yhi, m.vertices()[k](1));
      zlo = std::min(zlo, m.vertices()[k](2));
      zhi = std::max(zhi, m.vertices()[k](2));
    }
    std::int64_t a0 = 0, b0 = 0, a1 = 0, b1 = 0;
    cell(ylo, zlo, a0, b0);
    cell(yhi, zhi, a1, b1);
    for (std::int64_t a = a0; a <= a1; ++a)
      for (std::int64_t b = b0; b <= b1; ++b) bins[static_cast<std::size_t>(a * nz_ + b)].push_back(t);
  }
  start_.assign(bins.size() + 1, 0);
  for (std::size_t k = 0; k < bins.size(); ++k) start_[k + 1] = start_[k] + static_cast<std::uint32_t>(bins[k].size());
  items_.reserve(start_.back());
  for (const auto& b : bins) items_.insert(items_.end(), b.begin(), b.end());
}

namespace {

/// The edge function of the directed edge p -> q at point x in the y-z plane, computed from the
/// edge's endpoints in a canonical order (so both triangles of a shared edge get the same bits,
/// negated), and whether x on the edge counts as inside (the top-left rule).
struct EdgeSide {
  Real e;
  bool own;  // e == 0: x on the line; counts as inside iff the edge owns it
};
EdgeSide edge_side(const Vec<3>& p, const Vec<3>& q, Real y, Real z) {
  const bool swap = p(1) > q(1) || (p(1) == q(1) && p(2) > q(2));
  const Vec<3>& a = swap ? q : p;
  const Vec<3>& b = swap ? p : q;
  Real e = (b(1) - a(1)) * (z - a(2)) - (b(2) - a(2)) * (y - a(1));
  if (swap) e = -e;
  // For the directed edge p -> q (d its direction), a point on it belongs to the triangle on
  // the edge's left (e > 0 side) when d points up in z, or along +y when horizontal.
  const Real dy = q(1) - p(1), dz = q(2) - p(2);
  return {e, dz > 0 || (dz == 0 && dy < 0)};
}

}  // namespace

bool InsideTest::contains(const Vec<3>& x) const {
  const TriMesh& m = *mesh_;
  if (!(x(0) >= m.lo()(0) && x(0) <= m.hi()(0) && x(1) >= m.lo()(1) && x(1) <= m.hi()(1) && x(2) >= m.lo()(2) &&
        x(2) <= m.hi()(2)))
    return false;
  const std::int64_t iy =
      std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((x(1) - y0_) / hy_)), 0, ny_ - 1);
  const std::int64_t iz =
      std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((x(2) - z0_) / hz_)), 0, nz_ - 1);
  const std::size_t c = static_cast<std::size_t>(iy * nz_ + iz);
  int crossings = 0;
  for (std::uint32_t k = start_[c]; k < start_[c + 1]; ++k) {
    const auto& tr = m.triangles()[items_[k]];
    const Vec<3>& a = m.vertices()[tr[0]];
    Vec<3> b = m.vertices()[tr[1]], cc = m.vertices()[tr[2]];
    // The projection's orientation: edges taken counter-clockwise in (y, z).
    const Real area = (b(1) - a(1)) * (cc(2) - a(2)) - (b(2) - a(2)) * (cc(1) - a(1));
    if (area == 0) continue;  // (edge-on: its neighbours' projections cover the plane)
    if (area < 0) std::swap(b, cc);
    bool in = true;
    for (const auto& [p, q] : {std::pair<const Vec<3>&, const Vec<3>&>{a, b}, {b, cc}, {cc, a}}) {
      const EdgeSide s = edge_side(p, q, x(1), x(2));
      if (s.e < 0 || (s.e == 0 && !s.own)) {
        in = false;
        break;
      }
    }
    if (!in) continue;
    // The plane's x at (y, z): crossings ahead of x only.
    const Vec<3> n = (b - a).cross(cc - a);
    const Real xt = a(0) - (n(1) * (x(1) - a(1)) + n(2) * (x(2) - a(2))) / n(0);
    if (xt > x(0)) ++crossings;
  }
  return crossings % 2 == 1;
}

std::shared_ptr<const TriMesh> load_mesh(const std::string& path, const MeshPlacement& m) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw InputError(path + ": is a directory, not a mesh file");
  if (!std::filesystem::exists(path, ec)) throw InputError(path + ": no such mesh file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path + ": cannot open the mesh file");
  std::string bytes;
  try {
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  } catch (const std::exception& e) {  // (a read error: a device, a file removed under us)
    throw InputError(path + ": cannot read the mesh file (" + e.what() + ")");
  }
  if (f.bad()) throw InputError(path + ": cannot read the mesh file");
  Soup s;
  const bool obj = path.size() >= 4 &&
                   (path.compare(path.size() - 4, 4, ".obj") == 0 || path.compare(path.size() - 4, 4, ".OBJ") == 0);
  if (obj) {
    read_obj(path, bytes, s);
  } else {
    std::uint32_t n = 0;
    if (bytes.size() >= 84) std::memcpy(&n, bytes.data() + 80, 4);
    if (bytes.size() >= 84 && bytes.size() == 84 + 50 * static_cast<std::size_t>(n))
      read_binary_stl(path, bytes, s);
    else if (bytes.compare(0, 5, "solid") == 0)
      read_ascii_stl(path, bytes, s);
    else
      throw InputError(path +
                       ": neither a binary STL (its size is not 84 + 50 x its triangle count) nor an ASCII "
                       "one (it does not begin with 'solid')");
  }
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(m.rotate_deg(2) * kPi / 180, Vec<3>::UnitZ()) *
                             Eigen::AngleAxisd(m.rotate_deg(1) * kPi / 180, Vec<3>::UnitY()) *
                             Eigen::AngleAxisd(m.rotate_deg(0) * kPi / 180, Vec<3>::UnitX()))
                                .toRotationMatrix();
  const bool identity = m.scale == 1 && m.translate.isZero() && m.rotate_deg.isZero();
  if (!identity)
    for (auto& p : s.v) p = place(p, m, R);
  return std::make_shared<const TriMesh>(std::move(s.v), std::move(s.t), path);
}

}  // namespace granula::geometry
