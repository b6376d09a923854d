// Bad inputs through the real program: each gives a one-line error naming the file and the rule, a
// documented exit code (README "Exit codes": 3 input, 4 config) and no output files.
#include <catch2/catch.hpp>
#include <omp.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include "../support/cli_run.hpp"

namespace fs = std::filesystem;

namespace {
using inflatable::testing::count_lines;
using Run = inflatable::testing::CliRun;

fs::path scratch() { return inflatable::testing::scratch_dir("inflatable_cli"); }
void write(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }
Run run(const std::string& args) { return inflatable::testing::run_cli(args); }
int lines(const std::string& s) { return count_lines(s); }

// A valid little layout: a 20 x 20 mm square with one straight wall strip; tweak pieces per test.
std::string square_curves(const std::string& extra = "") {
  return "v 0 0 0\nv 20 0 0\nv 20 20 0\nv 0 20 0\n"
         "v 0 9 0\nv 20 9 0\nv 0 11 0\nv 20 11 0\n"
         "l 1 2\nl 2 6\nl 6 8\nl 8 3\nl 3 4\nl 4 7\nl 7 5\nl 5 1\nl 5 6\nl 7 8\n" +
         extra;
}

void expect_failure(const std::string& args, int code, const std::string& needle, const fs::path& out) {
  inflatable::testing::expect_cli_failure("simulate " + args, out, code, needle);
}
}  // namespace

TEST_CASE("simulate rejects bad inputs with one line, an exit code and no output", "[robustness][cli]") {
  const fs::path d = scratch();
  const fs::path out = d / "out";
  const std::string fused = (d / "fused.txt").string();
  write(fused, "10 10\n");

  SECTION("missing file") { expect_failure((d / "nope.obj").string(), 3, "nope.obj", out); }
  SECTION("unknown format") {
    write(d / "layout.stl", "solid x\n");
    expect_failure((d / "layout.stl").string(), 3, "unknown layout format", out);
  }
  SECTION("OBJ: index out of range") {
    write(d / "bad_index.obj", square_curves("l 8 42\n"));
    expect_failure((d / "bad_index.obj").string() + " --fused-points " + fused, 3, "bad_index.obj: line", out);
  }
  SECTION("OBJ: NaN coordinate") {
    write(d / "nan.obj", "v nan 0 0\n" + square_curves());
    expect_failure((d / "nan.obj").string(), 3, "nan.obj: line 1", out);
  }
  SECTION("OBJ: too few coordinates") {
    write(d / "short.obj", "v 1 2\n" + square_curves());
    expect_failure((d / "short.obj").string(), 3, "short.obj: line 1", out);
  }
  SECTION("crossing curves") {
    write(d / "cross.obj", square_curves("v 5 2 0\nv 6 18 0\nl 9 10\n"));
    expect_failure((d / "cross.obj").string() + " --fused-points " + fused, 3, "cross", out);
  }
  SECTION("seed outside the sheet") {
    write(d / "ok.obj", square_curves());
    write(d / "outside.txt", "50 50\n");
    expect_failure((d / "ok.obj").string() + " --fused-points " + (d / "outside.txt").string(), 3, "outside", out);
  }
  SECTION("unknown config key") {
    write(d / "ok.obj", square_curves());
    write(d / "unknown.json", R"({"physics": {"presure_mpa": 0.1}})");
    expect_failure((d / "ok.obj").string() + " --fused-points " + fused + " --config " + (d / "unknown.json").string(),
                   4, "/physics/presure_mpa: unknown key", out);
  }
  SECTION("negative pressure and thickness are both reported") {
    write(d / "ok.obj", square_curves());
    write(d / "neg.json", R"({"physics": {"pressure_mpa": -1, "thickness_mm": -0.1}})");
    fs::remove_all(out);
    const Run r = run("simulate " + (d / "ok.obj").string() + " --fused-points " + fused + " --config " + (d / "neg.json").string() +
                      " --out " + out.string());
    INFO(r.err);
    CHECK(r.code == 4);
    CHECK(lines(r.err) == 1);
    CHECK(r.err.find("/physics/pressure_mpa") != std::string::npos);
    CHECK(r.err.find("/physics/thickness_mm") != std::string::npos);
    CHECK_FALSE(fs::exists(out));
  }
}

