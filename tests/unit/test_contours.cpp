#include <catch2/catch.hpp>
#include <cmath>
#include <functional>
#include <vector>

#include "inflatable/core/error.hpp"
#include "inflatable/mesh/mesh_topology.hpp"
#include "inflatable/trace/contours.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::Index;
using inflatable::MatX2;
using inflatable::MatX3i;
using inflatable::Vec2;
using inflatable::Vec3;
using inflatable::mesh::mesh_edges;
using inflatable::mesh::MeshEdges;
using inflatable::trace::ContourPolyline;
using inflatable::trace::ContourStats;
using inflatable::trace::extract_contours;
using inflatable::trace::FieldFn;

namespace {

const double kPi = 3.14159265358979323846;

struct Mesh {
  MatX2 V;
  MatX3i F;
};

// [-1,1]^2 split into n x n cells, two counter-clockwise triangles each (diagonals alternate). jitter moves
// interior vertices by up to jitter * h (deterministically); flip reverses every other face.
Mesh square(int n, double jitter = 0, bool flip = false) {
  Mesh m;
  const double h = 2.0 / n;
  m.V.resize((n + 1) * (n + 1), 2);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      Vec2 p(-1 + i * h, -1 + j * h);
      if (i > 0 && i < n && j > 0 && j < n)
        p += jitter * h * Vec2(std::sin(12.9898 * i + 78.233 * j), std::cos(39.425 * i - 11.135 * j));
      m.V.row(j * (n + 1) + i) = p;
    }
  m.F.resize(2 * n * n, 3);
  int f = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      if ((i + j) % 2 == 0) {
        m.F.row(f++) << a, b, d;
        m.F.row(f++) << a, d, c;
      } else {
        m.F.row(f++) << a, b, c;
        m.F.row(f++) << b, d, c;
      }
    }
  if (flip)
    for (int g = 0; g < m.F.rows(); g += 2) std::swap(m.F(g, 1), m.F(g, 2));
  return m;
}

// A field given in xy, evaluated at the barycentric point.
FieldFn field(const Mesh& m, std::function<double(double, double)> fn) {
  return [&m, fn](Index f, const Vec3& b) {
    const Vec2 p = b[0] * m.V.row(m.F(f, 0)).transpose() + b[1] * m.V.row(m.F(f, 1)).transpose() +
                   b[2] * m.V.row(m.F(f, 2)).transpose();
    return fn(p.x(), p.y());
  };
}

double signed_area(const ContourPolyline& c) {
  double a = 0;
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const Vec2& p = c.points[i];
    const Vec2& q = c.points[(i + 1) % c.points.size()];
    a += 0.5 * (p.x() * q.y() - q.x() * p.y());
  }
  return a;
}

std::vector<char> all(const Mesh& m, char v) { return std::vector<char>(static_cast<std::size_t>(m.F.rows()), v); }

auto circle(double cx, double cy, double r) {
  return [=](double x, double y) { return (x - cx) * (x - cx) + (y - cy) * (y - cy) - r * r; };
}

double radius_error(const std::vector<ContourPolyline>& cs, double r) {
  double worst = 0;
  for (const auto& c : cs)
    for (const Vec2& p : c.points) worst = std::max(worst, std::abs(p.norm() - r));
  return worst;
}

}  // namespace

TEST_CASE("a circle gives one closed counter-clockwise polyline on the circle", "[contours]") {
  for (const bool flip : {false, true}) {
    const Mesh m = square(40, 0.2, flip);  // h = 0.05; flip: half the faces clockwise
    ContourStats st;
    const FieldFn f = field(m, circle(0, 0, 0.6));
    const auto cs = extract_contours(m.V, m.F, 4, f, all(m, 1), &st);
    REQUIRE(cs.size() == 1);
    const ContourPolyline& c = cs[0];
    CHECK(c.closed);
    CHECK(c.end_edges[0] == -1);
    CHECK(c.end_edges[1] == -1);
    CHECK(c.points.size() > 300);
    CHECK(c.points.front() != c.points.back());
    const double err4 = radius_error(cs, 0.6);
    CHECK(err4 < 2e-4);
    // Second-order convergence in the sub-grid size.
    CHECK(radius_error(extract_contours(m.V, m.F, 8, f, all(m, 1)), 0.6) < err4 / 3);
    CHECK(signed_area(c) == Approx(kPi * 0.36).epsilon(2e-4));  // > 0: negative inside, on the left
    CHECK(st.faces_refined == m.F.rows());
    CHECK(st.segments == static_cast<Index>(c.points.size()));
    CHECK(st.closure_rounds >= 1);
  }
}

