#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "inflatable/core/error.hpp"
#include "inflatable/mesh/mesh_topology.hpp"
#include "inflatable/mesh/refine.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::Index;
using inflatable::MatX2;
using inflatable::MatX3i;
using inflatable::Vec2;
using inflatable::mesh::boundary_loops;
using inflatable::mesh::euler_characteristic;
using inflatable::mesh::mesh_edges;
using inflatable::mesh::MeshEdges;
using inflatable::mesh::refine_longest_edge;
using inflatable::mesh::RefineResult;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::size_t us(Index i) { return static_cast<std::size_t>(i); }

struct Mesh2 {
  MatX2 V;
  MatX3i F;
};

// Deterministic pseudo-random numbers in [-1, 1] (no dependence on the standard library's distributions).
struct Lcg {
  std::uint64_t s;
  double next() {
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(s >> 11) / static_cast<double>(1ULL << 53) * 2.0 - 1.0;
  }
};

// nx x ny cells over [0, w] x [0, h], alternating diagonals, CCW; interior vertices moved by up to
// jitter * spacing in each direction.
Mesh2 grid(int nx, int ny, double w, double h, double jitter = 0, std::uint64_t seed = 1) {
  Mesh2 m;
  m.V.resize((nx + 1) * (ny + 1), 2);
  Lcg rng{seed};
  const double dx = w / nx, dy = h / ny;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      const bool interior = i > 0 && i < nx && j > 0 && j < ny;
      const double jx = interior ? jitter * dx * rng.next() : 0, jy = interior ? jitter * dy * rng.next() : 0;
      m.V.row(i + (nx + 1) * j) << i * dx + jx, j * dy + jy;
    }
  m.F.resize(2 * nx * ny, 3);
  Index f = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int a = i + (nx + 1) * j, b = a + 1, c = a + nx + 1, d = c + 1;
      if ((i + j) % 2 == 0) {
        m.F.row(f++) << a, b, d;
        m.F.row(f++) << a, d, c;
      } else {
        m.F.row(f++) << a, b, c;
        m.F.row(f++) << b, d, c;
      }
    }
  return m;
}

// Rows of congruent obtuse isosceles triangles (base 2, height h: apex angle > 90 deg for h < 1), rows offset by
// half a base, optionally jittered.
Mesh2 obtuse_strip(int nx, int ny, double h, double jitter = 0, std::uint64_t seed = 7) {
  Mesh2 m;
  m.V.resize((nx + 1) * (ny + 1), 2);
  Lcg rng{seed};
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      const bool interior = i > 0 && i < nx && j > 0 && j < ny;
      m.V.row(i + (nx + 1) * j) << 2.0 * i + (j % 2) + (interior ? jitter * rng.next() : 0),
          j * h + (interior ? jitter * h * rng.next() : 0);
    }
  m.F.resize(2 * nx * ny, 3);
  Index f = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int L = (nx + 1) * j, U = (nx + 1) * (j + 1);
      if (j % 2 == 0) {
        m.F.row(f++) << L + i, L + i + 1, U + i;
        m.F.row(f++) << U + i, L + i + 1, U + i + 1;
      } else {
        m.F.row(f++) << L + i, L + i + 1, U + i + 1;
        m.F.row(f++) << U + i, L + i, U + i + 1;
      }
    }
  return m;
}

// Drops the faces whose centroid lies in the open box (x0, x1) x (y0, y1): a mesh with a hole.
Mesh2 with_hole(const Mesh2& m, double x0, double x1, double y0, double y1) {
  std::vector<Index> keep;
  for (Index f = 0; f < m.F.rows(); ++f) {
    const Vec2 c = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))).transpose() / 3.0;
    if (!(c.x() > x0 && c.x() < x1 && c.y() > y0 && c.y() < y1)) keep.push_back(f);
  }
  Mesh2 out{m.V, MatX3i(static_cast<Index>(keep.size()), 3)};
  for (std::size_t i = 0; i < keep.size(); ++i) out.F.row(static_cast<Index>(i)) = m.F.row(keep[i]);
  return out;
}

Vec2 vtx(const MatX2& V, int i) { return V.row(i).transpose(); }

double cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

double face_area(const MatX2& V, const MatX3i& F, Index f) {
  const Vec2 a = vtx(V, F(f, 0)), b = vtx(V, F(f, 1)), c = vtx(V, F(f, 2));
  return 0.5 * cross(b - a, c - a);
}

double longest_edge(const MatX2& V, const MatX3i& F, Index f) {
  double l = 0;
  for (int k = 0; k < 3; ++k) l = std::max(l, (vtx(V, F(f, k)) - vtx(V, F(f, (k + 1) % 3))).norm());
  return l;
}

