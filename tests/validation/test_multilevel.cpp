// Multilevel inflation (simulate.cpp: coarse levels of the same layout start the fine solve): the transfer
// between levels is exact for affine deformations, and the multilevel solve reaches the same equilibrium
// as the direct one. (Whether it is faster depends on the size: scripts/bench-simulate.)
#include <catch2/catch.hpp>
#include <omp.h>

#include <cmath>

#include "inflatable/sheet/mesher.hpp"
#include "inflatable/solve/cholmod.hpp"
#include "inflatable/simulate/simulate.hpp"
#include "../support/channel_layout.hpp"
#include "../support/sheet_angles.hpp"
#include "../support/thread_count.hpp"

using namespace inflatable;

TEST_CASE("multilevel transfer reproduces affine deformations of both sheets", "[simulate][multilevel]") {
  const sheet::Layout L = testing::channel_layout(3, 4.0, 2.0, 30.0, 1.0);
  sheet::MeshingOptions coarse_opt, fine_opt;
  coarse_opt.max_area_mm2 = 2.0;
  fine_opt.max_area_mm2 = 0.2;
  const sheet::SheetMesh coarse = sheet::mesh_layout(L, coarse_opt), fine = sheet::mesh_layout(L, fine_opt);
  REQUIRE(fine.num_vertices() > 3 * coarse.num_vertices());
  Mat3 A, B;
  A << 0.9, 0.2, 0.0, -0.1, 1.1, 0.0, 0.3, -0.2, 1.0;
  B << 1.0, -0.3, 0.0, 0.2, 0.8, 0.0, -0.1, 0.4, 1.0;
  const Vec3 a(1.0, -2.0, 0.5), b(-0.5, 0.3, -1.5);
  auto map = [](const Mat3& M, const Vec3& t, const Vec2& p) { return Vec3(M * Vec3(p.x(), p.y(), 0.0) + t); };
  MatX3 top(coarse.num_vertices(), 3), bot(coarse.num_vertices(), 3);
  for (Index v = 0; v < coarse.num_vertices(); ++v) {
    top.row(v) = map(A, a, coarse.V.row(v).transpose()).transpose();
    bot.row(v) = map(B, b, coarse.V.row(v).transpose()).transpose();
  }
  MatX3 ft, fb;
  simulate::transfer_positions(coarse, top, bot, fine, ft, fb);
  double err = 0;
  for (Index v = 0; v < fine.num_vertices(); ++v) {
    const Vec2 p = fine.V.row(v).transpose();
    Vec3 et = map(A, a, p), eb = map(B, b, p);
    if (fine.fused[v]) et = eb = 0.5 * (et + eb);
    err = std::max({err, (ft.row(v).transpose() - et).norm(), (fb.row(v).transpose() - eb).norm()});
  }
  INFO("largest deviation from the affine maps: " << err << " mm");
  CHECK(err < 1e-9);
}

TEST_CASE("multilevel inflation reaches the direct equilibrium", "[simulate][multilevel][validation]") {
  simulate::SimulateInput in;
  in.layout = testing::channel_layout(3, 4.0, 2.0, 30.0, 1.0);
  auto run = [&](const char* ml) {
    const Json user = Json::parse(std::string(R"({"mesh": {"auto_edges_per_channel": 8}, "multilevel": )") + ml + "}");
    return simulate::run_simulate(in, resolve_config(simulate::default_config(), user, simulate::config_rules(), "test"));
  };
  const simulate::SimulateResult direct = run(R"({"max_levels": 0})");
  const simulate::SimulateResult multi = run(R"({"min_dof": 0})");
  REQUIRE(direct.report.status == solve::NewtonStatus::Converged);
  REQUIRE(multi.report.status == solve::NewtonStatus::Converged);
  REQUIRE(direct.levels.empty());
  REQUIRE(multi.levels.size() == 1);  // 8 edges per channel -> one coarse level at 4 (>= 3)
  CHECK(multi.levels[0].status == solve::NewtonStatus::Converged);
  REQUIRE(multi.mesh.num_vertices() == direct.mesh.num_vertices());
  INFO("direct: " << direct.report.iterations << " iterations; multilevel: " << multi.levels[0].iterations << " coarse ("
                  << multi.levels[0].sim_dof << " DoF) + " << multi.report.iterations << " fine (" << multi.sim_dof << " DoF)");
  // Same shape up to a rigid motion (the free sheet's frame comes from its start): compare distances
  // between wall vertices, relative to the sheet's diagonal.
  const sheet::InflatableSheet &sd = *direct.sheet, &sm = *multi.sheet;
  const MatX3 Pd = sd.positions(direct.x, 0), Pm = sm.positions(multi.x, 0);
  std::vector<Index> walls;
  for (Index v = 0; v < direct.mesh.num_vertices(); v += 7)
    if (direct.mesh.fused[v]) walls.push_back(v);
  const double diag = (direct.mesh.V.colwise().maxCoeff() - direct.mesh.V.colwise().minCoeff()).norm();
  double worst = 0;
  for (std::size_t i = 0; i < walls.size(); ++i)
    for (std::size_t j = i + 1; j < walls.size(); ++j) {
      const double dd = (Pd.row(walls[i]) - Pd.row(walls[j])).norm(), dm = (Pm.row(walls[i]) - Pm.row(walls[j])).norm();
      worst = std::max(worst, std::abs(dd - dm) / diag);
    }
  INFO("largest change of a distance between wall vertices: " << 100 * worst << " % of the diagonal");
  CHECK(worst < 1e-3);
  CHECK(std::abs(multi.volume_mm3 - direct.volume_mm3) < 1e-3 * direct.volume_mm3);
}

