#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "../support/sample_paths.hpp"
#include "../support/surface_meshes.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/geometry/dual_laplacian.hpp"
#include "inflatable/mesh/obj_io.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::Index;
using inflatable::MatX3;
using inflatable::MatX3i;
using inflatable::Vec2;
using inflatable::Vec3;
using inflatable::VecX;
namespace geo = inflatable::geometry;
namespace t = inflatable::testing;

namespace {

Vec3 row(const MatX3& M, Index i) { return M.row(i).transpose(); }

VecX sample_at_barycentres(const t::TriMesh& m, const Vec3& g) {
  VecX f(m.F.rows());
  for (Index i = 0; i < m.F.rows(); ++i) {
    f[i] = g.dot((row(m.V, m.F(i, 0)) + row(m.V, m.F(i, 1)) + row(m.V, m.F(i, 2))) / 3.0);
  }
  return f;
}

// Format of every stencil: i < j, strictly sorted (unique), indices in range, finite weights.
void check_format(const geo::DualStencil& s, Index nf) {
  CHECK(s.num_dual_vertices == nf);
  for (std::size_t q = 0; q < s.pairs.size(); ++q) {
    const geo::StencilPair& p = s.pairs[q];
    CHECK(p.i >= 0);
    CHECK(p.i < p.j);
    CHECK(p.j < nf);
    CHECK(std::isfinite(p.w));
    if (q > 0) {
      const geo::StencilPair& o = s.pairs[q - 1];
      CHECK((o.i < p.i || (o.i == p.i && o.j < p.j)));
    }
  }
}

double min_weight(const geo::DualStencil& s) {
  double w = 0.0;
  for (const geo::StencilPair& p : s.pairs) w = std::min(w, p.w);
  return w;
}

// Signed planar (xy) area of every dual triangle (the identity needs them all positive).
double min_signed_dual_area(const geo::BarycentricDualMesh& D) {
  double amin = 1e300;
  for (Index q = 0; q < D.triangles.rows(); ++q) {
    const Vec3 a = row(D.vertices, D.triangles(q, 0)), b = row(D.vertices, D.triangles(q, 1)),
               c = row(D.vertices, D.triangles(q, 2));
    amin = std::min(amin, 0.5 * ((b - a).cross(c - a)).z());
  }
  return amin;
}

double planar_dual_area(const geo::BarycentricDualMesh& D) {
  double A = 0.0;
  for (Index q = 0; q < D.triangles.rows(); ++q) {
    const Vec3 a = row(D.vertices, D.triangles(q, 0)), b = row(D.vertices, D.triangles(q, 1)),
               c = row(D.vertices, D.triangles(q, 2));
    A += 0.5 * ((b - a).cross(c - a)).norm();
  }
  return A;
}

t::TriMesh read_lilium() {
  const inflatable::mesh::ObjData obj = inflatable::mesh::read_obj(t::shared_data("lilium.obj"));
  t::TriMesh m;
  m.V.resize(static_cast<Index>(obj.vertices.size()), 3);
  for (std::size_t i = 0; i < obj.vertices.size(); ++i) m.V.row(static_cast<Index>(i)) = obj.vertices[i].transpose();
  m.F.resize(static_cast<Index>(obj.faces.size()), 3);
  for (std::size_t i = 0; i < obj.faces.size(); ++i) {
    m.F.row(static_cast<Index>(i)) << obj.faces[i][0], obj.faces[i][1], obj.faces[i][2];
  }
  return m;
}

}  // namespace

