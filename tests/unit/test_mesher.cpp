#include <catch2/catch.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <cmath>
#include <set>
#include <string>

#include "inflatable/core/error.hpp"
#include "inflatable/sheet/layout_io.hpp"
#include "inflatable/sheet/mesher.hpp"
#include "../support/sheet_angles.hpp"

using namespace inflatable;
using namespace inflatable::sheet;
using inflatable::testing::min_angle_deg;
using inflatable::testing::min_wall_angle_deg;

namespace {

Polyline line(Vec2 a, Vec2 b) { return Polyline{{a, b}, false}; }

// 100 x 100 mm square, two straight walls (strips 30..35 and 65..70 across the square, each bounded by two
// lines from the bottom edge to the top edge) marked by fused seeds.
Layout two_wall_square() {
  Layout l;
  l.source = "square";
  l.boundary.push_back({{{0, 0}, {100, 0}, {100, 100}, {0, 100}}, true});
  for (double x : {30.0, 35.0, 65.0, 70.0}) l.walls.push_back(line({x, 0}, {x, 100}));
  l.fused_seeds = {{32.5, 50}, {67.5, 50}};
  return l;
}

double tri_area(const SheetMesh& m, Index f) {
  const Vec2 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
  return 0.5 * ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
}

std::string mesh_error(const Layout& l, const MeshingOptions& o = {}) {
  try {
    mesh_layout(l, o);
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Input);
    return e.what();
  }
  FAIL("no error thrown");
  return "";
}

bool on_curve(const Vec2& p) {
  const double eps = 1e-9;
  for (double x : {0.0, 30.0, 35.0, 65.0, 70.0, 100.0})
    if (std::abs(p.x() - x) < eps) return true;
  return std::abs(p.y()) < eps || std::abs(p.y() - 100) < eps;
}

}  // namespace

TEST_CASE("mesher: square with two straight walls", "[mesher]") {
  const Layout l = two_wall_square();
  MeshingOptions o;
  o.max_area_mm2 = 4.0;
  const SheetMesh m = mesh_layout(l, o);
  REQUIRE(m.num_faces() > 100);
  REQUIRE(m.fused.size() == static_cast<std::size_t>(m.num_vertices()));
  double area = 0, wall_area = 0;
  Index tube_faces = 0, good = 0;
  double worst = 180;
  std::set<Index> wall_vertices;
  for (Index f = 0; f < m.num_faces(); ++f) {
    const double a = tri_area(m, f);
    REQUIRE(a > 0);  // CCW
    area += a;
    const Vec2 c = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))) / 3.0;
    const bool in_wall = (c.x() > 30 && c.x() < 35) || (c.x() > 65 && c.x() < 70);
    CHECK(m.is_wall_face(f) == in_wall);
    if (m.is_wall_face(f)) {
      wall_area += a;
      for (int i = 0; i < 3; ++i) wall_vertices.insert(m.F(f, i));
      CHECK(a <= 0.5 * 5 * 100 + 1e-9);
    } else {
      ++tube_faces;
      CHECK(!(m.fused[m.F(f, 0)] && m.fused[m.F(f, 1)] && m.fused[m.F(f, 2)]));
      const double ang = min_angle_deg(m, f);
      worst = std::min(worst, ang);
      if (ang >= 20.0 - 1e-6) ++good;
      CHECK(a <= o.max_area_mm2 * (1 + 1e-9));
    }
  }
  CHECK(area == Approx(1e4).epsilon(1e-12));
  CHECK(wall_area == Approx(1e3).epsilon(1e-12));
  for (Index v : wall_vertices) CHECK(on_curve(m.V.row(v)));  // walls: no interior vertex
  for (Index v = 0; v < m.num_vertices(); ++v) CHECK(static_cast<bool>(m.fused[v]) == on_curve(m.V.row(v)));
  // Quality: Delaunay refinement guarantees ~20 deg; the spurious-edge splits may cost a little next to
  // the walls.
  INFO("tube faces " << tube_faces << ", >= 20 deg: " << good << ", worst " << worst);
  CHECK(static_cast<double>(good) >= 0.97 * static_cast<double>(tube_faces));
  CHECK(worst >= 10.0);
}