TEST_CASE("multilevel levels lie between min_edges_per_channel and max_edges_per_channel", "[simulate][multilevel]") {
  // 12 edges across a channel on the sheet itself; area_factor 4 halves the edges per level: 6, 3 (1.5 is
  // below min_edges_per_channel 3). One Newton iteration per level: only the choice of levels is checked.
  simulate::SimulateInput in;
  in.layout = testing::channel_layout(3, 4.0, 2.0, 30.0, 1.0);
  auto levels = [&](double max_edges) {
    const Json user = {{"mesh", {{"auto_edges_per_channel", 12}}},
                       {"newton", {{"max_iterations", 1}}},
                       {"multilevel", {{"min_dof", 0}, {"max_edges_per_channel", max_edges}}}};
    return simulate::run_simulate(in, resolve_config(simulate::default_config(), user, simulate::config_rules(), "test"))
        .levels;
  };
  const auto both = levels(10.0);  // the default
  REQUIRE(both.size() == 2);
  CHECK(both[0].edges_per_channel == Approx(3.0).epsilon(0.01));  // coarsest first
  CHECK(both[1].edges_per_channel == Approx(6.0).epsilon(0.01));
  CHECK(both[1].sim_dof > 3 * both[0].sim_dof);
  const auto coarsest = levels(5.0);  // the 6-edge level is skipped, the 3-edge one stays
  REQUIRE(coarsest.size() == 1);
  CHECK(coarsest[0].edges_per_channel == Approx(3.0).epsilon(0.01));
  CHECK(coarsest[0].sim_dof == both[0].sim_dof);
  CHECK(levels(2.0).empty());  // below min_edges_per_channel: no level is left
}

TEST_CASE("simulate's mesh.wall_min_angle reaches the mesher", "[simulate][validation]") {
  // Walls 0.1 mm wide between 4 mm channels: meshed from their outline, their triangles span the wall with
  // the channels' edge length (about 0.7 mm) along it; refined for the angle bound, none is below 20 degrees.
  simulate::SimulateInput in;
  in.layout = testing::channel_layout(3, 4.0, 0.1, 30.0, 1.0);
  auto min_wall_angle = [&](bool refine) {
    const Json user = {{"mesh", {{"wall_min_angle", refine}}}, {"newton", {{"max_iterations", 1}}},
                       {"multilevel", {{"max_levels", 0}}}};
    const auto r = simulate::run_simulate(in, resolve_config(simulate::default_config(), user, simulate::config_rules(), "test"));
    return testing::min_wall_angle_deg(r.mesh);
  };
  const double plain = min_wall_angle(false), refined = min_wall_angle(true);
  INFO("smallest wall angle: outline only " << plain << " deg, refined " << refined << " deg");
  CHECK(plain < 15.0);
  CHECK(refined >= 20.0 - 1e-6);
}

TEST_CASE("an inflation takes the same path to the same bits on one and on two threads", "[simulate][multilevel]") {
  // A coarse level and a fine level above kSplitMinDof (the split factorization runs its halves at the same
  // time on two threads, one after the other on one): energies, gradients, Hessians and factors have the same
  // bits, so every line-search decision and the equilibrium do too. On two threads the fine level's set-up and
  // symbolic analysis also run on a thread of their own while the coarse level solves on the other one, which
  // gets both threads back afterwards (run_simulate).
  simulate::SimulateInput in;
  in.layout = testing::channel_layout(3, 4.0, 2.0, 30.0, 1.0);
  const Json user = Json::parse(R"({"mesh": {"auto_edges_per_channel": 8}, "multilevel": {"min_dof": 0}})");
  const Json cfg = resolve_config(simulate::default_config(), user, simulate::config_rules(), "test");
  auto run = [&](int threads) {
    testing::ThreadCount tc(threads);
    simulate::SimulateResult r = simulate::run_simulate(in, cfg);
    CHECK(omp_get_max_threads() == threads);  // the caller's thread count is restored
    return r;
  };
  if (omp_get_num_procs() < 2 || omp_get_max_threads() < 2) WARN("one core or thread: both runs take the same path");
  const simulate::SimulateResult one = run(1), two = run(2);
  REQUIRE(two.report.status == solve::NewtonStatus::Converged);
  REQUIRE(two.sim_dof >= solve::CholmodSolver::kSplitMinDof);
  REQUIRE(!two.levels.empty());
  REQUIRE(one.levels.size() == two.levels.size());
  INFO(two.levels.back().iterations << " + " << two.report.iterations << " fine iterations, " << two.sim_dof
                                << " DoF, split separator " << two.report.split_separator);
  CHECK(two.report.split_separator > 0);
  CHECK(one.report.split_separator == two.report.split_separator);
  for (std::size_t k = 0; k < two.levels.size(); ++k) CHECK(one.levels[k].iterations == two.levels[k].iterations);
  CHECK(one.report.iterations == two.report.iterations);
  CHECK(one.report.factorizations == two.report.factorizations);
  CHECK(one.report.energy == two.report.energy);
  CHECK(two.report.t_analyze > 0);  // the analysis done ahead is reported by the fine solve
  CHECK_FALSE(one.prepared_ahead);
  if (omp_get_num_procs() >= 2) CHECK(two.prepared_ahead);
  REQUIRE(one.x.size() == two.x.size());
  CHECK((one.x - two.x).cwiseAbs().maxCoeff() == 0.0);
}