TEST_CASE("barycentric_dual_mesh: one zig-zag triangulated polygon per interior vertex", "[geometry][dual]") {
  SECTION("closed octahedron: 6 polygons of 4 barycentres, closed dual, outward") {
    MatX3 V(6, 3);
    V << 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1;
    MatX3i F(8, 3);
    F << 0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5;
    const geo::BarycentricDualMesh D = geo::barycentric_dual_mesh(V, F);
    REQUIRE(D.triangles.rows() == 12);
    REQUIRE(D.polygon_vertex.size() == 12);
    for (Index q = 0; q < 12; ++q) {
      const Vec3 a = row(D.vertices, D.triangles(q, 0)), b = row(D.vertices, D.triangles(q, 1)),
                 c = row(D.vertices, D.triangles(q, 2));
      CHECK((b - a).cross(c - a).dot(a + b + c) > 0.0);  // oriented like the primal (outward)
      const int v = D.polygon_vertex[static_cast<std::size_t>(q)];
      for (int k = 0; k < 3; ++k) {
        const int f = D.triangles(q, k);
        CHECK((F(f, 0) == v || F(f, 1) == v || F(f, 2) == v));
      }
    }
    const geo::DualStencil s = geo::dual_idt_stencil(V, F);
    CHECK(s.num_edges == 18);  // closed: 3 * 12 / 2; Euler 8 - 18 + 12 = 2
    CHECK(s.boundary_negatives == 0);
  }
  SECTION("valence-6 vertex of a regular grid: strip (0,1,5), (1,4,5), (1,2,4), (2,3,4)") {
    const t::TriMesh m = t::planar_grid(2, 2, 1.0, 0.0, 1, false);  // one interior vertex (4), valence 6
    const geo::BarycentricDualMesh D = geo::barycentric_dual_mesh(m.V, m.F);
    REQUIRE(D.triangles.rows() == 4);
    // Recover the CCW polygon order from the angles of the barycentres around the vertex.
    std::vector<std::pair<double, int>> ang;
    for (Index f = 0; f < m.F.rows(); ++f) {
      if (m.F(f, 0) != 4 && m.F(f, 1) != 4 && m.F(f, 2) != 4) continue;
      const Vec3 d = row(D.vertices, f) - row(m.V, 4);
      ang.emplace_back(std::atan2(d.y(), d.x()), static_cast<int>(f));
    }
    REQUIRE(ang.size() == 6);
    std::sort(ang.begin(), ang.end());
    const int p0 = D.triangles(0, 0);
    const int start = static_cast<int>(std::find_if(ang.begin(), ang.end(), [&](auto& a) { return a.second == p0; }) -
                                       ang.begin());
    auto P = [&](int k) { return ang[static_cast<std::size_t>((start + k) % 6)].second; };
    const int expected[4][3] = {{0, 1, 5}, {1, 4, 5}, {1, 2, 4}, {2, 3, 4}};
    for (int q = 0; q < 4; ++q) {
      for (int k = 0; k < 3; ++k) CHECK(D.triangles(q, k) == P(expected[q][k]));
      CHECK(D.polygon_vertex[static_cast<std::size_t>(q)] == 4);
    }
  }
  SECTION("a lone triangle has no interior vertex: empty cotan stencils, no graph pairs") {
    MatX3 V(3, 3);
    V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
    MatX3i F(1, 3);
    F << 0, 1, 2;
    CHECK(geo::barycentric_dual_mesh(V, F).triangles.rows() == 0);
    CHECK(geo::dual_idt_stencil(V, F).pairs.empty());
    CHECK(geo::dual_fan_stencil(V, F).pairs.empty());
    CHECK(geo::dual_graph_stencil(V, F).pairs.empty());
  }
}