double min_angle(const MatX2& V, const MatX3i& F) {
  double best = kInf;
  for (Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const Vec2 p = vtx(V, F(f, k)), u = vtx(V, F(f, (k + 1) % 3)) - p, w = vtx(V, F(f, (k + 2) % 3)) - p;
      best = std::min(best, std::atan2(std::abs(cross(u, w)), u.dot(w)));
    }
  return best;
}

double boundary_length(const MatX2& V, const MeshEdges& E) {
  double l = 0;
  for (Index e = 0; e < E.size(); ++e)
    if (E.is_boundary(e)) l += (vtx(V, E.vertices[us(e)][0]) - vtx(V, E.vertices[us(e)][1])).norm();
  return l;
}

double distance_to_segment(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 d = b - a;
  const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * d)).norm();
}

// Conformity and the invariants every refinement must keep.
void check_conforming(const Mesh2& in, const RefineResult& r, const std::vector<double>& bound) {
  REQUIRE(r.F.rows() == static_cast<Index>(r.parent_face.size()));
  REQUIRE(r.V.rows() >= in.V.rows());
  CHECK(r.V.topRows(in.V.rows()) == in.V);

  // Every edge has one or two faces.
  const MeshEdges E = mesh_edges(r.F);
  Index bad = 0;
  for (Index e = 0; e < E.size(); ++e) bad += E.faces[us(e)].size() != 1 && E.faces[us(e)].size() != 2;
  CHECK(bad == 0);

  // No duplicated vertices (one midpoint per split edge).
  std::vector<std::array<double, 2>> pts;
  for (Index i = 0; i < r.V.rows(); ++i) pts.push_back({r.V(i, 0), r.V(i, 1)});
  std::sort(pts.begin(), pts.end());
  CHECK(std::adjacent_find(pts.begin(), pts.end()) == pts.end());

  // The boundary is the old one: same length, same loops, every new boundary edge on an old boundary edge.
  const MeshEdges E0 = mesh_edges(in.F);
  const double L0 = boundary_length(in.V, E0);
  CHECK(std::abs(boundary_length(r.V, E) - L0) <= 1e-12 * L0);
  CHECK(boundary_loops(r.F, E).size() == boundary_loops(in.F, E0).size());
  CHECK(euler_characteristic(r.F, E) == euler_characteristic(in.F, E0));
  Index off_boundary = 0;
  for (Index e = 0; e < E.size(); ++e) {
    if (!E.is_boundary(e)) continue;
    const Vec2 p = vtx(r.V, E.vertices[us(e)][0]), q = vtx(r.V, E.vertices[us(e)][1]);
    bool found = false;
    for (Index e0 = 0; e0 < E0.size() && !found; ++e0) {
      if (!E0.is_boundary(e0)) continue;
      const Vec2 a = vtx(in.V, E0.vertices[us(e0)][0]), b = vtx(in.V, E0.vertices[us(e0)][1]);
      const double tol = 1e-12 * (b - a).norm();
      found = distance_to_segment(p, a, b) <= tol && distance_to_segment(q, a, b) <= tol;
    }
    off_boundary += !found;
  }
  CHECK(off_boundary == 0);

  // Area preserved, all faces CCW, bounds met.
  double A0 = 0, A = 0;
  for (Index f = 0; f < in.F.rows(); ++f) A0 += face_area(in.V, in.F, f);
  Index flipped = 0, too_long = 0;
  for (Index f = 0; f < r.F.rows(); ++f) {
    const double a = face_area(r.V, r.F, f);
    A += a;
    flipped += !(a > 0);
    too_long += !(longest_edge(r.V, r.F, f) <= bound[us(r.parent_face[us(f)])]);
  }
  CHECK(std::abs(A - A0) <= 1e-12 * A0);
  CHECK(flipped == 0);
  CHECK(too_long == 0);
}

// Faces per input face.
std::vector<int> children_per_parent(const RefineResult& r, Index num_input_faces) {
  std::vector<int> n(us(num_input_faces), 0);
  for (const Index p : r.parent_face) ++n[us(p)];
  return n;
}

Eigen::MatrixXd no_attributes() { return Eigen::MatrixXd(); }

}  // namespace

