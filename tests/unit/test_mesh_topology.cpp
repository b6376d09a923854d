#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "../support/sample_paths.hpp"
#include "../support/test_meshes.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/mesh/mesh_io.hpp"
#include "inflatable/mesh/mesh_topology.hpp"
#include "inflatable/mesh/mesh_validation.hpp"
#include "inflatable/mesh/subdivision.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::Index;
using inflatable::MatX3;
using inflatable::Vec3;
using inflatable::mesh::loop_subdivide;
using inflatable::mesh::mesh_edges;
using inflatable::mesh::MeshEdges;
using inflatable::mesh::TriMesh;
using inflatable::testing::make_mesh;

namespace {

// Signed area of a closed polygon projected to z = 0.
double signed_area(const TriMesh& m, const std::vector<int>& loop) {
  double a = 0;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    const Vec3 p = m.V.row(loop[i]), q = m.V.row(loop[(i + 1) % loop.size()]);
    a += 0.5 * (p.x() * q.y() - q.x() * p.y());
  }
  return a;
}

double relative_radius_spread(const MatX3& V) {
  const Eigen::VectorXd r = V.rowwise().norm();
  return (r.maxCoeff() - r.minCoeff()) / r.maxCoeff();
}

}  // namespace

TEST_CASE("mesh_edges lists unique edges with their faces and the face sides", "[mesh_topology]") {
  const TriMesh g = inflatable::testing::grid(5, 4);
  const MeshEdges E = mesh_edges(g.F);
  CHECK(E.size() == 43);  // 16 horizontal + 15 vertical + 12 diagonals
  Index boundary = 0;
  for (Index e = 0; e < E.size(); ++e) {
    const auto& v = E.vertices[static_cast<std::size_t>(e)];
    CHECK(v[0] < v[1]);
    if (e > 0) CHECK(E.vertices[static_cast<std::size_t>(e - 1)] < v);
    CHECK((E.faces[static_cast<std::size_t>(e)].size() == 1 || E.faces[static_cast<std::size_t>(e)].size() == 2));
    boundary += E.is_boundary(e);
  }
  CHECK(boundary == 14);
  for (Index f = 0; f < g.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto& v = E.vertices[static_cast<std::size_t>(E.face_edges[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)])];
      const int a = g.F(f, k), b = g.F(f, (k + 1) % 3);
      CHECK(v == std::array<int, 2>{std::min(a, b), std::max(a, b)});
    }
}

TEST_CASE("boundary loops, components, Euler characteristic and genus", "[mesh_topology]") {
  using inflatable::mesh::boundary_loops;
  using inflatable::mesh::connected_components;
  using inflatable::mesh::euler_characteristic;
  using inflatable::mesh::genus;
  SECTION("grid: one counter-clockwise loop, chi 1, genus 0") {
    const TriMesh g = inflatable::testing::grid(5, 4);
    const auto loops = boundary_loops(g.F);
    REQUIRE(loops.size() == 1);
    CHECK(loops[0].size() == 14);
    CHECK(signed_area(g, loops[0]) == Approx(12.0));  // faces are CCW: the surface is on the left
    CHECK(euler_characteristic(g.F) == 1);
    CHECK(genus(1, 1) == 0);
    CHECK(connected_components(g.F).count == 1);
  }
  SECTION("annulus: two loops, chi 0, genus 0") {
    const TriMesh a = inflatable::testing::annulus(12, 3);
    const auto loops = boundary_loops(a.F);
    REQUIRE(loops.size() == 2);
    CHECK(loops[0].size() == 12);
    CHECK(loops[1].size() == 12);
    // Opposite orientations (outer and inner rim of a consistently oriented ring).
    CHECK(signed_area(a, loops[0]) * signed_area(a, loops[1]) < 0);
    CHECK(euler_characteristic(a.F) == 0);
    CHECK(genus(0, 2) == 0);
  }
  SECTION("closed surfaces") {
    CHECK(euler_characteristic(inflatable::testing::tetrahedron().F) == 2);
    CHECK(euler_characteristic(inflatable::testing::octahedron().F) == 2);
    CHECK(boundary_loops(inflatable::testing::octahedron().F).empty());
    const TriMesh t = inflatable::testing::torus(8, 6);
    CHECK(euler_characteristic(t.F) == 0);
    CHECK(genus(0, 0) == 1);
    CHECK(genus(-1, 1) == 1);  // a torus with one hole
  }
  SECTION("components and unreferenced vertices") {
    const TriMesh m = make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {9, 9, 9}, {5, 0, 0}, {6, 0, 0}, {5, 1, 0}},
                                {{{4, 5, 6}}, {{0, 1, 2}}});
    const auto c = connected_components(m.F);
    CHECK(c.count == 2);
    CHECK(c.face_label == std::vector<int>{0, 1});
    CHECK(inflatable::mesh::count_referenced_vertices(m.F) == 6);
    CHECK(euler_characteristic(m.F) == 2);  // two disks; the unreferenced vertex 3 is not counted
    CHECK(genus(2, 2, 2) == 0);
  }
  SECTION("vertex fans") {
    const TriMesh bow = make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}, {7, 7, 7}}, {{{0, 1, 2}}, {{0, 3, 4}}});
    CHECK(inflatable::mesh::vertex_fan_counts(bow.F, 6) == std::vector<int>{2, 1, 1, 1, 1, 0});
    for (const int n : inflatable::mesh::vertex_fan_counts(inflatable::testing::torus(8, 6).F, 48)) CHECK(n == 1);
  }
  SECTION("lilium: one boundary loop of 186 edges") {
    const TriMesh l = inflatable::mesh::read_mesh(inflatable::testing::shared_data("lilium.msh"));
    const auto loops = boundary_loops(l.F);
    REQUIRE(loops.size() == 1);
    CHECK(loops[0].size() == 186);
  }
}

