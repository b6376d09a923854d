// The authors' hand-drawn forward design, through the real program: converges with a positive-definite
// Hessian and writes every documented output.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sys/wait.h>
#include <unistd.h>

#include "inflatable/core/config.hpp"
#include "../support/sample_paths.hpp"

namespace fs = std::filesystem;
using namespace inflatable;

TEST_CASE("forward design example converges from the CLI", "[regression][cli][forward]") {
  const fs::path out = fs::temp_directory_path() / ("inflatable_fd_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::string cmd = std::string(INFLATABLE_EXE) + " -q simulate " + testing::shared_data("forward_design_curves.obj") +
                          " --fused-points " + testing::shared_data("forward_design_fused_points.txt") +
                          " --hole-points " + testing::shared_data("forward_design_hole_points.txt") + " --out " +
                          out.string();
  const int st = std::system(cmd.c_str());
  REQUIRE(WIFEXITED(st));
  const Json j = read_json_file((out / "simulate.json").string());
  INFO(j["status"] << " after " << j["newton"]["iterations"] << " iterations, |g| " << j["newton"]["grad_norm"]);
  CHECK(WEXITSTATUS(st) == 0);
  CHECK(j["status"] == "converged");
  CHECK(j["hessian_positive_definite"] == true);
  CHECK(j["enclosed_volume_mm3"].get<double>() > 0);
  for (const char* f : {"sheet.obj", "deployed.obj", "deployed_bottom.obj", "deployed.ply"}) CHECK(fs::exists(out / f));
  fs::remove_all(out);
}