TEST_CASE("refine: a square's diagonal is split once, shared by both triangles", "[refine]") {
  Mesh2 m;
  m.V.resize(4, 2);
  m.V << 0, 0, 1, 0, 1, 1, 0, 1;
  m.F.resize(2, 3);
  m.F << 0, 1, 2, 0, 2, 3;
  const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), 1.2);
  CHECK(r.passes == 1);
  REQUIRE(r.V.rows() == 5);
  CHECK(r.V(4, 0) == 0.5);
  CHECK(r.V(4, 1) == 0.5);
  CHECK(r.F.rows() == 4);
  CHECK(r.attributes.rows() == 5);
  CHECK(r.attributes.cols() == 0);
  check_conforming(m, r, {1.2, 1.2});

  SECTION("a bound already met changes nothing") {
    const RefineResult same = refine_longest_edge(m.V, m.F, no_attributes(), 1.5);
    CHECK(same.passes == 0);
    CHECK(same.V == m.V);
    CHECK(same.F == m.F);
    CHECK(same.parent_face == std::vector<Index>{0, 1});
  }
}

TEST_CASE("refine: the 2-, 3- and 4-child splits", "[refine]") {
  // Central triangle 0-1-2 (base 0-1 longest) with a flat neighbour on each side whose longest edge is the
  // shared one. Only the neighbours have a finite bound, so only their shared edges get marked.
  Mesh2 m;
  m.V.resize(6, 2);
  m.V << 0, 0, 1.2, 0, 0.6, 0.8,  //
      0.6, -0.1,                   // below the base
      1.0, 0.5,                    // right of side 1-2 (close to it)
      0.2, 0.5;                    // left of side 2-0
  m.F.resize(4, 3);
  m.F << 0, 1, 2,  //
      0, 3, 1,     //
      1, 4, 2,     //
      2, 5, 0;
  for (Index f = 1; f < 4; ++f) REQUIRE(face_area(m.V, m.F, f) > 0);

  SECTION("all three edges marked: 4 children") {
    const std::vector<double> b = {kInf, 0.9, 0.9, 0.9};
    const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), b, 1);
    check_conforming(m, r, b);
    CHECK(children_per_parent(r, 4) == std::vector<int>{4, 2, 2, 2});
  }
  SECTION("longest and one other: 3 children") {
    const std::vector<double> b = {kInf, kInf, 0.9, kInf};  // the right neighbour marks 1-2, 0 adds 0-1
    const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), b, 1);
    CHECK(r.passes == 1);
    check_conforming(m, r, b);
    const auto n = children_per_parent(r, 4);
    CHECK(n == std::vector<int>{3, 2, 2, 1});
  }
  SECTION("only the longest: 2 children") {
    const std::vector<double> b = {kInf, 1.1, kInf, kInf};
    const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), b, 1);
    check_conforming(m, r, b);
    CHECK(children_per_parent(r, 4) == std::vector<int>{2, 2, 1, 1});
  }
}

TEST_CASE("refine: conforming on grids, with a hole, and on obtuse triangles", "[refine]") {
  SECTION("jittered grid, uniform bound") {
    const Mesh2 m = grid(8, 6, 8.0, 6.0, 0.3);
    const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), 0.3);
    check_conforming(m, r, std::vector<double>(us(m.F.rows()), 0.3));
    CHECK(r.F.rows() > 16 * m.F.rows());
  }
  SECTION("grid with a hole: two boundary loops kept") {
    const Mesh2 m = with_hole(grid(10, 10, 10.0, 10.0, 0.25, 3), 3.5, 6.5, 3.5, 6.5);
    REQUIRE(boundary_loops(m.F).size() == 2);
    const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), 0.4);
    check_conforming(m, r, std::vector<double>(us(m.F.rows()), 0.4));
  }
  SECTION("obtuse triangles, per-face random bounds") {
    const Mesh2 m = obtuse_strip(8, 10, 0.5, 0.1);
    std::vector<double> b(us(m.F.rows()));
    Lcg rng{11};
    for (double& x : b) x = 0.4 + 0.3 * rng.next();
    const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), b);
    check_conforming(m, r, b);
  }
}

TEST_CASE("refine: minimum angle stays above half the input's", "[refine]") {
  // The longest-edge bisection bound, checked globally and per face against the face's own parent.
  auto check_quality = [](const Mesh2& m, const std::vector<double>& b) {
    const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), b);
    CHECK(r.passes >= 2);
    CHECK(min_angle(r.V, r.F) >= 0.5 * min_angle(m.V, m.F));
    std::vector<double> parent_angle(us(m.F.rows()));
    for (Index f = 0; f < m.F.rows(); ++f) parent_angle[us(f)] = min_angle(m.V, m.F.row(f));
    Index worse = 0;
    for (Index f = 0; f < r.F.rows(); ++f)
      worse += min_angle(r.V, r.F.row(f)) < 0.5 * parent_angle[us(r.parent_face[us(f)])];
    CHECK(worse == 0);
  };
  SECTION("jittered grid") {
    const Mesh2 m = grid(10, 8, 10.0, 8.0, 0.35, 5);
    for (const double h : {0.6, 0.25, 0.1}) check_quality(m, std::vector<double>(us(m.F.rows()), h));
  }
  SECTION("obtuse triangles, uniform and graded bounds") {
    const Mesh2 m = obtuse_strip(6, 8, 0.5, 0.15);
    check_quality(m, std::vector<double>(us(m.F.rows()), 0.15));
    std::vector<double> b(us(m.F.rows()));
    for (Index f = 0; f < m.F.rows(); ++f) b[us(f)] = 0.05 + 0.1 * m.V(m.F(f, 0), 0);
    check_quality(m, b);
  }
}

