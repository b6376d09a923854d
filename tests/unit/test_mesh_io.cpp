#include <catch2/catch.hpp>

#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "../support/sample_paths.hpp"
#include "../support/test_meshes.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/mesh/mesh_io.hpp"
#include "inflatable/mesh/ply_writer.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::Index;
using inflatable::MatX3;
using inflatable::Vec3;
using inflatable::mesh::MeshFormat;
using inflatable::mesh::read_mesh;
using inflatable::mesh::TriMesh;
using inflatable::mesh::write_mesh;

namespace {

std::filesystem::path io_dir() {
  const auto dir = std::filesystem::temp_directory_path() / ("inflatable_test_mesh_io_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

std::string write_bytes(const std::string& name, const std::string& bytes) {
  const std::string path = (io_dir() / name).string();
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string input_error(const std::string& path) {
  try {
    read_mesh(path);
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Input);
    return e.what();
  }
  FAIL("no error thrown for " << path);
  return "";
}

// Binary encoder in either byte order, for hand-made files.
struct Bytes {
  bool big = false;
  std::string s;
  Bytes& raw(const std::string& t) {
    s += t;
    return *this;
  }
  Bytes& uint(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) s.push_back(static_cast<char>((v >> (8 * (big ? n - 1 - i : i))) & 0xFF));
    return *this;
  }
  Bytes& i32(std::int32_t v) { return uint(static_cast<std::uint32_t>(v), 4); }
  Bytes& f32(float f) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    return uint(u, 4);
  }
  Bytes& f64(double d) {
    std::uint64_t u;
    std::memcpy(&u, &d, 8);
    return uint(u, 8);
  }
};

TriMesh file_mesh(const std::string& name, const std::string& text) { return read_mesh(write_bytes(name, text)); }

void check_mesh(const TriMesh& m, const MatX3& V, const std::vector<std::array<int, 3>>& F) {
  REQUIRE(m.V.rows() == V.rows());
  CHECK(m.V == V);
  REQUIRE(m.F.rows() == static_cast<Index>(F.size()));
  for (std::size_t f = 0; f < F.size(); ++f)
    for (int k = 0; k < 3; ++k) CHECK(m.F(static_cast<Index>(f), k) == F[f][static_cast<std::size_t>(k)]);
}

MatX3 rows(const std::vector<Vec3>& pts) { return inflatable::testing::make_mesh(pts, {}).V; }

}  // namespace

TEST_CASE("write_mesh / read_mesh round trip every format", "[mesh_io]") {
  const TriMesh m = inflatable::testing::bent_grid();
  for (const MeshFormat fmt : {MeshFormat::Obj, MeshFormat::Off, MeshFormat::PlyAscii, MeshFormat::PlyBinary,
                               MeshFormat::StlAscii, MeshFormat::StlBinary, MeshFormat::MshAscii, MeshFormat::MshBinary}) {
    DYNAMIC_SECTION(inflatable::mesh::format_name(fmt)) {
      const std::string ext = std::string(inflatable::mesh::format_name(fmt)).substr(0, 3);
      const std::string path = (io_dir() / ("rt_" + std::string(inflatable::mesh::format_name(fmt)) + "." + ext)).string();
      write_mesh(m, path, fmt);
      for (const auto& entry : std::filesystem::directory_iterator(io_dir()))
        CHECK(entry.path().string().find(".tmp-") == std::string::npos);  // the temporary was renamed
      const TriMesh r = read_mesh(path);
      REQUIRE(r.F.rows() == m.F.rows());
      REQUIRE(r.V.rows() == m.V.rows());  // STL: welding recovers the 20 distinct positions
      if (fmt == MeshFormat::StlAscii || fmt == MeshFormat::StlBinary) {
        const double tol = fmt == MeshFormat::StlBinary ? 1e-6 : 0.0;  // float32 vs %.17g
        for (Index f = 0; f < m.F.rows(); ++f)
          for (int k = 0; k < 3; ++k) {
            const Vec3 a = r.V.row(r.F(f, k)), b = m.V.row(m.F(f, k));
            CHECK((a - b).norm() <= tol * b.norm());
          }
      } else {
        CHECK(r.V == m.V);  // %.17g text and binary doubles are exact
        CHECK(r.F == m.F);
      }
    }
  }
}