TEST_CASE("a straight line gives one open polyline between boundary edges", "[contours]") {
  const Mesh m = square(40, 0.3);
  const MeshEdges E = mesh_edges(m.F);
  const auto cs = extract_contours(m.V, m.F, E, 3, field(m, [](double x, double) { return x - 0.3; }), all(m, 0));
  REQUIRE(cs.size() == 1);
  const ContourPolyline& c = cs[0];
  CHECK_FALSE(c.closed);
  for (const Vec2& p : c.points) REQUIRE(p.x() == Approx(0.3).margin(1e-12));
  // Negative (x < 0.3) on the left: the line runs upwards.
  CHECK(c.points.front().y() == Approx(-1).margin(1e-12));
  CHECK(c.points.back().y() == Approx(1).margin(1e-12));
  for (int k = 0; k < 2; ++k) {
    const Index e = c.end_edges[static_cast<std::size_t>(k)];
    REQUIRE(e >= 0);
    REQUIRE(e < E.size());
    CHECK(E.is_boundary(e));
    const auto& ev = E.vertices[static_cast<std::size_t>(e)];
    const double y = k == 0 ? -1.0 : 1.0;
    CHECK(m.V(ev[0], 1) == y);
    CHECK(m.V(ev[1], 1) == y);
  }
  for (std::size_t i = 1; i < c.points.size(); ++i) CHECK(c.points[i].y() > c.points[i - 1].y());
}

TEST_CASE("fields with several components give the expected polylines", "[contours]") {
  const Mesh m = square(48, 0.2);
  SECTION("cos(3 pi x): six vertical lines, alternating direction") {
    const auto cs =
        extract_contours(m.V, m.F, 4, field(m, [](double x, double) { return std::cos(3 * kPi * x); }), all(m, 0));
    REQUIRE(cs.size() == 6);
    for (const auto& c : cs) {
      CHECK_FALSE(c.closed);
      const double x0 = c.points.front().x();
      const double k = std::round((x0 - 1.0 / 6) * 3);  // x = 1/6 + k/3
      for (const Vec2& p : c.points) CHECK(p.x() == Approx(1.0 / 6 + k / 3).margin(1e-4));
      // At a descending zero (k even) cos < 0 lies to the right (+x) => the line runs down (-y) there.
      const bool up = static_cast<int>(std::abs(k)) % 2 == 1;
      CHECK((c.points.back().y() > c.points.front().y()) == up);
    }
  }
  SECTION("two discs: two closed counter-clockwise loops") {
    const auto c1 = circle(0.45, 0.3, 0.35), c2 = circle(-0.4, -0.35, 0.4);
    const auto cs =
        extract_contours(m.V, m.F, 4, field(m, [&](double x, double y) { return c1(x, y) * c2(x, y); }), all(m, 0));
    REQUIRE(cs.size() == 2);
    std::vector<double> areas;
    for (const auto& c : cs) {
      CHECK(c.closed);
      areas.push_back(signed_area(c));
    }
    std::sort(areas.begin(), areas.end());
    CHECK(areas[0] == Approx(kPi * 0.35 * 0.35).epsilon(1e-3));
    CHECK(areas[1] == Approx(kPi * 0.4 * 0.4).epsilon(1e-3));
  }
  SECTION("annulus: outer loop counter-clockwise, inner loop clockwise") {
    const auto cs = extract_contours(m.V, m.F, 4,
                                     field(m,
                                           [](double x, double y) {
                                             const double r2 = x * x + y * y;
                                             return (r2 - 0.04) * (r2 - 0.49);
                                           }),
                                     all(m, 0));
    REQUIRE(cs.size() == 2);
    std::vector<double> areas = {signed_area(cs[0]), signed_area(cs[1])};
    std::sort(areas.begin(), areas.end());
    CHECK(areas[0] == Approx(-kPi * 0.04).epsilon(2e-3));
    CHECK(areas[1] == Approx(kPi * 0.49).epsilon(1e-3));
  }
}