TEST_CASE("loop_subdivide: counts, ordering and orientation", "[subdivision]") {
  const TriMesh g = inflatable::testing::bent_grid();
  const TriMesh s = loop_subdivide(g, 1);
  CHECK(s.V.rows() == 20 + 43);
  CHECK(s.F.rows() == 4 * 24);
  CHECK_NOTHROW(inflatable::mesh::validate_target_surface(s, "subdivided"));
  const TriMesh s2 = loop_subdivide(g, 2);
  CHECK(s2.F.rows() == 16 * 24);
  CHECK(loop_subdivide(g, 0).V == g.V);
  // Old vertices come first; edge points follow in mesh_edges order, between their two endpoints.
  const MeshEdges E = mesh_edges(g.F);
  for (Index e = 0; e < E.size(); ++e) {
    const Vec3 p = s.V.row(20 + e), a = g.V.row(E.vertices[static_cast<std::size_t>(e)][0]),
               b = g.V.row(E.vertices[static_cast<std::size_t>(e)][1]);
    CHECK((p - 0.5 * (a + b)).norm() < 0.5 * (a - b).norm());
  }
  // The corner triangle of face 0 keeps its orientation.
  const Vec3 n0 = (Vec3(g.V.row(g.F(0, 1))) - Vec3(g.V.row(g.F(0, 0)))).cross(Vec3(g.V.row(g.F(0, 2))) - Vec3(g.V.row(g.F(0, 0))));
  const Vec3 n1 = (Vec3(s.V.row(s.F(0, 1))) - Vec3(s.V.row(s.F(0, 0)))).cross(Vec3(s.V.row(s.F(0, 2))) - Vec3(s.V.row(s.F(0, 0))));
  CHECK(n0.dot(n1) > 0);

  const TriMesh lilium = inflatable::mesh::read_mesh(inflatable::testing::shared_data("lilium.msh"));
  const TriMesh ls = loop_subdivide(lilium, 1);
  CHECK(ls.F.rows() == 26360);
  CHECK(ls.V.rows() == 3389 + 9978);
}