TEST_CASE("write_mesh to a stream matches the file and binary STL is 84 + 50 n bytes", "[mesh_io]") {
  const TriMesh m = inflatable::testing::bent_grid();
  std::ostringstream os;
  write_mesh(m, os, MeshFormat::StlBinary);
  CHECK(os.str().size() == 84 + 50 * 24);
  CHECK(os.str().compare(0, 5, "solid") != 0);
  write_mesh(m, (io_dir() / "same.stl").string(), MeshFormat::StlBinary);
  CHECK(read_bytes((io_dir() / "same.stl").string()) == os.str());
  CHECK(inflatable::mesh::format_from_path("a/b.PLY") == MeshFormat::PlyBinary);
  CHECK(inflatable::mesh::format_from_path("a.Msh", false) == MeshFormat::MshAscii);
}

TEST_CASE("read_mesh: OBJ with polygons and lines, extension case-insensitive", "[mesh_io]") {
  const TriMesh m = file_mesh("quad.OBJ", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 2 5 3\nl 1 5\n");
  check_mesh(m, rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 0, 0}}), {{0, 1, 2}, {0, 2, 3}, {1, 4, 2}});
}

TEST_CASE("read_mesh: OFF headers, comments, extra vertex data and polygons", "[mesh_io]") {
  const auto V = rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});
  SECTION("COFF, counts on the next line") {
    check_mesh(file_mesh("c.off",
                         "# made by hand\nCOFF\n4 2 0\n0 0 0 255 0 0 255\n1 0 0 255 0 0 255 # comment\n\n"
                         "1 1 0 1 1 1 1\n0 1 0 0 0 0 0\n4 0 1 2 3 255 0 0\n3 1 2 0\n"),
               V, {{0, 1, 2}, {0, 2, 3}, {1, 2, 0}});
  }
  SECTION("OFF with counts on the header line; NOFF; no header") {
    check_mesh(file_mesh("a.off", "OFF 4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n"), V, {{0, 1, 2}});
    check_mesh(file_mesh("n.off", "NOFF\n4 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n"), V,
               {{0, 1, 2}});
    check_mesh(file_mesh("h.off", "4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n"), V, {{0, 1, 2}});
  }
}

TEST_CASE("read_mesh: PLY ascii with extra properties, elements and polygons", "[mesh_io]") {
  const TriMesh m = file_mesh("extra.ply",
                              "ply\nformat ascii 1.0\ncomment by hand\nobj_info none\n"
                              "element vertex 5\nproperty float x\nproperty uchar red\nproperty double y\n"
                              "property float z\nproperty list uchar float uv\n"
                              "element edge 1\nproperty int vertex1\nproperty int vertex2\n"
                              "element face 2\nproperty uchar flags\nproperty list uint8 uint32 vertex_index\n"
                              "end_header\n"
                              "0 255 0 0 2 0.5 0.5\n1 0 0 0 0\n1 0 1 0 0\n0 0 1 0 1 7\n2 9 0 0.5 0\n"
                              "0 1\n"
                              "1 4 0 1 2 3\n0 3 1 4 2\n");
  check_mesh(m, rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 0, 0.5}}), {{0, 1, 2}, {0, 2, 3}, {1, 4, 2}});
}

TEST_CASE("read_mesh: PLY binary big endian with mixed types, an element before the vertices", "[mesh_io]") {
  Bytes b;
  b.big = true;
  b.raw("ply\r\nformat binary_big_endian 1.0\r\nelement material 2\r\nproperty list ushort int8 name\r\n"
        "element vertex 4\r\nproperty short id\r\nproperty float z\r\nproperty float y\r\nproperty float x\r\n"
        "element face 2\r\nproperty int extra\r\nproperty list char ushort vertex_indices\r\nend_header\r\n");
  b.uint(2, 2).uint(65, 1).uint(66, 1).uint(0, 2);  // materials: "AB", ""
  const float pts[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0.25f}, {0, 1, -3}};
  for (int v = 0; v < 4; ++v) b.uint(static_cast<std::uint64_t>(-v) & 0xFFFF, 2).f32(pts[v][2]).f32(pts[v][1]).f32(pts[v][0]);
  b.i32(-7).uint(3, 1).uint(0, 2).uint(1, 2).uint(2, 2);
  b.i32(8).uint(3, 1).uint(0, 2).uint(2, 2).uint(3, 2);
  const TriMesh m = file_mesh("be.ply", b.s);
  check_mesh(m, rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0.25}, {0, 1, -3}}), {{0, 1, 2}, {0, 2, 3}});
}