TEST_CASE("the refinement closure finds the contour without candidates and refines few faces", "[contours]") {
  const Mesh m = square(40, 0.2);
  const FieldFn f = field(m, circle(0.1, -0.05, 0.6));
  ContourStats st_all, st_none;
  const auto ref = extract_contours(m.V, m.F, 4, f, all(m, 1), &st_all);
  const auto got = extract_contours(m.V, m.F, 4, f, all(m, 0), &st_none);
  REQUIRE(ref.size() == 1);
  REQUIRE(got.size() == 1);
  REQUIRE(got[0].points.size() == ref[0].points.size());
  for (std::size_t i = 0; i < ref[0].points.size(); ++i) REQUIRE(got[0].points[i] == ref[0].points[i]);
  CHECK(st_none.segments == st_all.segments);
  CHECK(st_none.faces_refined < m.F.rows() / 10);
  CHECK(st_none.samples_evaluated < st_all.samples_evaluated / 5);

  SECTION("a zero set crossing one edge twice, invisible at the corners, is reached from one candidate") {
    const Mesh g = square(20);  // h = 0.1; edge from vertex (10,10) to (11,10): (0,0)-(0.1,0)
    const FieldFn bump = field(g, circle(0.05, 0.0, 0.03));
    ContourStats st;
    CHECK(extract_contours(g.V, g.F, 8, bump, all(g, 0), &st).empty());
    CHECK(st.faces_refined == 0);
    CHECK(st.closure_rounds == 0);
    // One of the two faces at that edge is a candidate; the other is found through the edge samples.
    const MeshEdges E = mesh_edges(g.F);
    const int a = 10 * 21 + 10, b = a + 1;
    Index edge = -1;
    for (Index e = 0; e < E.size(); ++e)
      if (E.vertices[static_cast<std::size_t>(e)] == std::array<int, 2>{a, b}) edge = e;
    REQUIRE(edge >= 0);
    REQUIRE(E.faces[static_cast<std::size_t>(edge)].size() == 2);
    std::vector<char> cand = all(g, 0);
    cand[static_cast<std::size_t>(E.faces[static_cast<std::size_t>(edge)][1])] = 1;
    const auto cs = extract_contours(g.V, g.F, E, 8, bump, cand, &st);
    REQUIRE(cs.size() == 1);
    CHECK(cs[0].closed);
    CHECK(st.faces_refined == 2);
    CHECK(st.closure_rounds == 2);
    CHECK(signed_area(cs[0]) > 0.8 * kPi * 0.03 * 0.03);
    for (const Vec2& p : cs[0].points) CHECK((p - Vec2(0.05, 0)).norm() == Approx(0.03).margin(2e-3));
  }
}

TEST_CASE("zeros exactly at vertices and samples give valid polylines", "[contours]") {
  const Mesh m = square(40);  // vertices on x = 0
  for (const int n : {1, 2, 4}) {
    std::vector<ContourPolyline> cs;
    REQUIRE_NOTHROW(cs = extract_contours(m.V, m.F, n, field(m, [](double x, double) { return x; }), all(m, 0)));
    REQUIRE(cs.size() == 1);
    CHECK_FALSE(cs[0].closed);
    CHECK(cs[0].points.size() >= 41);
    for (const Vec2& p : cs[0].points) CHECK(p.x() == Approx(0).margin(1e-12));
    for (std::size_t i = 1; i < cs[0].points.size(); ++i) CHECK(cs[0].points[i] != cs[0].points[i - 1]);
    CHECK(cs[0].points.front().y() == -1);
    CHECK(cs[0].points.back().y() == 1);
  }
  // A field that is zero on a whole region (zero counts as positive).
  const auto cs = extract_contours(
      m.V, m.F, 4, field(m, [](double x, double y) { return std::max(0.0, x * x + y * y - 0.25) - 1e-3 * (x < 0); }),
      all(m, 1));
  CHECK(!cs.empty());
}

TEST_CASE("extract_contours rejects bad input", "[contours]") {
  const Mesh m = square(4);
  const FieldFn f = field(m, [](double x, double) { return x - 0.1; });
  try {
    extract_contours(m.V, m.F, 0, f, all(m, 0));
    FAIL("no throw");
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Config);
  }
  // Edge (0, 1) shared by three faces: its crossing has three segments.
  MatX2 V(5, 2);
  V << 0, 0, 1, 0, 0.5, 1, 0.5, -1, 0.6, 0.5;
  MatX3i F(3, 3);
  F << 0, 1, 2, 1, 0, 3, 0, 1, 4;
  const Mesh nm{V, F};
  try {
    extract_contours(V, F, 2, field(nm, [](double x, double) { return x - 0.45; }), {});
    FAIL("no throw");
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Internal);
  }
  CHECK_THROWS_AS(extract_contours(m.V, m.F, 2, [](Index, const Vec3&) { return std::nan(""); }, {}), Error);
}
