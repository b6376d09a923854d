#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include "inflatable/core/error.hpp"
#include "inflatable/sheet/layout_io.hpp"

using namespace inflatable;
using namespace inflatable::sheet;

namespace {

std::filesystem::path layout_test_dir() {
  const auto dir = std::filesystem::temp_directory_path() / ("inflatable_test_layout_io_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

std::string write_layout_text(const std::string& name, const std::string& text) {
  const std::string path = (layout_test_dir() / name).string();
  std::ofstream(path) << text;
  return path;
}

template <class F>
std::string input_error(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Input);
    return e.what();
  }
  FAIL("no error thrown");
  return "";
}

double polygon_area(const std::vector<Vec2>& p) {
  double a = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec2& u = p[i];
    const Vec2& v = p[(i + 1) % p.size()];
    a += u.x() * v.y() - u.y() * v.x();
  }
  return 0.5 * a;
}

const std::string kData = INFLATABLE_SHARED_DATA;

}  // namespace

TEST_CASE("read_curve_drawing on the forward design example", "[layout_io]") {
  const Layout l = read_curve_drawing(kData + "/forward_design_curves.obj", kData + "/forward_design_fused_points.txt",
                                      kData + "/forward_design_hole_points.txt");
  REQUIRE(l.boundary.size() == 1);
  CHECK(l.boundary[0].closed);
  CHECK(l.boundary[0].points.size() == 48);
  CHECK(polygon_area(l.boundary[0].points) > 0);  // CCW
  std::size_t open = 0, closed = 0, points = l.boundary[0].points.size();
  for (const Polyline& w : l.walls) {
    (w.closed ? closed : open) += 1;
    points += w.points.size();
  }
  CHECK(open == 23);
  CHECK(closed == 3);
  CHECK(points == 679);  // every vertex of the drawing is used exactly once
  REQUIRE(l.fused_seeds.size() == 1);
  CHECK(l.fused_seeds[0] == Vec2(0, 0));
  REQUIRE(l.hole_seeds.size() == 1);
  CHECK(l.hole_seeds[0] == Vec2(0, 1));
}