TEST_CASE("read_mesh reads the project's own float32 PLY with per-vertex and per-face fields", "[mesh_io]") {
  const TriMesh m = inflatable::testing::bent_grid();
  std::vector<inflatable::mesh::PlyField> vf = {{"deviation", std::vector<float>(20, 0.5f), false},
                                                {"fused", std::vector<float>(20, 1.0f), true}};
  std::vector<inflatable::mesh::PlyField> ff = {{"label", std::vector<float>(24, 2.0f), true}};
  std::ostringstream os;
  inflatable::mesh::write_ply_binary(os, m.V, m.F, vf, ff);
  const TriMesh r = file_mesh("fields.ply", os.str());
  CHECK(r.F == m.F);
  REQUIRE(r.V.rows() == m.V.rows());
  CHECK((r.V - m.V).cwiseAbs().maxCoeff() <= 1e-6 * m.V.cwiseAbs().maxCoeff());
}

TEST_CASE("read_mesh: STL ascii welds corners, binary detected by size even if the header says solid", "[mesh_io]") {
  SECTION("ascii, two solids") {
    const TriMesh m = file_mesh("two.stl",
                                "solid my part\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n"
                                "   vertex 1 1 0\n  endloop\n endfacet\nendsolid my part\nsolid b\nfacet normal 0 0 0\n"
                                "outer loop\nvertex 0 0 0\nvertex 1 1 0\nvertex -0 1 0\nendloop\nendfacet\nendsolid\n");
    check_mesh(m, rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}), {{0, 1, 2}, {0, 2, 3}});
  }
  SECTION("binary whose header starts with 'solid'") {
    std::ostringstream os;
    write_mesh(inflatable::testing::grid(3, 2), os, MeshFormat::StlBinary);
    std::string bytes = os.str();
    bytes.replace(0, 11, "solid grid ");
    const TriMesh m = file_mesh("solid_binary.stl", bytes);
    CHECK(m.V.rows() == 6);
    CHECK(m.F.rows() == 4);
  }
}

TEST_CASE("read_mesh: Gmsh 2.2 ascii with non-contiguous node tags, points, lines and other sections", "[mesh_io]") {
  const TriMesh m = file_mesh("tags.msh",
                              "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n"
                              "$PhysicalNames\n1\n2 1 \"skin\"\n$EndPhysicalNames\n"
                              "$Nodes\n5\n10 0 0 0\n20 1 0 0\n35 1 1 0\n7 0 1 0\n99 0.5 0.5 1\n$EndNodes\n"
                              "$Elements\n6\n1 15 2 0 1 10\n2 1 2 0 1 10 20\n3 2 2 1 1 10 20 35\n"
                              "4 2 3 1 1 0 10 35 7\n5 2 0 20 99 35\n6 8 2 0 1 10 20 99\n$EndElements\n"
                              "$NodeData\n1\n\"t\"\n$EndNodeData\n");
  check_mesh(m, rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, 1}}), {{0, 1, 2}, {0, 2, 3}, {1, 4, 2}});
}