TEST_CASE("mesher: zero-width fusing lines and interior wall vertices option", "[mesher]") {
  Layout l = two_wall_square();
  l.walls.push_back(line({80, 20}, {80, 80}));  // dangling line inside the right channel
  MeshingOptions o;
  o.max_area_mm2 = 4.0;
  o.wall_interior_vertices = true;
  const SheetMesh m = mesh_layout(l, o);
  Index on_line = 0, interior_wall = 0;
  for (Index v = 0; v < m.num_vertices(); ++v) {
    const Vec2 p = m.V.row(v);
    if (std::abs(p.x() - 80) < 1e-9 && p.y() >= 20 && p.y() <= 80) {
      ++on_line;
      CHECK(m.fused[v]);
    }
    if ((p.x() > 30 && p.x() < 35 && p.y() > 0 && p.y() < 100)) {
      ++interior_wall;
      CHECK(m.fused[v]);
    }
  }
  CHECK(on_line >= 10);
  CHECK(interior_wall > 0);
  for (Index f = 0; f < m.num_faces(); ++f) {
    const Vec2 c = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))) / 3.0;
    const bool in_wall = (c.x() > 30 && c.x() < 35) || (c.x() > 65 && c.x() < 70);
    CHECK(m.is_wall_face(f) == in_wall);
  }
}

TEST_CASE("mesher: holes from seeds and boundary loops", "[mesher]") {
  Layout l;
  l.boundary.push_back({{{0, 0}, {10, 0}, {10, 10}, {0, 10}}, true});
  l.boundary.push_back({{{1, 1}, {1, 3}, {3, 3}, {3, 1}}, true});   // hole by boundary loop
  l.walls.push_back({{{6, 6}, {8, 6}, {8, 8}, {6, 8}}, true});      // hole by seed
  l.hole_seeds = {{7, 7}};
  MeshingOptions o;
  o.max_area_mm2 = 0.2;
  const SheetMesh m = mesh_layout(l, o);
  double area = 0;
  for (Index f = 0; f < m.num_faces(); ++f) area += tri_area(m, f);
  CHECK(area == Approx(100 - 4 - 4).epsilon(1e-12));
}

TEST_CASE("mesher: invalid layouts", "[mesher]") {
  SECTION("crossing curves") {
    Layout l = two_wall_square();
    l.walls.push_back(line({40, 40}, {60, 60}));
    l.walls.push_back(line({40, 60}, {60, 40}));
    CHECK_THAT(mesh_error(l), Catch::Contains("square: walls[4] and walls[5] cross near (50, 50)"));
  }
  SECTION("curve crossing a wall line") {
    Layout l = two_wall_square();
    l.walls.push_back(line({20, 50}, {40, 50}));
    CHECK_THAT(mesh_error(l), Catch::Contains("walls[0] and walls[4] cross near (30, 50)"));
  }
  SECTION("self-intersection") {
    Layout l = two_wall_square();
    l.walls.push_back({{{10, 10}, {20, 20}, {20, 10}, {10, 20}}, false});
    CHECK_THAT(mesh_error(l), Catch::Contains("walls[4] intersects itself near (15, 15)"));
  }
  SECTION("overlapping curves") {
    Layout l = two_wall_square();
    l.walls.push_back(line({30, 10}, {30, 20}));
    CHECK_THAT(mesh_error(l), Catch::Contains("walls[0] and walls[4] cross near (30, 15)"));
  }
  SECTION("seed outside") {
    Layout l = two_wall_square();
    l.fused_seeds.push_back({150, 50});
    CHECK_THAT(mesh_error(l), Catch::Contains("square: fused seed 2 at (150, 50) lies outside the sheet outline"));
  }
  SECTION("open boundary") {
    Layout l = two_wall_square();
    l.boundary[0].closed = false;
    CHECK_THAT(mesh_error(l), Catch::Contains("boundary[0]: open boundary"));
  }
  SECTION("no boundary") {
    Layout l = two_wall_square();
    l.boundary.clear();
    CHECK_THAT(mesh_error(l), Catch::Contains("no boundary"));
  }
  SECTION("conflicting seeds") {
    Layout l = two_wall_square();
    l.hole_seeds.push_back({33, 10});
    CHECK_THAT(mesh_error(l), Catch::Contains("conflicting seeds (fused seed 0 and hole seed 0)"));
  }
  SECTION("seed on a curve") {
    Layout l = two_wall_square();
    l.tube_seeds.push_back({30, 50});
    CHECK_THAT(mesh_error(l), Catch::Contains("tube seed 0 at (30, 50) lies on a curve"));
  }
  SECTION("unseeded region too thin to inflate") {
    Layout l = two_wall_square();
    l.walls.push_back(line({80, 0}, {80, 100}));
    l.walls.push_back(line({80.05, 0}, {80.05, 100}));
    CHECK_THAT(mesh_error(l, MeshingOptions{4.0, 20.0, false, 0.3}),
               Catch::Contains("has no seed and is too thin to be an air channel"));
    // With a tube seed the channel is forced to get unfused vertices.
    l.tube_seeds.push_back({80.025, 50});
    const SheetMesh m = mesh_layout(l, MeshingOptions{4.0, 20.0, false, 0.3});
    for (Index f = 0; f < m.num_faces(); ++f) {
      const Vec2 c = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))) / 3.0;
      if (c.x() > 80 && c.x() < 80.05) CHECK_FALSE(m.is_wall_face(f));
    }
  }
  SECTION("bad options") {
    MeshingOptions o;
    o.min_angle_deg = 40;
    CHECK_THROWS_AS(mesh_layout(two_wall_square(), o), Error);
  }
}