TEST_CASE("dual stencils on a flat jittered grid: exact Dirichlet identity, IDT weights >= 0", "[geometry][dual]") {
  // For a planar triangulation and a linear f with gradient g, the piecewise linear interpolant is f
  // itself, so sum_ij w_ij (f_i - f_j)^2 = integral |grad f|^2 = |g|^2 * area: exactly, for the fan
  // triangulation (whatever the signs of its weights) and for its intrinsic Delaunay retriangulation
  // (a flat intrinsic flip is an ordinary planar flip of a convex quad).
  const t::TriMesh m = t::planar_grid(14, 11, 1.0, 0.2, 3);
  const geo::BarycentricDualMesh D = geo::barycentric_dual_mesh(m.V, m.F);
  REQUIRE(min_signed_dual_area(D) > 0.0);  // precondition: no dual triangle folds over
  const double area = planar_dual_area(D);

  const geo::DualStencil fan = geo::dual_fan_stencil(m.V, m.F);
  geo::DualStencilOptions raw;
  raw.clamp_boundary_negatives = false;
  const geo::DualStencil idt = geo::dual_idt_stencil(m.V, m.F, raw);
  const geo::DualStencil idt_clamped = geo::dual_idt_stencil(m.V, m.F);
  check_format(fan, m.F.rows());
  check_format(idt, m.F.rows());
  check_format(idt_clamped, m.F.rows());
  CHECK(fan.area == Approx(area).epsilon(1e-12));
  CHECK(idt.area == Approx(area).epsilon(1e-12));
  CHECK(idt.num_edges == fan.num_edges);  // flips preserve the edge count
  CHECK(idt.num_dual_triangles == fan.num_dual_triangles);
  CHECK(idt.num_flips > 0);

  for (const Vec3& g : {Vec3(1.0, 0.0, 0.0), Vec3(0.3, -1.7, 0.0)}) {
    const VecX f = sample_at_barycentres(m, g);
    CHECK(geo::stencil_energy(fan, f) == Approx(g.squaredNorm() * area).epsilon(1e-10));
    CHECK(geo::stencil_energy(idt, f) == Approx(g.squaredNorm() * area).epsilon(1e-10));
  }
  INFO("fan min weight " << min_weight(fan) << ", IDT boundary negatives " << idt.boundary_negatives);
  CHECK(min_weight(fan) < -0.05);  // the zig-zag fan is far from Delaunay
  CHECK(min_weight(idt_clamped) >= 0.0);
  // Interior IDT edges are all nonnegative; only boundary edges can be negative without clamping.
  if (idt.boundary_negatives == 0) CHECK(min_weight(idt) >= 0.0);
  CHECK(idt_clamped.boundary_negatives == idt.boundary_negatives);
}

TEST_CASE("IDT stencil does not depend on face order or corner rotation, the fan does", "[geometry][dual]") {
  // The Delaunay triangulation of generic (jittered) points is unique, so starting the zig-zag of every
  // polygon elsewhere (other face order, rotated corners) must end in the same stencil.
  const t::TriMesh m = t::planar_grid(10, 10, 1.0, 0.2, 11);
  std::vector<int> perm(static_cast<std::size_t>(m.F.rows()));
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937 rng(5);
  std::shuffle(perm.begin(), perm.end(), rng);
  t::TriMesh p = m;  // p.F[perm[i]] = rotate(m.F[i])
  for (Index i = 0; i < m.F.rows(); ++i) {
    const int r = static_cast<int>(i % 3);
    for (int k = 0; k < 3; ++k) p.F(perm[static_cast<std::size_t>(i)], k) = m.F(i, (k + r) % 3);
  }
  const auto as_map = [](const geo::DualStencil& s, const std::vector<int>* relabel) {
    std::map<std::pair<int, int>, double> out;
    for (const geo::StencilPair& q : s.pairs) {
      int i = q.i, j = q.j;
      if (relabel) {
        i = (*relabel)[static_cast<std::size_t>(i)];
        j = (*relabel)[static_cast<std::size_t>(j)];
      }
      out[{std::min(i, j), std::max(i, j)}] += q.w;
    }
    return out;
  };
  std::vector<int> inverse(perm.size());
  for (std::size_t i = 0; i < perm.size(); ++i) inverse[static_cast<std::size_t>(perm[i])] = static_cast<int>(i);

  // Co-circular quads (the unjittered grid boundary) have two Delaunay diagonals, both of weight 0: a
  // pair missing on one side must have weight ~0 on the other.
  auto a = as_map(geo::dual_idt_stencil(m.V, m.F), nullptr);
  auto b = as_map(geo::dual_idt_stencil(p.V, p.F), &inverse);
  int missing = 0;
  for (const auto& [key, w] : a) missing += b.count(key) == 0;
  for (const auto& [key, w] : b) missing += a.count(key) == 0;
  CHECK(missing < 10);
  for (const auto& [key, w] : a) CHECK(b[key] == Approx(w).margin(1e-9));
  for (const auto& [key, w] : b) CHECK(a[key] == Approx(w).margin(1e-9));
  const auto fa = as_map(geo::dual_fan_stencil(m.V, m.F), nullptr);
  const auto fb = as_map(geo::dual_fan_stencil(p.V, p.F), &inverse);
  CHECK(fa != fb);
}