TEST_CASE("program basics: --version, --help, usage errors", "[robustness][cli]") {
  Run v = run("--version");
  CHECK(v.code == 0);
  Run u = run("simulate");
  CHECK(u.code == 2);
  Run w = run("simulate x.obj --no-such-option");
  CHECK(w.code == 2);
}

TEST_CASE("simulate: an equilibrium not reached exits 5 and still writes complete outputs", "[robustness][cli]") {
  const fs::path d = scratch();
  const fs::path out = d / "out_solver";
  fs::remove_all(out);
  write(d / "ok2.obj", square_curves());
  write(d / "fused2.txt", "10 10\n");
  write(d / "one_iteration.json", R"({"newton": {"max_iterations": 1}})");
  const Run r = run("simulate " + (d / "ok2.obj").string() + " --fused-points " + (d / "fused2.txt").string() +
                    " --config " + (d / "one_iteration.json").string() + " --out " + out.string());
  INFO(r.err);
  CHECK(r.code == 5);
  CHECK(r.err.find("equilibrium not reached") != std::string::npos);
  std::ifstream j(out / "simulate.json");
  std::stringstream ss;
  ss << j.rdbuf();
  CHECK(ss.str().find("\"status\": \"max_iterations\"") != std::string::npos);
  for (const char* f : {"sheet.obj", "deployed.obj", "deployed_bottom.obj", "deployed.ply"}) CHECK(fs::exists(out / f));
  fs::remove_all(out);
}

TEST_CASE("the --threads option: out-of-range values are usage errors, 1 and 2 threads write the same shape",
          "[robustness][cli]") {
  const fs::path d = scratch();
  write(d / "ok3.obj", square_curves());
  write(d / "fused3.txt", "10 10\n");
  const std::string layout = (d / "ok3.obj").string() + " --fused-points " + (d / "fused3.txt").string();
  for (const char* bad : {"0", "-2", "1025", "two"}) {
    const Run r = run(std::string("--threads ") + bad + " simulate " + layout + " --out " + (d / "out_bad").string());
    INFO("--threads " << bad << ": " << r.err);
    CHECK(r.code == 2);
    CHECK(lines(r.err) == 1);
    CHECK_FALSE(fs::exists(d / "out_bad"));
  }
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  for (int t : {1, 2}) {
    const fs::path out = d / ("out_t" + std::to_string(t));
    fs::remove_all(out);
    const Run r = run("-q --threads " + std::to_string(t) + " simulate " + layout + " --out " + out.string());
    INFO(r.err);
    REQUIRE(r.code == 0);
    CHECK(slurp(out / "simulate.json").find("\"threads\": " + std::to_string(t) + ",") != std::string::npos);
  }
  const std::string a = slurp(d / "out_t1" / "deployed.obj"), b = slurp(d / "out_t2" / "deployed.obj");
  CHECK(!a.empty());
  CHECK(a == b);
  fs::remove_all(d / "out_t1");
  fs::remove_all(d / "out_t2");
}

TEST_CASE("thread-binding variables are reported as ignored and do not cut the program to one core",
          "[robustness][cli][openmp]") {
  // With libomp next to CHOLMOD's libgomp, libgomp's start-up would pin the main thread to one core and
  // libomp would then run everything on it (src/app/main.cpp). The program takes the variables out first.
  if (std::string(INFLATABLE_OPENMP_LIBRARY) != "libomp") {
    SUCCEED("gnu build: binding is libgomp's own");
    return;
  }
  const fs::path d = scratch();
  write(d / "bind.obj", square_curves());
  write(d / "bind_fused.txt", "10 10\n");
  const fs::path out = d / "out_bind";
  fs::remove_all(out);
  const inflatable::testing::CliRun r = inflatable::testing::run_cli(
      "simulate " + (d / "bind.obj").string() + " --fused-points " + (d / "bind_fused.txt").string() + " --out " +
          out.string(),
      "OMP_PROC_BIND=true OMP_PLACES=cores");
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.err.find("ignored: ") != std::string::npos);
  CHECK(r.err.find("OMP_PROC_BIND=true") != std::string::npos);
  CHECK(r.err.find("OMP_PLACES=cores") != std::string::npos);
  std::ifstream in(out / "simulate.json");
  std::stringstream ss;
  ss << in.rdbuf();
  // The same thread count as this process, which runs without the variables.
  const int expected = omp_get_max_threads();
  CHECK(ss.str().find("\"threads\": " + std::to_string(expected) + ",") != std::string::npos);
  fs::remove_all(out);
}
