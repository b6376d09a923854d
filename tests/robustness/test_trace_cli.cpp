// trace through the real program: a small flattening traced and simulated end to end, and bad inputs
// rejected with one line naming the file and the rule, the documented exit code and no output directory.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <nlohmann/json.hpp>
#include <string>

#include "../support/cli_run.hpp"

namespace fs = std::filesystem;
using inflatable::testing::run_cli;

namespace {

// A flatten directory by hand: a 160 x 100 mm flat rectangle whose target is contracted across x by
// 1/1.45 (constant channel direction along y).
fs::path write_flatten_dir(const fs::path& d, bool bad_z = false) {
  fs::create_directories(d);
  std::ofstream flat((d / "flat.obj").string()), target((d / "target.obj").string());
  flat.precision(17);
  target.precision(17);
  const int nx = 28, ny = 18;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double x = 160.0 * i / (nx - 1), y = 100.0 * j / (ny - 1);
      flat << "v " << x << ' ' << y << ' ' << (bad_z && i == 3 && j == 2 ? 0.5 : 0.0) << "\n";
      target << "v " << x / 1.45 << ' ' << y << " 0\n";
    }
  }
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = 1 + i + nx * j, b = a + 1, c = a + nx, e = c + 1;
      flat << "f " << a << ' ' << b << ' ' << e << "\nf " << a << ' ' << e << ' ' << c << "\n";
      target << "f " << a << ' ' << b << ' ' << e << "\nf " << a << ' ' << e << ' ' << c << "\n";
    }
  }
  nlohmann::json j;
  j["stage"] = "flatten";
  j["units"] = "mm";
  j["channels"] = {{"spacing_mm", 20.0}};
  j["stretch_range"] = {{"sigma_min", 1.40985}, {"sigma_max", 1.48598}};
  j["outputs"] = {{"flat", "flat.obj"}, {"target", "target.obj"}};
  std::ofstream((d / "flatten.json").string()) << j.dump(2);
  return d / "flatten.json";
}

void expect_trace_failure(const std::string& args, int code, const std::string& needle) {
  inflatable::testing::expect_cli_failure("-q trace " + args, inflatable::testing::scratch_dir("inflatable_trace_cli") / "out",
                                          code, needle);
}

}  // namespace

TEST_CASE("trace then simulate a small flattening through the CLI", "[cli][trace]") {
  const fs::path d = inflatable::testing::scratch_dir("inflatable_trace_run");
  const fs::path fj = write_flatten_dir(d / "rect_flatten");
  const fs::path out = d / "rect_trace";
  fs::remove_all(out);
  const auto r = run_cli("-q trace " + fj.string() + " --out " + out.string());
  INFO(r.err);
  REQUIRE(r.code == 0);
  for (const char* f : {"trace.json", "layout.json", "sheet.obj", "lifted.obj", "layout.svg"}) CHECK(fs::exists(out / f));
  const nlohmann::json t = nlohmann::json::parse(std::ifstream((out / "trace.json").string()));
  CHECK(t["stage"] == "trace");
  CHECK(t["sheet"]["channels"] == t["sheet"]["channels_fed"]);
  CHECK(t["layout"]["walls"].get<int>() >= 8);
  // lifted.obj has the vertices of sheet.obj, on the target (x contracted by 1/1.45).
  int vs = 0, vl = 0;
  double max_x = 0;
  {
    std::ifstream s((out / "sheet.obj").string()), l((out / "lifted.obj").string());
    std::string line;
    while (std::getline(s, line)) vs += line.rfind("v ", 0) == 0;
    while (std::getline(l, line)) {
      if (line.rfind("v ", 0) != 0) continue;
      ++vl;
      max_x = std::max(max_x, std::stod(line.substr(2)));
    }
  }
  CHECK(vs == vl);
  CHECK(max_x == Approx(160.0 / 1.45).epsilon(1e-9));
  // simulate starts from the lifted sheet by default and reaches equilibrium.
  const fs::path sim = d / "rect_sim";
  fs::remove_all(sim);
  const auto s = run_cli("-q simulate " + (out / "trace.json").string() + " --out " + sim.string());
  INFO(s.err);
  CHECK(s.code == 0);
  CHECK(fs::exists(sim / "deployed.obj"));
}

TEST_CASE("simulate of a trace.json whose lifted sheet is missing fails cleanly", "[robustness][cli][trace]") {
  const fs::path d = inflatable::testing::scratch_dir("inflatable_trace_sim_cli");
  const fs::path fj = write_flatten_dir(d / "rect_flatten");
  const fs::path tr = d / "rect_trace";
  fs::remove_all(tr);
  REQUIRE(run_cli("-q trace " + fj.string() + " --out " + tr.string()).code == 0);
  fs::remove(tr / "lifted.obj");
  inflatable::testing::expect_cli_failure("-q simulate " + (tr / "trace.json").string(), d / "sim", 3, "lifted.obj: cannot open");
}

TEST_CASE("trace rejects bad inputs with one line, an exit code and no output", "[robustness][cli][trace]") {
  const fs::path d = inflatable::testing::scratch_dir("inflatable_trace_cli");
  SECTION("missing file") { expect_trace_failure((d / "nope" / "flatten.json").string(), 3, "flatten.json: cannot open file"); }
  SECTION("not a flatten file") {
    std::ofstream((d / "other.json").string()) << R"({"stage": "simulate"})";
    expect_trace_failure((d / "other.json").string(), 3, "other.json: not a flatten stage file");
  }
  SECTION("flat map missing") {
    const fs::path fj = write_flatten_dir(d / "missing_flat");
    fs::remove(d / "missing_flat" / "flat.obj");
    expect_trace_failure(fj.string(), 3, "flat.obj: cannot open file");
  }
  SECTION("flat map not flat") {
    const fs::path fj = write_flatten_dir(d / "bad_z", true);
    expect_trace_failure(fj.string(), 3, "flat.obj: vertex 60: z = 0.5");
  }
  SECTION("flat map and target with different faces") {
    const fs::path fj = write_flatten_dir(d / "faces");
    std::ofstream((d / "faces" / "target.obj").string()) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    expect_trace_failure(fj.string(), 3, "faces differ from");
  }
  SECTION("degenerate target face") {
    const fs::path fj = write_flatten_dir(d / "degenerate");
    // Collapse target vertex 2 onto vertex 1: the first face (vertices 1, 2, 30) has zero area.
    std::ifstream in((d / "degenerate" / "target.obj").string());
    std::stringstream ss;
    std::string line;
    int v = 0;
    while (std::getline(in, line)) {
      if (line.rfind("v ", 0) == 0 && ++v == 2) line = "v 0 0 0";
      ss << line << "\n";
    }
    in.close();
    std::ofstream((d / "degenerate" / "target.obj").string()) << ss.str();
    expect_trace_failure(fj.string(), 3, "target.obj: face 0 has zero area");
  }
  SECTION("unknown config key") {
    const fs::path fj = write_flatten_dir(d / "cfg");
    std::ofstream((d / "bad.json").string()) << R"({"stripes": {"frequency": 3}})";
    expect_trace_failure(fj.string() + " --config " + (d / "bad.json").string(), 4, "/stripes/frequency");
  }
}
