// Flattening against what the method must achieve: a planar disk is exactly realisable (an affine stretch),
// Lilium at 300 mm fits the admissible range on the margins, and the hemisphere is reported as
// partly infeasible without failing.
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>

#include "../support/cli_run.hpp"
#include "../support/disk_mesh.hpp"
#include "../support/sample_paths.hpp"
#include "inflatable/core/config.hpp"
#include "inflatable/flatten/flatten.hpp"
#include "inflatable/mesh/mesh_io.hpp"
#include "inflatable/mesh/mesh_validation.hpp"

using namespace inflatable;
namespace fs = std::filesystem;

TEST_CASE("a planar disk flattens inside the range with sigma_1 = 1 and no singularity", "[validation][flatten]") {
  const mesh::TriMesh disk = testing::ring_disk(100.0, 14);  // 200 mm across: 10 spacings of 20 mm
  mesh::validate_target_surface(disk, "disk");
  const Json cfg = resolve_config(flatten::default_config(), Json::object(), flatten::config_rules(), "test");
  const flatten::FlattenResult r = flatten::run_flatten(disk.V, disk.F, "disk", cfg);
  const auto& fe = r.feasibility;
  std::printf("[flatten disk] %lld faces: strict in range %.4f, mean |s1-1| %.2e, singularities %d, mean dir change %.3f deg\n",
              static_cast<long long>(disk.F.rows()), fe.strict_in_range_fraction, fe.mean_abs_sigma1_dev,
              fe.interior_singularities, fe.mean_direction_change_deg);
  CHECK(fe.strict_in_range_fraction >= 0.99);
  CHECK(fe.mean_abs_sigma1_dev < 1e-3);
  CHECK(fe.interior_singularities == 0);
  CHECK(fe.inverted_faces == 0);
  for (const auto& rr : r.rounds) CHECK(solve::to_string(rr.newton.status) == "converged");
}

TEST_CASE("a subdivided planar disk starts its fine level at the optimum (Loop prolongation of the map)",
          "[validation][flatten]") {
  // The coarse map of a planar disk is affine; the fine level's target is the Loop-subdivided disk, and the
  // same Loop masks applied to the map keep it affine, so the fine round starts converged. (Edge
  // midpoints would not: Loop puts new vertices at 3/8 (a + b) + 1/8 (c + d).)
  const mesh::TriMesh disk = testing::ring_disk(100.0, 8);
  Json user;
  user["target"]["subdivide"] = 1;
  const Json cfg = resolve_config(flatten::default_config(), user, flatten::config_rules(), "test");
  const flatten::FlattenResult r = flatten::run_flatten(disk.V, disk.F, "disk", cfg);
  REQUIRE(r.rounds.size() == 6);
  const auto& fine = r.rounds.back();
  std::printf("[flatten disk subdivided] fine level: %d Newton iterations, energy %.3e, strict in range %.4f\n",
              fine.newton.iterations, fine.newton.energy, r.feasibility.strict_in_range_fraction);
  CHECK(fine.level == 1);
  CHECK(fine.newton.iterations <= 2);
  CHECK(solve::to_string(fine.newton.status) == "converged");
  CHECK(r.feasibility.strict_in_range_fraction >= 0.99);
  CHECK(r.feasibility.mean_abs_sigma1_dev < 1e-3);
}

TEST_CASE("Lilium at 300 mm fits the admissible range", "[validation][flatten][lilium]") {
  const mesh::TriMesh lilium = mesh::read_mesh(testing::shared_data("lilium.obj"));
  Json user;
  user["target"]["size_mm"] = 300.0;
  const Json cfg = resolve_config(flatten::default_config(), user, flatten::config_rules(), "test");
  const flatten::FlattenResult r = flatten::run_flatten(lilium.V, lilium.F, "lilium.obj", cfg);
  const auto& fe = r.feasibility;
  int its = 0;
  for (const auto& rr : r.rounds) its += rr.newton.iterations;
  std::printf("[flatten lilium] in range(+-0.01) %.4f, strict %.4f, mean |s1-1| %.5f, mean dir change %.3f deg, "
              "singularities %d, %d Newton iterations, %.2f s\n",
              fe.in_range_fraction, fe.strict_in_range_fraction, fe.mean_abs_sigma1_dev, fe.mean_direction_change_deg,
              fe.interior_singularities, its, r.newton_seconds + r.local_global.seconds);
  CHECK(fe.in_range_fraction >= 0.97);
  CHECK(fe.mean_abs_sigma1_dev <= 0.005);
  CHECK(fe.mean_direction_change_deg < 5.0);
  CHECK(fe.inverted_faces == 0);
}

TEST_CASE("the hemisphere is reported partly infeasible and flatten still exits 0", "[validation][flatten][cli]") {
  const fs::path out = testing::scratch_dir("inflatable_flatten_hemisphere") / "out";
  fs::remove_all(out);
  const testing::CliRun run = testing::run_cli("-q flatten " + testing::shared_data("half_sphere.obj") +
                                               " --size-mm 200 --out " + out.string());
  INFO(run.err);
  REQUIRE(run.code == 0);
  const Json j = read_json_file((out / "flatten.json").string(), false);
  const double above = j["feasibility"]["above_range_fraction"].get<double>();
  const double below = j["feasibility"]["below_range_fraction"].get<double>();
  std::printf("[flatten hemisphere] in range %.4f, above %.4f, below %.4f\n",
              j["feasibility"]["in_range_fraction"].get<double>(), above, below);
  CHECK(above + below > 0.05);  // a hemisphere needs more contraction than channels give near its pole
  for (const char* f : {"flatten.json", "flat.obj", "target.obj", "fields.ply", "flatten.svg"}) CHECK(fs::exists(out / f));
  // flat.obj keeps the target's vertices and faces, in order.
  const mesh::TriMesh flat = mesh::read_mesh((out / "flat.obj").string());
  const mesh::TriMesh target = mesh::read_mesh((out / "target.obj").string());
  CHECK(flat.F == target.F);
  CHECK(flat.V.col(2).cwiseAbs().maxCoeff() == 0.0);
  CHECK(target.V.colwise().maxCoeff().maxCoeff() - target.V.colwise().minCoeff().minCoeff() > 0);
}