TEST_CASE("read_curve_drawing: boundary with walls attached, and errors", "[layout_io]") {
  SECTION("walls ending on boundary vertices") {
    // square 0..10 with a wall from (5,0) to (5,10) through (5,5); split into two loops by the wall.
    const std::string p = write_layout_text("attached.obj",
                                            "v 0 0 0\nv 5 0 0\nv 10 0 0\nv 10 10 0\nv 5 10 0\nv 0 10 0\nv 5 5 0\n"
                                            "l 1 2 3 4 5 6 1\nl 2 7 5\n");
    const Layout l = read_curve_drawing(p);
    REQUIRE(l.boundary.size() == 1);
    CHECK(l.boundary[0].points.size() == 6);
    CHECK(polygon_area(l.boundary[0].points) == Approx(100));
    REQUIRE(l.walls.size() == 1);
    CHECK(l.walls[0].points.size() == 3);
    CHECK_FALSE(l.walls[0].closed);
  }
  SECTION("open boundary") {
    const std::string p = write_layout_text("open.obj", "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nl 1 2 3 4\n");
    CHECK_THAT(input_error([&] { read_curve_drawing(p); }), Catch::Contains("open boundary"));
  }
  SECTION("curve outside the outline") {
    const std::string p = write_layout_text("outside.obj",
                                            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 5 5 0\nv 6 6 0\nl 1 2 3 4 1\nl 5 6\n");
    CHECK_THAT(input_error([&] { read_curve_drawing(p); }), Catch::Contains("open boundary"));
  }
  SECTION("nonzero z") {
    const std::string p = write_layout_text("z.obj", "v 0 0 0\nv 1 0 0.5\nv 1 1 0\nl 1 2 3 1\n");
    CHECK_THAT(input_error([&] { read_curve_drawing(p); }), Catch::Contains("z.obj: line 2: vertex 2 has z ="));
  }
  SECTION("malformed point file") {
    const std::string obj = write_layout_text("sq.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nl 1 2 3 4 1\n");
    const std::string pts = write_layout_text("pts.txt", "# seeds\n\n0.5 0.5\n0.2 x\n");
    CHECK_THAT(input_error([&] { read_curve_drawing(obj, pts); }), Catch::Contains("pts.txt: line 4: expected two finite numbers"));
    const std::string good = write_layout_text("good.txt", "# seeds\n\n0.5 0.5  # centre\n");
    CHECK(read_curve_drawing(obj, good).fused_seeds.size() == 1);
  }
  SECTION("missing point file") {
    const std::string obj = write_layout_text("sq2.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nl 1 2 3 1\n");
    CHECK_THAT(input_error([&] { read_curve_drawing(obj, "", "/nonexistent/holes.txt"); }),
               Catch::Contains("/nonexistent/holes.txt: cannot open file"));
  }
}

TEST_CASE("layout JSON round trip and validation", "[layout_io]") {
  Layout l;
  l.boundary.push_back({{{0, 0}, {100, 0}, {100, 100}, {0, 100}}, true});
  l.walls.push_back({{{10, 0}, {10.123456789012345, 100}}, false});
  l.walls.push_back({{{40, 40}, {60, 40}, {50, 1.0 / 3.0}}, true});
  l.fused_seeds = {{50, 30}};
  l.hole_seeds = {{5, 5}};
  l.tube_seeds = {{80, 80}, {90, 90}};
  l.spacing_mm = 12.5;
  std::ostringstream os;
  write_layout_json(l, os);
  const std::string path = write_layout_text("layout.json", os.str());
  const Layout r = read_layout_json(path);
  REQUIRE(r.boundary.size() == 1);
  CHECK(r.boundary[0].points == l.boundary[0].points);
  REQUIRE(r.walls.size() == 2);
  for (int i = 0; i < 2; ++i) {
    CHECK(r.walls[i].points == l.walls[i].points);
    CHECK(r.walls[i].closed == l.walls[i].closed);
  }
  CHECK(r.fused_seeds == l.fused_seeds);
  CHECK(r.hole_seeds == l.hole_seeds);
  CHECK(r.tube_seeds == l.tube_seeds);
  CHECK(r.spacing_mm == 12.5);
  CHECK(r.source == path);

  const std::string head = R"({"format": "inflatable-layout", "version": 1, )";
  const std::string sq = R"("boundary": [[[0,0],[1,0],[1,1]]], )";
  SECTION("unknown units") {
    const std::string p = write_layout_text("cm.json", head + R"("units": "cm", )" + sq + R"("walls": [], "seeds": {}})");
    CHECK_THAT(input_error([&] { read_layout_json(p); }), Catch::Contains("cm.json: units: unsupported units \"cm\""));
  }
  SECTION("missing key") {
    const std::string p = write_layout_text("nowalls.json", head + R"("units": "mm", )" + sq + R"("seeds": {}})");
    CHECK_THAT(input_error([&] { read_layout_json(p); }), Catch::Contains("nowalls.json: (top level): missing key \"walls\""));
  }
  SECTION("not a finite number") {
    const std::string p = write_layout_text(
        "nan.json", head + R"("units": "mm", )" + sq + R"("walls": [{"points": [[0,0],[1,null]], "closed": false}], "seeds": {}})");
    CHECK_THAT(input_error([&] { read_layout_json(p); }), Catch::Contains("nan.json: walls[0].points[1][1]: not a finite number"));
  }
  SECTION("overflowing number") {
    const std::string p = write_layout_text(
        "big.json", head + R"("units": "mm", )" + sq + R"("walls": [{"points": [[0,0],[1,1e999]], "closed": false}], "seeds": {}})");
    CHECK_THAT(input_error([&] { read_layout_json(p); }), Catch::Contains("big.json: "));
  }
  SECTION("wrong format") {
    const std::string p = write_layout_text("fmt.json", R"({"format": "x"})");
    CHECK_THAT(input_error([&] { read_layout_json(p); }), Catch::Contains("fmt.json: format: expected \"inflatable-layout\""));
  }
  SECTION("bad JSON") {
    const std::string p = write_layout_text("bad.json", "{");
    CHECK_THAT(input_error([&] { read_layout_json(p); }), Catch::Contains("bad.json: invalid JSON"));
  }
}

TEST_CASE("sheet OBJ round trip keeps positions, faces and fused flags", "[layout_io]") {
  // 4x4 grid of vertices on [0,3]^2, 18 triangles. Fused: boundary, a wall square, and a zero-width line.
  SheetMesh m;
  m.V.resize(16, 2);
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) m.V.row(4 * j + i) << i * 1.1 + 1e-13 * j, j / 3.0;
  std::vector<std::array<int, 3>> tris;
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) {
      const int a = 4 * j + i;
      tris.push_back({a, a + 1, a + 5});
      tris.push_back({a, a + 5, a + 4});
    }
  m.F.resize(static_cast<Index>(tris.size()), 3);
  for (std::size_t f = 0; f < tris.size(); ++f) m.F.row(static_cast<Index>(f)) << tris[f][0], tris[f][1], tris[f][2];
  m.fused.assign(16, 0);
  for (int v : {0, 1, 2, 3, 4, 7, 8, 11, 12, 13, 14, 15}) m.fused[v] = 1;
  SECTION("interior zero-width line") {
    m.fused[5] = 1;
    m.fused[10] = 1;  // edge 5-10 is a diagonal between two tube faces
  }
  SECTION("isolated fused vertex") { m.fused[6] = 1; }
  std::ostringstream os;
  write_sheet_obj(m, os);
  const SheetMesh r = read_sheet_obj(write_layout_text("sheet.obj", os.str()));
  REQUIRE(r.num_vertices() == 16);
  CHECK(r.V == m.V);
  REQUIRE(r.num_faces() == m.num_faces());
  // Faces are regrouped (wall first), so compare as sets.
  std::vector<std::array<int, 3>> a, b;
  for (Index f = 0; f < m.num_faces(); ++f) {
    a.push_back({m.F(f, 0), m.F(f, 1), m.F(f, 2)});
    b.push_back({r.F(f, 0), r.F(f, 1), r.F(f, 2)});
  }
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  CHECK(a == b);
  CHECK(r.fused == m.fused);
}

