// Once taut, the inflated shape barely depends on the pressure (paper sec. 8.1): doubling the pressure
// moves no vertex by more than 0.5 % of the bounding-box diagonal.
#include <catch2/catch.hpp>

#include "inflatable/sheet/layout_io.hpp"
#include "inflatable/simulate/simulate.hpp"
#include "../support/sample_paths.hpp"

using namespace inflatable;

TEST_CASE("doubling the pressure of a taut sheet hardly moves it", "[physics][validation][pressure]") {
  // Inflate at p, then double the pressure starting from that equilibrium (the physical experiment; a
  // fresh solve could land in another of the free sheet's equilibria).
  simulate::SimulateInput in;
  in.layout = sheet::read_layout_json(testing::sample("straight_channels/layout.json"));
  Json base = Json::parse(R"({"newton": {"max_iterations": 4000}})");
  Json cfg1 = resolve_config(simulate::default_config(), base, simulate::config_rules(), "test");
  base["physics"]["pressure_mpa"] = 2 * cfg1["physics"]["pressure_mpa"].get<double>();
  Json cfg2 = resolve_config(simulate::default_config(), base, simulate::config_rules(), "test");
  simulate::SimulateResult r1 = simulate::run_simulate(in, cfg1);
  REQUIRE(r1.report.status == solve::NewtonStatus::Converged);
  simulate::SimulateInput in2;
  in2.has_mesh = true;
  in2.mesh = r1.mesh;
  in2.has_initial_state = true;
  in2.initial_state = r1.x;
  simulate::SimulateResult r2 = simulate::run_simulate(in2, cfg2);
  REQUIRE(r2.report.status == solve::NewtonStatus::Converged);
  REQUIRE(r1.mesh.num_vertices() == r2.mesh.num_vertices());
  const sheet::InflatableSheet& s = *r1.sheet;
  double max_move = 0;
  for (int sh = 0; sh < 2; ++sh) {
    const MatX3 P1 = s.positions(r1.x, sh), P2 = s.positions(r2.x, sh);
    max_move = std::max(max_move, (P1 - P2).rowwise().norm().maxCoeff());
  }
  const MatX3 P1 = s.positions(r1.x, 0);
  const double diag = (P1.colwise().maxCoeff() - P1.colwise().minCoeff()).norm();
  INFO("largest vertex move " << max_move << " mm, diagonal " << diag << " mm; second solve "
                              << r2.report.iterations << " iterations");
  CHECK(max_move <= 0.005 * diag);
  CHECK(r2.volume_mm3 >= r1.volume_mm3);
}