TEST_CASE("refine: attributes are interpolated linearly at new vertices", "[refine]") {
  const Mesh2 m = grid(6, 5, 12.0, 10.0, 0.3, 9);
  Eigen::MatrixXd A(m.V.rows(), 3);
  for (Index i = 0; i < m.V.rows(); ++i)
    A.row(i) << 1.5 - 0.75 * m.V(i, 0) + 2.25 * m.V(i, 1), 4.0, std::sin(static_cast<double>(i));
  const RefineResult r = refine_longest_edge(m.V, m.F, A, 0.7);
  REQUIRE(r.attributes.rows() == r.V.rows());
  REQUIRE(r.attributes.cols() == 3);
  CHECK(r.attributes.topRows(m.V.rows()) == A);  // old vertices keep theirs exactly
  double err = 0;
  for (Index i = 0; i < r.V.rows(); ++i) {
    const double exact = 1.5 - 0.75 * r.V(i, 0) + 2.25 * r.V(i, 1);
    err = std::max(err, std::abs(r.attributes(i, 0) - exact) / (1 + std::abs(exact)));
    CHECK(r.attributes(i, 1) == 4.0);
  }
  CHECK(err <= 1e-12);
  // The non-linear column stays within the range of the old values (means of means).
  CHECK(r.attributes.col(2).maxCoeff() <= A.col(2).maxCoeff());
  CHECK(r.attributes.col(2).minCoeff() >= A.col(2).minCoeff());
}

TEST_CASE("refine: a bound small near one corner refines only there", "[refine]") {
  const Mesh2 m = grid(20, 20, 20.0, 20.0, 0.2, 13);
  std::vector<double> b(us(m.F.rows()), kInf);
  std::vector<double> dist(us(m.F.rows()));
  for (Index f = 0; f < m.F.rows(); ++f) {
    const Vec2 c = (vtx(m.V, m.F(f, 0)) + vtx(m.V, m.F(f, 1)) + vtx(m.V, m.F(f, 2))) / 3.0;
    dist[us(f)] = c.norm();
    if (dist[us(f)] < 3.0) b[us(f)] = 0.15;
  }
  const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), b);
  check_conforming(m, r, b);
  const auto n = children_per_parent(r, m.F.rows());
  Index near_split = 0, near = 0, far_kept = 0, far = 0, split = 0;
  for (Index f = 0; f < m.F.rows(); ++f) {
    split += n[us(f)] > 1;
    if (dist[us(f)] < 3.0) {
      ++near;
      near_split += n[us(f)] >= 32;  // bound 0.15 vs. edges ~1: many levels
    } else if (dist[us(f)] > 10.0) {
      ++far;
      far_kept += n[us(f)] == 1;
    }
  }
  CHECK(near > 0);
  CHECK(near_split == near);
  CHECK(far > 400);
  CHECK(far_kept == far);
  CHECK(split < m.F.rows() / 4);
  // An untouched face is copied as it was.
  std::vector<Index> first(us(m.F.rows()), -1);
  for (Index f = 0; f < r.F.rows(); ++f)
    if (first[us(r.parent_face[us(f)])] < 0) first[us(r.parent_face[us(f)])] = f;
  Index same = 0;
  for (Index f = 0; f < m.F.rows(); ++f)
    if (n[us(f)] == 1) same += r.F.row(first[us(f)]) == m.F.row(f);
  CHECK(same == m.F.rows() - split);
}