TEST_CASE("read_sheet_obj orientation and group rules", "[layout_io]") {
  const std::string verts = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
  SECTION("all clockwise faces are flipped") {
    const SheetMesh m = read_sheet_obj(write_layout_text("cw.obj", verts + "g tube\nf 1 3 2\nf 1 4 3\n"));
    for (Index f = 0; f < 2; ++f) {
      const Vec2 e1 = m.V.row(m.F(f, 1)) - m.V.row(m.F(f, 0)), e2 = m.V.row(m.F(f, 2)) - m.V.row(m.F(f, 0));
      CHECK(e1.x() * e2.y() - e1.y() * e2.x() > 0);
    }
    for (char c : m.fused) CHECK(c == 1);  // all on the boundary
  }
  SECTION("mixed orientation") {
    CHECK_THAT(input_error([&] { read_sheet_obj(write_layout_text("mixed.obj", verts + "g tube\nf 1 2 3\nf 1 4 3\n")); }),
               Catch::Contains("mixed face orientation"));
  }
  SECTION("unknown group") {
    CHECK_THAT(input_error([&] { read_sheet_obj(write_layout_text("grp.obj", verts + "g foo\nf 1 2 3\nf 1 3 4\n")); }),
               Catch::Contains("grp.obj: line 6: face 1 is in group 'foo'"));
  }
  SECTION("nonzero z") {
    CHECK_THAT(input_error([&] { read_sheet_obj(write_layout_text("z3.obj", "v 0 0 1\nv 1 0 0\nv 1 1 0\ng tube\nf 1 2 3\n")); }),
               Catch::Contains("z3.obj: line 1: vertex 1 has z"));
  }
}