TEST_CASE("loop_subdivide keeps planes planar and follows the boundary B-spline", "[subdivision]") {
  TriMesh g = inflatable::testing::grid(6, 5);
  SECTION("a tilted plane stays planar") {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
    for (Index v = 0; v < g.V.rows(); ++v) g.V.row(v) = (R * Vec3(g.V.row(v))).transpose() + Eigen::RowVector3d(1, -2, 5);
    const Vec3 n = R * Vec3(0, 0, 1);
    const double d = n.dot(Vec3(1, -2, 5));
    const TriMesh s = loop_subdivide(g, 3);
    for (Index v = 0; v < s.V.rows(); ++v) CHECK(std::abs(n.dot(Vec3(s.V.row(v))) - d) < 1e-12);
  }
  SECTION("boundary points depend only on the boundary polygon") {
    // Bend the boundary polygon out of plane, and move the interior in two different ways.
    for (Index v = 0; v < g.V.rows(); ++v) g.V(v, 2) = 0.1 * g.V(v, 0) * g.V(v, 0) - 0.2 * g.V(v, 1);
    TriMesh h = g;
    for (Index v = 0; v < g.V.rows(); ++v) {
      const bool interior = g.V(v, 0) > 0 && g.V(v, 0) < 5 && g.V(v, 1) > 0 && g.V(v, 1) < 4;
      if (interior) h.V(v, 2) += 3.0 + v;
    }
    const TriMesh sg = loop_subdivide(g, 1), sh = loop_subdivide(h, 1);
    const auto loop = inflatable::mesh::boundary_loops(g.F)[0];
    const MeshEdges E = mesh_edges(g.F);
    for (std::size_t i = 0; i < loop.size(); ++i) {
      const int p = loop[(i + loop.size() - 1) % loop.size()], v = loop[i], q = loop[(i + 1) % loop.size()];
      const Vec3 spline = (Vec3(g.V.row(p)) + 6 * Vec3(g.V.row(v)) + Vec3(g.V.row(q))) / 8;
      CHECK((Vec3(sg.V.row(v)) - spline).norm() < 1e-12);
      CHECK(sh.V.row(v) == sg.V.row(v));
    }
    for (Index e = 0; e < E.size(); ++e) {
      if (!E.is_boundary(e)) continue;
      const auto& ab = E.vertices[static_cast<std::size_t>(e)];
      CHECK((Vec3(sg.V.row(g.V.rows() + e)) - 0.5 * (Vec3(g.V.row(ab[0])) + Vec3(g.V.row(ab[1])))).norm() < 1e-12);
      CHECK(sh.V.row(g.V.rows() + e) == sg.V.row(g.V.rows() + e));
    }
    // The side y = 0 (control points x = 0..5, z = 0.1 x^2 - 0) stays in its plane y = 0 wherever the
    // cubic B-spline depends on that side's points only: x in [1, 4], 3 x 8 + 1 points after 3 levels.
    const TriMesh s3 = loop_subdivide(g, 3);
    const auto loops3 = inflatable::mesh::boundary_loops(s3.F);
    REQUIRE(loops3.size() == 1);
    CHECK(loops3[0].size() == 8 * loop.size());
    int on_side = 0;
    for (const int v : loops3[0])
      if (s3.V(v, 1) < 0.5 && s3.V(v, 0) > 1 - 1e-9 && s3.V(v, 0) < 4 + 1e-9) {
        CHECK(std::abs(s3.V(v, 1)) < 1e-12);
        ++on_side;
      }
    CHECK(on_side == 25);
  }
}

TEST_CASE("loop_subdivide rounds an octahedron toward a sphere", "[subdivision]") {
  const TriMesh o = inflatable::testing::octahedron();
  // Linear (midpoint) subdivision keeps the flat faces: radii from 1/sqrt(3) at face centres to 1.
  TriMesh lin = o;
  for (int l = 0; l < 4; ++l) {
    const MeshEdges E = mesh_edges(lin.F);
    TriMesh next = loop_subdivide(lin, 1);
    next.V.topRows(lin.V.rows()) = lin.V;
    for (Index e = 0; e < E.size(); ++e)
      next.V.row(lin.V.rows() + e) =
          0.5 * (lin.V.row(E.vertices[static_cast<std::size_t>(e)][0]) + lin.V.row(E.vertices[static_cast<std::size_t>(e)][1]));
    lin = next;
  }
  const TriMesh s = loop_subdivide(o, 4);
  CHECK(s.V.rows() == lin.V.rows());
  CHECK(relative_radius_spread(lin.V) > 0.35);
  CHECK(relative_radius_spread(s.V) < 0.07);
  CHECK(inflatable::mesh::surface_report(s).euler == 2);
}

TEST_CASE("loop_subdivide rejects bad arguments", "[subdivision]") {
  try {
    loop_subdivide(inflatable::testing::grid(3, 3), -1);
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Config);
  }
  const TriMesh fin = make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}}, {{{0, 1, 2}}, {{1, 0, 3}}, {{0, 1, 4}}});
  try {
    loop_subdivide(fin, 1);
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Input);
    CHECK_THAT(std::string(e.what()), Catch::Contains("non-manifold edge (0, 1) is shared by 3 faces"));
  }
}