TEST_CASE("mesher: forward design example", "[mesher]") {
  const std::string d = INFLATABLE_SHARED_DATA;
  const Layout l = read_curve_drawing(d + "/forward_design_curves.obj", d + "/forward_design_fused_points.txt",
                                      d + "/forward_design_hole_points.txt");
  const auto t0 = std::chrono::steady_clock::now();
  const SheetMesh m = mesh_layout(l);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  Index wall = 0, tube = 0, unfused = 0;
  double area = 0;
  for (Index f = 0; f < m.num_faces(); ++f) {
    REQUIRE(tri_area(m, f) > 0);
    area += tri_area(m, f);
    (m.is_wall_face(f) ? wall : tube) += 1;
  }
  for (char c : m.fused) unfused += c ? 0 : 1;
  WARN("forward design: V = " << m.num_vertices() << ", F = " << m.num_faces() << " (wall " << wall << ", tube "
                              << tube << "), unfused V = " << unfused << ", area " << area << ", " << secs << " s");
  CHECK(wall > 0);
  CHECK(tube > 0);
  CHECK(area < M_PI * 9.0003 * 9.0003);
  CHECK(area > 0.8 * M_PI * 9 * 9);

  // The sheet OBJ round trip keeps every fused flag of a real mesh.
  const auto dir = std::filesystem::temp_directory_path() / ("inflatable_test_mesher_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "forward_sheet.obj").string();
  {
    std::ofstream out(path);
    write_sheet_obj(m, out);
  }
  const SheetMesh r = read_sheet_obj(path);
  CHECK(r.V == m.V);
  CHECK(r.fused == m.fused);
  CHECK(r.num_faces() == m.num_faces());
  std::filesystem::remove_all(dir);
}

TEST_CASE("mesher: the wall angle option refines the forward design's walls to the angle bound", "[mesher]") {
  // Walls are meshed from their outline by default, which leaves slivers in the drawn walls; with
  // wall_min_angle they are refined for the angle bound too (as trace meshes its sheets).
  const std::string d = INFLATABLE_SHARED_DATA;
  const Layout l = read_curve_drawing(d + "/forward_design_curves.obj", d + "/forward_design_fused_points.txt",
                                      d + "/forward_design_hole_points.txt");
  MeshingOptions o;
  o.max_area_mm2 = 0.05;
  const double plain = min_wall_angle_deg(mesh_layout(l, o));
  o.wall_min_angle = true;
  const double refined = min_wall_angle_deg(mesh_layout(l, o));
  INFO("smallest wall angle: outline only " << plain << " deg, refined " << refined << " deg");
  CHECK(plain < 10.0);
  CHECK(refined >= 20.0 - 1e-6);
}

TEST_CASE("mesher: large refined square (benchmark)", "[.][bench][mesher]") {
  Layout l = two_wall_square();
  MeshingOptions o;
  o.max_area_mm2 = 0.045;
  const auto t0 = std::chrono::steady_clock::now();
  const SheetMesh m = mesh_layout(l, o);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  Index unfused = 0;
  for (char c : m.fused) unfused += c ? 0 : 1;
  WARN("large square: V = " << m.num_vertices() << ", F = " << m.num_faces() << ", sim DoF = "
                            << 3 * (m.num_vertices() + unfused) << ", " << secs << " s");
  CHECK(m.num_vertices() > 100000);
}