namespace {

// Interior angle at corner k of intrinsic triangle t.
double corner_angle(const geo::IntrinsicTriangulation& T, Index t, int k) {
  const double a = T.lengths(t, (k + 1) % 3), b = T.lengths(t, k), c = T.lengths(t, (k + 2) % 3);
  return std::acos(std::clamp((b * b + c * c - a * a) / (2.0 * b * c), -1.0, 1.0));
}

// Structural and metric checks of an IDT against the fan triangulation it was flipped from.
void check_idt(const geo::IntrinsicTriangulation& fan, const geo::IntrinsicTriangulation& idt, Index nv) {
  REQUIRE(idt.triangles.rows() == fan.triangles.rows());
  const Index nt = idt.triangles.rows();
  std::vector<double> cone_fan(static_cast<std::size_t>(nv), 0.0), cone_idt(static_cast<std::size_t>(nv), 0.0);
  for (Index t = 0; t < nt; ++t) {
    for (int k = 0; k < 3; ++k) {
      cone_fan[static_cast<std::size_t>(fan.triangles(t, k))] += corner_angle(fan, t, k);
      cone_idt[static_cast<std::size_t>(idt.triangles(t, k))] += corner_angle(idt, t, k);
      // Triangle inequality.
      CHECK(idt.lengths(t, k) <= idt.lengths(t, (k + 1) % 3) + idt.lengths(t, (k + 2) % 3) + 1e-12);
      // Twins: an involution between the two sides of one edge, same length, reversed endpoints.
      const int h = static_cast<int>(3 * t + k), o = idt.twin(t, k);
      if (o < 0) continue;
      const Index to = o / 3;
      const int ko = o % 3;
      CHECK(idt.twin(to, ko) == h);
      CHECK(idt.lengths(to, ko) == idt.lengths(t, k));
      CHECK(idt.triangles(to, ko) == idt.triangles(t, (k + 1) % 3));
      CHECK(idt.triangles(to, (ko + 1) % 3) == idt.triangles(t, k));
      // Delaunay: the two angles opposite the edge sum to at most pi.
      CHECK(corner_angle(idt, t, (k + 2) % 3) + corner_angle(idt, to, (ko + 2) % 3) <= 3.14159265358979323846 + 1e-9);
    }
  }
  // Flips do not move the dual vertices on the surface: cone angles are preserved.
  for (Index v = 0; v < nv; ++v) {
    CHECK(cone_idt[static_cast<std::size_t>(v)] == Approx(cone_fan[static_cast<std::size_t>(v)]).margin(1e-9));
  }
}

}  // namespace