TEST_CASE("read_mesh: Gmsh 2.2 binary big endian with element blocks", "[mesh_io]") {
  Bytes b;
  b.big = true;
  b.raw("$MeshFormat\n2.2 1 8\n").i32(1).raw("\n$EndMeshFormat\n$Nodes\n4\n");
  const int tags[4] = {5, 3, 8, 100};
  const double pts[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.125}};
  for (int v = 0; v < 4; ++v) b.i32(tags[v]).f64(pts[v][0]).f64(pts[v][1]).f64(pts[v][2]);
  b.raw("\n$EndNodes\n$Elements\n3\n");
  b.i32(1).i32(1).i32(2).i32(1).i32(0).i32(0).i32(5).i32(3);                           // one line
  b.i32(2).i32(2).i32(1).i32(2).i32(9).i32(5).i32(3).i32(8).i32(3).i32(9).i32(5).i32(8).i32(100);  // two triangles
  b.raw("\n$EndElements\n");
  check_mesh(file_mesh("be.msh", b.s), rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.125}}), {{0, 1, 2}, {0, 2, 3}});
}

TEST_CASE("lilium.msh (binary Gmsh 2.2) is the same surface as lilium.obj", "[mesh_io]") {
  const TriMesh msh = read_mesh(inflatable::testing::shared_data("lilium.msh"));
  const TriMesh obj = read_mesh(inflatable::testing::shared_data("lilium.obj"));
  CHECK(msh.V.rows() == 3389);
  CHECK(msh.F.rows() == 6590);
  REQUIRE(obj.V.rows() == msh.V.rows());
  REQUIRE(obj.F.rows() == msh.F.rows());
  // The OBJ was converted with the same vertex and face order.
  CHECK((obj.V - msh.V).cwiseAbs().maxCoeff() <= 1e-9);
  CHECK(obj.F == msh.F);
  const Vec3 extent = msh.V.colwise().maxCoeff() - msh.V.colwise().minCoeff();
  CHECK(extent.x() == Approx(1.99).margin(0.01));
  CHECK(extent.y() == Approx(1.98).margin(0.01));
  CHECK(extent.z() == Approx(0.55).margin(0.01));
}

