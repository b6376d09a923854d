// flatten: bad targets and configs through the real program — one line naming the file and the rule, the
// documented exit code, and no output directory.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "../support/cli_run.hpp"
#include "../support/sample_paths.hpp"

namespace fs = std::filesystem;

namespace {
void expect_flatten_failure(const std::string& args, int code, const std::string& needle) {
  inflatable::testing::expect_cli_failure("-q flatten " + args,
                                          inflatable::testing::scratch_dir("inflatable_flatten_cli") / "out", code, needle);
}
}  // namespace

TEST_CASE("flatten rejects bad targets with one line, an exit code and no output", "[robustness][cli][flatten]") {
  const fs::path d = inflatable::testing::scratch_dir("inflatable_flatten_cli");
  auto file = [&](const char* name, const std::string& text) {
    std::ofstream((d / name).string()) << text;
    return (d / name).string();
  };
  SECTION("missing file") { expect_flatten_failure((d / "nope.obj").string(), 3, "nope.obj: cannot open file"); }
  SECTION("unknown format") { expect_flatten_failure(file("t.xyz", "1 2 3\n"), 3, "t.xyz"); }
  SECTION("closed surface") {
    const std::string tet = file("tet.obj", "v 0 0 0\nv 100 0 0\nv 0 100 0\nv 0 0 100\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n");
    expect_flatten_failure(tet, 3, "cut it open first");
  }
  SECTION("NaN coordinate") {
    expect_flatten_failure(file("nan.obj", "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n"), 3, "nan.obj: line 2");
  }
  SECTION("target too small for the channel spacing") {
    expect_flatten_failure(inflatable::testing::shared_data("lilium.obj"), 3, "--size-mm");
  }
  SECTION("unknown config key") {
    const std::string cfg = file("bad.json", R"({"channels": {"spacing": 20}})");
    expect_flatten_failure(inflatable::testing::shared_data("lilium.obj") + " --size-mm 300 --config " + cfg, 4,
                           "/channels/spacing");
  }
  SECTION("inconsistent channel geometry") {
    const std::string cfg = file("seam.json", R"({"channels": {"min_seam_mm": 6}})");
    expect_flatten_failure(inflatable::testing::shared_data("lilium.obj") + " --size-mm 300 --config " + cfg, 4,
                           "seam.json: /channels: the smallest wall fraction");
  }
  SECTION("schedule lists of different lengths") {
    const std::string cfg = file("sched.json", R"({"schedule": {"stretch": [1e-4, 1e-5]}})");
    expect_flatten_failure(inflatable::testing::shared_data("lilium.obj") + " --size-mm 300 --config " + cfg, 4,
                           "sched.json: /schedule: stretch, direction and bending need the same");
  }
}