TEST_CASE("refine: every output face lies inside its parent face", "[refine]") {
  const Mesh2 m = obtuse_strip(7, 7, 0.6, 0.1, 17);
  std::vector<double> b(us(m.F.rows()));
  for (Index f = 0; f < m.F.rows(); ++f) b[us(f)] = f % 3 == 0 ? kInf : 0.2 + 0.02 * static_cast<double>(f % 7);
  const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), b);
  check_conforming(m, r, b);
  Index outside = 0;
  for (Index f = 0; f < r.F.rows(); ++f) {
    const Vec2 c = (vtx(r.V, r.F(f, 0)) + vtx(r.V, r.F(f, 1)) + vtx(r.V, r.F(f, 2))) / 3.0;
    const Index p = r.parent_face[us(f)];
    const Vec2 a = vtx(m.V, m.F(p, 0)), bb = vtx(m.V, m.F(p, 1)), cc = vtx(m.V, m.F(p, 2));
    const double area = cross(bb - a, cc - a);
    const double l0 = cross(bb - c, cc - c) / area, l1 = cross(cc - c, a - c) / area, l2 = 1 - l0 - l1;
    outside += !(l0 > 1e-12 && l1 > 1e-12 && l2 > 1e-12);  // centroids are strictly inside
  }
  CHECK(outside == 0);
}

TEST_CASE("refine: deterministic, orientation kept, overloads agree", "[refine]") {
  const Mesh2 m = grid(9, 7, 9.0, 7.0, 0.3, 21);
  const RefineResult a = refine_longest_edge(m.V, m.F, no_attributes(), 0.35);
  const RefineResult b = refine_longest_edge(m.V, m.F, no_attributes(), std::vector<double>(us(m.F.rows()), 0.35));
  CHECK(a.V == b.V);
  CHECK(a.F == b.F);
  CHECK(a.parent_face == b.parent_face);
  CHECK(a.passes == b.passes);

  // Clockwise input gives clockwise output (the mirror image of the CCW result).
  MatX3i cw = m.F;
  cw.col(1).swap(cw.col(2));
  const RefineResult c = refine_longest_edge(m.V, cw, no_attributes(), 0.35);
  Index ccw = 0;
  double area = 0;
  for (Index f = 0; f < c.F.rows(); ++f) {
    const double s = face_area(c.V, c.F, f);
    ccw += s > 0;
    area += s;
  }
  CHECK(ccw == 0);
  CHECK(c.F.rows() == a.F.rows());
  CHECK(area == Approx(-63.0));
}

TEST_CASE("refine: the 6 600-face sheet down to max edge 2.5", "[refine]") {
  const Mesh2 m = grid(66, 50, 400.0, 300.0, 0.2, 31);
  REQUIRE(m.F.rows() == 6600);
  const RefineResult r = refine_longest_edge(m.V, m.F, no_attributes(), 2.5);
  CHECK(r.F.rows() > 50000);
  CHECK(r.F.rows() < 200000);
  check_conforming(m, r, std::vector<double>(us(m.F.rows()), 2.5));
}

TEST_CASE("refine: invalid input is rejected", "[refine]") {
  const Mesh2 m = grid(2, 2, 2.0, 2.0);
  const Eigen::MatrixXd none;
  auto kind_of = [](auto&& fn) {
    try {
      fn();
    } catch (const Error& e) {
      return e.kind();
    }
    return ErrorKind::Usage;  // nothing thrown
  };
  CHECK(kind_of([&] { refine_longest_edge(m.V, m.F, Eigen::MatrixXd(3, 1), 0.5); }) == ErrorKind::Input);
  CHECK(kind_of([&] { refine_longest_edge(m.V, m.F, none, std::vector<double>(3, 0.5)); }) == ErrorKind::Config);
  CHECK(kind_of([&] { refine_longest_edge(m.V, m.F, none, 0.0); }) == ErrorKind::Config);
  CHECK(kind_of([&] { refine_longest_edge(m.V, m.F, none, std::nan("")); }) == ErrorKind::Config);
  CHECK(kind_of([&] { refine_longest_edge(m.V, m.F, none, 0.5, -1); }) == ErrorKind::Config);
  MatX3i bad = m.F;
  bad(0, 2) = 99;
  CHECK(kind_of([&] { refine_longest_edge(m.V, bad, none, 0.5); }) == ErrorKind::Input);
  bad(0, 2) = bad(0, 1);
  CHECK(kind_of([&] { refine_longest_edge(m.V, bad, none, 0.5); }) == ErrorKind::Input);
  MatX3i fin(3, 3);  // three faces on edge 0-1
  fin << 0, 1, 3, 1, 0, 4, 0, 1, 5;
  CHECK(kind_of([&] { refine_longest_edge(m.V, fin, none, 0.5); }) == ErrorKind::Input);
  CHECK(kind_of([&] { refine_longest_edge(m.V, m.F, none, 0.01, 3); }) == ErrorKind::Internal);
  CHECK_NOTHROW(refine_longest_edge(m.V, m.F, none, 0.01, 30));
}
