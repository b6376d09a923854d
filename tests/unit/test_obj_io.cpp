#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "inflatable/core/error.hpp"
#include "inflatable/core/text_writer.hpp"
#include "inflatable/mesh/obj_io.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::mesh::ObjData;
using inflatable::mesh::read_obj;
using inflatable::mesh::write_obj;

namespace {

std::filesystem::path obj_test_dir() {
  const auto dir = std::filesystem::temp_directory_path() / ("inflatable_test_obj_io_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

std::string write_obj_text(const std::string& name, const std::string& text) {
  const std::string path = (obj_test_dir() / name).string();
  std::ofstream(path) << text;
  return path;
}

std::string obj_error(const std::string& path) {
  try {
    read_obj(path);
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Input);
    return e.what();
  }
  FAIL("no error thrown for " << path);
  return "";
}

}  // namespace

TEST_CASE("read_obj parses vertices, faces of every index form, groups and lines", "[obj_io]") {
  const std::string path = write_obj_text("ok.obj",
                                          "# comment\n"
                                          "mtllib x.mtl\n"
                                          "v 0 0 0\n"
                                          "v 1 0 0 1.0\n"
                                          "v 1 1 0\n"
                                          "v 0 1 0 # trailing comment\r\n"
                                          "vt 0 0\nvn 0 0 1\ns off\nusemtl m\n"
                                          "f 1 2 3\n"
                                          "g tube\n"
                                          "f 1/1 3/1 4/1\n"
                                          "o other\n"
                                          "f -4/1/1 -3//1 -2\n"
                                          "f 1//1 2//1 3//1 4//1\n"
                                          "l 1 2 3\n"
                                          "l -1 -2\n");
  const ObjData d = read_obj(path);
  REQUIRE(d.vertices.size() == 4);
  CHECK(d.vertices[1].x() == 1.0);
  CHECK(d.vertex_lines[0] == 3);
  REQUIRE(d.faces.size() == 4);
  CHECK(d.faces[0] == std::vector<int>{0, 1, 2});
  CHECK(d.faces[1] == std::vector<int>{0, 2, 3});
  CHECK(d.faces[2] == std::vector<int>{0, 1, 2});
  CHECK(d.faces[3].size() == 4);
  CHECK(d.face_groups == std::vector<std::string>{"", "tube", "other", "other"});
  REQUIRE(d.lines.size() == 2);
  CHECK(d.lines[0] == std::vector<int>{0, 1, 2});
  CHECK(d.lines[1] == std::vector<int>{3, 2});
}

TEST_CASE("read_obj rejects bad input with the line in the message", "[obj_io]") {
  SECTION("index out of range") {
    const std::string msg = obj_error(write_obj_text("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 40\n"));
    CHECK_THAT(msg, Catch::Contains("range.obj: line 4: index 40 out of range (file has 3 vertices)"));
  }
  SECTION("index zero") {
    CHECK_THAT(obj_error(write_obj_text("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")),
               Catch::Contains("line 4: vertex index 0 is invalid"));
  }
  SECTION("relative index too far back") {
    CHECK_THAT(obj_error(write_obj_text("rel.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\n")),
               Catch::Contains("line 3: relative index -3 out of range"));
  }
  SECTION("NaN coordinate") {
    CHECK_THAT(obj_error(write_obj_text("nan.obj", "v 0 0 0\nv nan 0 0\n")),
               Catch::Contains("nan.obj: line 2: vertex coordinate 'nan' is not a finite number"));
  }
  SECTION("inf coordinate") {
    CHECK_THAT(obj_error(write_obj_text("inf.obj", "v 0 inf 0\n")), Catch::Contains("line 1: vertex coordinate 'inf'"));
  }
  SECTION("non-number") {
    CHECK_THAT(obj_error(write_obj_text("word.obj", "v 0 1 zz\n")), Catch::Contains("line 1: vertex coordinate 'zz'"));
  }
  SECTION("too few coordinates") {
    CHECK_THAT(obj_error(write_obj_text("few.obj", "v 0 0 0\nv 1 2\n")),
               Catch::Contains("few.obj: line 2: vertex has 2 coordinates (need 3)"));
  }
  SECTION("short line element") {
    CHECK_THAT(obj_error(write_obj_text("shortl.obj", "v 0 0 0\nl 1\n")), Catch::Contains("line 2: line element has 1"));
  }
  SECTION("unknown record") {
    CHECK_THAT(obj_error(write_obj_text("unk.obj", "v 0 0 0\nfoo 1\n")), Catch::Contains("line 2: unknown record 'foo'"));
  }
  SECTION("missing file") {
    const std::string path = (obj_test_dir() / "does_not_exist.obj").string();
    CHECK(obj_error(path) == path + ": cannot open file");
  }
}

TEST_CASE("write_obj round trips through read_obj", "[obj_io]") {
  ObjData d;
  d.vertices = {{0.1, 0.2, 0}, {1.0 / 3.0, 0, 0}, {0, 1e-17, 2.5}};
  d.faces = {{0, 1, 2}, {2, 1, 0}};
  d.face_groups = {"wall", "tube"};
  d.lines = {{0, 1}};
  std::ostringstream os;
  write_obj(d, os);
  const ObjData r = read_obj(write_obj_text("rt.obj", os.str()));
  REQUIRE(r.vertices.size() == 3);
  for (int i = 0; i < 3; ++i) CHECK(r.vertices[i] == d.vertices[i]);  // shortest exact decimals
  CHECK(r.faces == d.faces);
  CHECK(r.face_groups == d.face_groups);
  CHECK(r.lines == d.lines);
}

TEST_CASE("TextWriter prints doubles that read back to the same bits, and integers, across its chunks", "[obj_io]") {
  // Doubles from random bit patterns (every exponent, subnormals, negative zero), then a few by hand; more than
  // the 1 MiB chunk of text, so that the output is flushed in the middle.
  std::vector<double> xs = {0.0, -0.0, 0.1, 1.0 / 3.0, -2.5e-308, 4.9e-324, 1.7976931348623157e308, 123456789.0, 1e-5};
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  while (xs.size() < 60000) {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    double x;
    std::memcpy(&x, &state, sizeof x);
    if (std::isfinite(x)) xs.push_back(x);
  }
  std::ostringstream os;
  {
    inflatable::TextWriter w(os);
    for (std::size_t i = 0; i < xs.size(); ++i) w << "v " << xs[i] << ' ' << static_cast<long>(i) - 7 << '\n';
  }
  const std::string text = os.str();
  REQUIRE(text.size() > (std::size_t{1} << 20));
  std::istringstream is(text);
  std::string tag, num;
  long k = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    REQUIRE(is >> tag >> num >> k);
    CHECK(tag == "v");
    const double y = std::strtod(num.c_str(), nullptr);
    CHECK(std::memcmp(&y, &xs[i], sizeof y) == 0);
    CHECK(k == static_cast<long>(i) - 7);
  }
  CHECK_FALSE(is >> tag);
}