TEST_CASE("IDT on rough and stretched closed meshes: valid, Delaunay, energy-minimizing (Rippa)", "[geometry][dual]") {
  // Rough icospheres (radial noise: skinny, non-convex dual polygons) and strongly stretched
  // icosahedra (few dual vertices: the flips create parallel edges, i.e. a non-simplicial IDT).
  std::vector<t::TriMesh> meshes;
  for (unsigned seed = 1; seed <= 4; ++seed) {
    t::TriMesh m = t::icosphere(2, 1.0);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.6, 1.4), j(-0.15, 0.15);
    for (Index v = 0; v < m.V.rows(); ++v) {
      m.V.row(v) = (row(m.V, v) * u(rng) + Vec3(j(rng), j(rng), j(rng))).transpose();
    }
    meshes.push_back(m);
  }
  for (unsigned seed : {3u, 5u, 6u, 11u}) {
    t::TriMesh m = t::icosphere(0, 1.0);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.2, 1.8), s(0.05, 10.0);
    const Vec3 scale(s(rng), s(rng), s(rng));
    for (Index v = 0; v < m.V.rows(); ++v) m.V.row(v) = (row(m.V, v).cwiseProduct(scale) * u(rng)).transpose();
    meshes.push_back(m);
  }
  int non_simplicial = 0;
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> j(-1.0, 1.0);
  for (const t::TriMesh& m : meshes) {
    geo::DualStencilOptions raw;
    raw.clamp_boundary_negatives = false;
    const geo::DualStencil fan = geo::dual_fan_stencil(m.V, m.F);
    const geo::DualStencil idt = geo::dual_idt_stencil(m.V, m.F, raw);
    check_format(idt, m.F.rows());
    CHECK(idt.num_edges == fan.num_edges);
    CHECK(idt.num_edges == 3 * idt.num_dual_triangles / 2);  // closed surface, no boundary
    CHECK(idt.area == Approx(fan.area).epsilon(1e-9));
    CHECK(idt.num_flips > 0);
    CHECK(min_weight(idt) >= 0.0);
    if (static_cast<Index>(idt.pairs.size()) < idt.num_edges) ++non_simplicial;
    const geo::IntrinsicTriangulation T0 = geo::dual_intrinsic_triangulation(m.V, m.F, false);
    const geo::IntrinsicTriangulation T1 = geo::dual_intrinsic_triangulation(m.V, m.F);
    CHECK(T0.num_flips == 0);
    CHECK(T1.num_flips == idt.num_flips);
    check_idt(T0, T1, m.F.rows());
    for (int trial = 0; trial < 5; ++trial) {
      VecX f(m.F.rows());
      for (Index i = 0; i < f.size(); ++i) f[i] = j(rng);
      CHECK(geo::stencil_energy(idt, f) <= geo::stencil_energy(fan, f) * (1.0 + 1e-9));
    }
  }
  CHECK(non_simplicial >= 3);
}

TEST_CASE("IDT stencil on a cylinder patch: Dirichlet identity along the axis", "[geometry][dual]") {
  const double R = 2.0, L = 6.0;
  const t::TriMesh m = t::cylinder(R, 64, 30, L);
  const geo::DualStencil idt = geo::dual_idt_stencil(m.V, m.F);
  const geo::DualStencil fan = geo::dual_fan_stencil(m.V, m.F);
  check_format(idt, m.F.rows());
  CHECK(min_weight(idt) >= 0.0);
  CHECK(idt.num_edges == fan.num_edges);
  // f = z has unit gradient on the cylinder: sum w (f_i - f_j)^2 ~ area of the dual mesh.
  const VecX f = sample_at_barycentres(m, Vec3::UnitZ());
  INFO("IDT " << geo::stencil_energy(idt, f) << " fan " << geo::stencil_energy(fan, f) << " area " << idt.area);
  CHECK(geo::stencil_energy(idt, f) == Approx(idt.area).epsilon(0.01));
  // The dual mesh covers the cylinder minus a strip of about half a face height at each end.
  CHECK(idt.area == Approx(2.0 * 3.14159265358979323846 * R * (L - L / 30)).epsilon(0.02));
}