TEST_CASE("read_mesh rejects bad files with one-line messages", "[mesh_io]") {
  const TriMesh grid = inflatable::testing::bent_grid();
  auto encoded = [&](MeshFormat fmt) {
    std::ostringstream os;
    write_mesh(grid, os, fmt);
    return os.str();
  };
  SECTION("truncated binary STL") {
    const std::string path = write_bytes("cut.stl", encoded(MeshFormat::StlBinary).substr(0, 1000));
    CHECK(input_error(path) == path + ": truncated binary STL (expected 1284 bytes, file has 1000)");
    CHECK_THAT(input_error(write_bytes("tiny.stl", std::string(50, '\0'))), Catch::Contains("file has 50 bytes"));
  }
  SECTION("ascii STL facet with four vertices") {
    CHECK_THAT(input_error(write_bytes("quad.stl", "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                                   "vertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid q\n")),
               Catch::Contains("quad.stl: line 8: facet 0 has 4 vertices (need 3)"));
  }
  SECTION("bad PLY header") {
    CHECK_THAT(input_error(write_bytes("type.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty floot x\nend_header\n")),
               Catch::Contains("type.ply: header line 4: unknown type 'floot'"));
    CHECK_THAT(input_error(write_bytes("fmt.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n")),
               Catch::Contains("header line 2: unknown format 'binary_middle_endian'"));
    CHECK_THAT(input_error(write_bytes("noend.ply", "ply\nformat ascii 1.0\nelement vertex 0\n")),
               Catch::Contains("noend.ply: PLY header has no 'end_header'"));
    CHECK_THAT(input_error(write_bytes("noply.ply", "PLY\n")), Catch::Contains("not a PLY file"));
    CHECK_THAT(input_error(write_bytes("noz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                                  "property float y\nelement face 0\nproperty list uchar int vertex_indices\n"
                                                  "end_header\n0 0\n")),
               Catch::Contains("vertex element has no property 'z'"));
  }
  const std::string ply3 = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                           "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  SECTION("PLY vertex index out of range") {
    const std::string path = write_bytes("range.ply", ply3 + "0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n");
    CHECK(input_error(path) == path + ": face 0: vertex index 9 out of range (file has 3 vertices)");
  }
  SECTION("PLY NaN vertex, non-number, truncated body") {
    CHECK_THAT(input_error(write_bytes("nan.ply", ply3 + "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n")),
               Catch::Contains("nan.ply: vertex 1 has a non-finite coordinate"));
    CHECK_THAT(input_error(write_bytes("word.ply", ply3 + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n")),
               Catch::Contains("word.ply: vertex 1: 'zero' is not a number"));
    CHECK_THAT(input_error(write_bytes("short.ply", ply3 + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n")),
               Catch::Contains("short.ply: face 0: unexpected end of file"));
    const std::string bin = encoded(MeshFormat::PlyBinary);
    CHECK_THAT(input_error(write_bytes("cut.ply", bin.substr(0, bin.size() - 5))),
               Catch::Contains("cut.ply: truncated binary PLY (file ends in face 23 of 24)"));
  }
  SECTION("Gmsh version 4.1, bad data size, bad endianness marker") {
    const std::string path = write_bytes("v4.msh", "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n");
    CHECK(input_error(path) == path + ": unsupported MeshFormat 4.1 (need 2.2)");
    CHECK_THAT(input_error(write_bytes("ds.msh", "$MeshFormat\n2.2 0 4\n$EndMeshFormat\n")),
               Catch::Contains("unsupported MeshFormat data-size 4 (need 8)"));
    CHECK_THAT(input_error(write_bytes("one.msh", Bytes().raw("$MeshFormat\n2.2 1 8\n").i32(2).raw("\n$EndMeshFormat\n").s)),
               Catch::Contains("bad binary endianness marker"));
  }
  SECTION("Gmsh binary truncated in $Nodes and in $Elements") {
    const std::string bin = encoded(MeshFormat::MshBinary);
    CHECK_THAT(input_error(write_bytes("cutn.msh", bin.substr(0, bin.find("$Nodes") + 10 + 28 * 5 + 3))),
               Catch::Contains("cutn.msh: truncated binary $Nodes (file ends at node 5 of 20)"));
    const std::size_t elems = bin.find("$Elements\n24\n") + 13;
    CHECK_THAT(input_error(write_bytes("cute.msh", bin.substr(0, elems + 12 + 24 * 3 + 1))),
               Catch::Contains("cute.msh: truncated binary $Elements (file ends after 3 of 24 elements)"));
  }
  SECTION("Gmsh undefined node tag and unsupported element type") {
    const std::string head = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n4 0 1 0\n$EndNodes\n";
    CHECK_THAT(input_error(write_bytes("tag.msh", head + "$Elements\n1\n7 2 0 1 2 3\n$EndElements\n")),
               Catch::Contains("tag.msh: element 7: node tag 3 not defined in $Nodes"));
    CHECK_THAT(input_error(write_bytes("quad.msh", head + "$Elements\n1\n7 3 0 1 2 4 4\n$EndElements\n")),
               Catch::Contains("quad.msh: element 7: unsupported element type 3"));
  }
  SECTION("OFF too few coordinates, bad index, early end") {
    const std::string path = write_bytes("few.off", "OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n");
    CHECK(input_error(path) == path + ": line 4: expected 3 coordinates");
    CHECK_THAT(input_error(write_bytes("idx.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n")),
               Catch::Contains("idx.off: line 6: face 0: vertex index 3 out of range (file has 3 vertices)"));
    CHECK_THAT(input_error(write_bytes("end.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")),
               Catch::Contains("end.off: unexpected end of file (read 1 of 2 faces)"));
  }
  SECTION("OBJ without faces") {
    CHECK_THAT(input_error(write_bytes("lines.obj", "v 0 0 0\nv 1 0 0\nl 1 2\n")), Catch::Contains("lines.obj: file has no faces"));
  }
  SECTION("unknown extension and missing file") {
    CHECK_THAT(input_error("model.xyz"), Catch::Contains("model.xyz: unknown mesh extension '.xyz'"));
    CHECK_THAT(input_error("dir.v2/model"), Catch::Contains("dir.v2/model: no file extension"));
    for (const char* name : {"missing.obj", "missing.off", "missing.ply", "missing.stl", "missing.msh"}) {
      const std::string path = (io_dir() / name).string();
      CHECK(input_error(path) == path + ": cannot open file");
    }
  }
}
