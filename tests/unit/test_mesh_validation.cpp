#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>

#include "../support/sample_paths.hpp"
#include "../support/test_meshes.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/mesh/mesh_io.hpp"
#include "inflatable/mesh/mesh_validation.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::mesh::SurfaceReport;
using inflatable::mesh::TriMesh;
using inflatable::mesh::validate_target_surface;
using inflatable::testing::make_mesh;

namespace {

std::string rejection(const TriMesh& m) {
  try {
    validate_target_surface(m, "t.obj");
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Input);
    return e.what();
  }
  FAIL("validate_target_surface accepted the mesh");
  return "";
}

// Two triangles sharing edge 1-2 (a unit square split along its diagonal).
TriMesh square() { return make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}, {{{0, 1, 2}}, {{2, 1, 3}}}); }

}  // namespace

TEST_CASE("validate_target_surface accepts disks and annuli", "[mesh_validation]") {
  CHECK_NOTHROW(validate_target_surface(square(), "square"));
  CHECK_NOTHROW(validate_target_surface(inflatable::testing::bent_grid(), "grid"));
  CHECK_NOTHROW(validate_target_surface(inflatable::testing::annulus(12, 3), "annulus"));
  CHECK_NOTHROW(validate_target_surface(inflatable::mesh::read_mesh(inflatable::testing::shared_data("lilium.msh")), "lilium"));
  TriMesh extra = square();  // an unreferenced vertex is allowed
  extra.V.conservativeResize(5, 3);
  extra.V.row(4) << 7, 7, 7;
  CHECK_NOTHROW(validate_target_surface(extra, "extra"));
}

TEST_CASE("validate_target_surface names the first problem", "[mesh_validation]") {
  SECTION("no faces") { CHECK(rejection(make_mesh({{0, 0, 0}}, {})) == "t.obj: mesh has no faces"); }
  SECTION("NaN vertex") {
    TriMesh m = square();
    m.V(3, 1) = std::numeric_limits<double>::quiet_NaN();
    m.F(0, 2) = 9;  // a later rule also broken: the first one is reported
    CHECK_THAT(rejection(m), Catch::StartsWith("t.obj: vertex 3 has a non-finite coordinate (1, nan, 0)"));
  }
  SECTION("index out of range") {
    TriMesh m = square();
    m.F(1, 2) = 4;
    CHECK(rejection(m) == "t.obj: face 1: vertex index 4 out of range (mesh has 4 vertices)");
  }
  SECTION("repeated vertex") {
    TriMesh m = square();
    m.F.row(1) << 2, 3, 3;
    CHECK(rejection(m) == "t.obj: face 1 repeats vertex 3 (2, 3, 3)");
  }
  SECTION("zero area") {
    TriMesh m = square();
    m.V.row(3) << 0.5, 0.5, 0;  // on the diagonal 1-2
    CHECK(rejection(m) == "t.obj: face 1 has zero area");
  }
  SECTION("duplicate face") {
    TriMesh m = make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}, {{{0, 1, 2}}, {{2, 1, 3}}, {{2, 1, 0}}});
    CHECK(rejection(m) == "t.obj: faces 0 and 2 are duplicates (vertices 0, 1, 2)");
  }
  SECTION("three faces on an edge") {
    TriMesh m = make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}}, {{{0, 1, 2}}, {{1, 0, 3}}, {{0, 1, 4}}});
    CHECK(rejection(m) == "t.obj: non-manifold edge (0, 1) is shared by 3 faces (0, 1, 2)");
  }
  SECTION("bow-tie vertex") {
    TriMesh m = make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}}, {{{0, 1, 2}}, {{0, 3, 4}}});
    CHECK(rejection(m) == "t.obj: non-manifold vertex 0: its faces form 2 fans that meet only at the vertex");
  }
  SECTION("two triangles flipped against each other") {
    TriMesh m = square();
    m.F.row(1) << 1, 2, 3;
    CHECK(rejection(m) == "t.obj: faces 0 and 1 are inconsistently oriented (both traverse edge 1 -> 2)");
  }
  SECTION("two components") {
    TriMesh m = make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {5, 0, 0}, {6, 0, 0}, {5, 1, 0}}, {{{0, 1, 2}}, {{3, 4, 5}}});
    CHECK(rejection(m) == "t.obj: 2 connected components; flatten needs one piece");
  }
  SECTION("closed tetrahedron and closed torus") {
    CHECK(rejection(inflatable::testing::tetrahedron()) == "t.obj: closed surface; cut it open first");
    CHECK(rejection(inflatable::testing::torus(8, 6)) == "t.obj: closed surface; cut it open first");
  }
  SECTION("torus with a boundary") {
    TriMesh m = inflatable::testing::torus(8, 6);
    m.F.row(5) = m.F.row(m.F.rows() - 1);  // drop face 5
    m.F.conservativeResize(m.F.rows() - 1, 3);
    CHECK(rejection(m) == "t.obj: genus 1; cut it open first");
  }
}

TEST_CASE("surface_report summarizes a mesh", "[mesh_validation]") {
  TriMesh g = inflatable::testing::grid(5, 4);
  g.V.conservativeResize(21, 3);
  g.V.row(20) << 100, 100, 100;  // unreferenced: not in the bbox
  const SurfaceReport r = inflatable::mesh::surface_report(g);
  CHECK(r.num_vertices == 21);
  CHECK(r.unreferenced_vertices == 1);
  CHECK(r.num_faces == 24);
  CHECK(r.num_edges == 43);
  CHECK(r.boundary_edges == 14);
  CHECK(r.boundary_loops == 1);
  CHECK(r.components == 1);
  CHECK(r.euler == 1);
  CHECK(r.genus == 0);
  CHECK(r.area == Approx(12.0));
  CHECK(r.bbox_min == inflatable::Vec3(0, 0, 0));
  CHECK(r.bbox_max == inflatable::Vec3(4, 3, 0));
  CHECK(inflatable::mesh::describe(r) ==
        "21 vertices (1 unreferenced), 24 faces, 43 edges, 1 boundary loop (14 edges), 1 component, euler 1, genus 0, "
        "area 12, bbox 4 x 3 x 0");
  const SurfaceReport t = inflatable::mesh::surface_report(inflatable::testing::torus(8, 6));
  CHECK(t.euler == 0);
  CHECK(t.boundary_loops == 0);
  CHECK(t.genus == 1);
}

TEST_CASE("surface_report of lilium matches the reference table", "[mesh_validation]") {
  const SurfaceReport r =
      inflatable::mesh::surface_report(inflatable::mesh::read_mesh(inflatable::testing::shared_data("lilium.msh")));
  CHECK(r.num_vertices == 3389);
  CHECK(r.num_faces == 6590);
  CHECK(r.boundary_loops == 1);
  CHECK(r.boundary_edges == 186);
  CHECK(r.euler == 1);
  CHECK(r.genus == 0);
  CHECK(r.unreferenced_vertices == 0);
}