TEST_CASE("dual_graph_stencil: one unit pair per interior primal edge", "[geometry][dual]") {
  const t::TriMesh m = t::planar_grid(5, 4, 1.0, 0.1);
  const geo::DualStencil g = geo::dual_graph_stencil(m.V, m.F);
  check_format(g, m.F.rows());
  const Index interior_edges = 3 * 5 * 4 - 5 - 4;  // nx (ny+1) + ny (nx+1) + nx ny - boundary 2 (nx + ny)
  CHECK(g.num_edges == interior_edges);
  CHECK(static_cast<Index>(g.pairs.size()) == interior_edges);
  for (const geo::StencilPair& p : g.pairs) {
    CHECK(p.w == 1.0);
    std::set<int> shared;
    for (int k = 0; k < 3; ++k) {
      for (int l = 0; l < 3; ++l) {
        if (m.F(p.i, k) == m.F(p.j, l)) shared.insert(m.F(p.i, k));
      }
    }
    CHECK(shared.size() == 2);
  }
}

TEST_CASE("dual stencils reject non-manifold and inconsistently oriented meshes", "[geometry][dual]") {
  MatX3 V(5, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1;
  SECTION("inconsistent orientation") {
    MatX3i F(2, 3);
    F << 0, 1, 2, 0, 1, 3;
    try {
      geo::dual_idt_stencil(V, F);
      FAIL("no throw");
    } catch (const Error& e) {
      CHECK(e.kind() == ErrorKind::Input);
      CHECK_THAT(e.what(), Catch::Contains("faces 0 and 1 both use the oriented edge (0, 1)"));
    }
  }
  SECTION("three faces on one edge") {
    MatX3i F(3, 3);
    F << 0, 1, 2, 1, 0, 3, 1, 0, 4;
    CHECK_THROWS_AS(geo::dual_graph_stencil(V, F), Error);
  }
  SECTION("bad indices, repeated vertices, non-finite coordinates") {
    MatX3i F(1, 3);
    F << 0, 1, 7;
    CHECK_THROWS_AS(geo::dual_fan_stencil(V, F), Error);
    F << 0, 1, 1;
    CHECK_THROWS_AS(geo::barycentric_dual_mesh(V, F), Error);
    F << 0, 1, 2;
    MatX3 Vn = V;
    Vn(2, 0) = std::nan("");
    CHECK_THROWS_AS(geo::dual_idt_stencil(Vn, F), Error);
    const geo::DualStencil s = geo::dual_graph_stencil(V, F);
    CHECK_THROWS_AS(geo::stencil_energy(s, VecX::Zero(3)), Error);
  }
}

TEST_CASE("dual stencils on the lilium target", "[geometry][dual]") {
  const t::TriMesh m = read_lilium();
  geo::DualStencilOptions raw;
  raw.clamp_boundary_negatives = false;
  const geo::DualStencil idt = geo::dual_idt_stencil(m.V, m.F, raw);
  const geo::DualStencil fan = geo::dual_fan_stencil(m.V, m.F);
  const geo::DualStencil graph = geo::dual_graph_stencil(m.V, m.F);
  check_format(idt, m.F.rows());
  check_format(fan, m.F.rows());
  check_format(graph, m.F.rows());
  CHECK(idt.num_edges == fan.num_edges);
  CHECK(idt.area == Approx(fan.area).epsilon(1e-9));
  CHECK(min_weight(fan) < 0.0);
  CHECK(min_weight(idt) >= 0.0);
  const VecX f = VecX::Random(m.F.rows());
  CHECK(geo::stencil_energy(idt, f) <= geo::stencil_energy(fan, f) * (1.0 + 1e-9));
  check_idt(geo::dual_intrinsic_triangulation(m.V, m.F, false), geo::dual_intrinsic_triangulation(m.V, m.F),
            m.F.rows());
  // The default (clamped) stencil is the same here: no boundary edge of the lilium IDT is obtuse.
  CHECK(idt.boundary_negatives == 0);
  CHECK(geo::dual_idt_stencil(m.V, m.F).pairs.size() == idt.pairs.size());
}
