// Closed form (paper sec. 3.1): a sheet of straight parallel channels of width w between walls of width
// d contracts across the channels to (2w/pi + d)/(w + d) and keeps its length along them.
#include <catch2/catch.hpp>
#include <cmath>

#include "inflatable/simulate/inflation_problem.hpp"
#include "inflatable/simulate/simulate.hpp"
#include "../support/structured_sheets.hpp"

using namespace inflatable;

namespace {
struct ChannelResult {
  double contraction, length_ratio;
  solve::NewtonReport report;
};

ChannelResult inflate_channels(double w, double d) {
  const int channels = 6, rows = 7;
  const double length = 12 * (w + d);
  sheet::SheetMesh m = testing::straight_channels(channels, w, d, length, w / 4, rows);
  simulate::SimulateInput in;
  in.has_mesh = true;
  in.mesh = m;
  Json cfg = resolve_config(simulate::default_config(), Json::object(), simulate::config_rules(), "test");
  simulate::SimulateResult r = simulate::run_simulate(in, cfg);
  sheet::InflatableSheet sheet(r.mesh, r.physics);
  const MatX3 P = sheet.positions(r.x, 0);
  // Wall centre lines: midway between the two fused rows of each wall; measure at mid-length between
  // the first and last wall, and the length of the central wall over the middle half.
  const MatX2& V = r.mesh.V;
  auto nearest = [&](double x, double y) {
    Index best = 0;
    ((V.rowwise() - Eigen::RowVector2d(x, y)).rowwise().squaredNorm()).minCoeff(&best);
    return best;
  };
  const double xm = length / 2;
  const double y_first = d / 2, y_last = channels * (w + d) + d / 2;
  auto wall_mid = [&](double x, double yc) {
    const Vec3 a = P.row(nearest(x, yc - d / 2)), b = P.row(nearest(x, yc + d / 2));
    return Vec3(0.5 * (a + b));
  };
  const double rest_span = y_last - y_first;
  const double span = (wall_mid(xm, y_last) - wall_mid(xm, y_first)).norm();
  const double yc = 3 * (w + d) + d / 2;
  const double rest_len = length / 2;
  const double len = (wall_mid(length * 0.75, yc) - wall_mid(length * 0.25, yc)).norm();
  return {span / rest_span, len / rest_len, r.report};
}
}  // namespace

TEST_CASE("straight channels contract by (2w/pi + d)/(w + d) and keep their length", "[validation][channels]") {
  for (double ratio : {3.0, 6.0}) {
    const double d = 1.0, w = ratio * d;
    ChannelResult r = inflate_channels(w, d);
    INFO("w/d = " << ratio << " iterations " << r.report.iterations << " status " << solve::to_string(r.report.status));
    REQUIRE(r.report.status == solve::NewtonStatus::Converged);
    const double expected = (2 * w / M_PI + d) / (w + d);
    INFO("contraction " << r.contraction << " expected " << expected << " length ratio " << r.length_ratio);
    CHECK(std::abs(r.contraction - expected) / expected < 0.03);
    CHECK(std::abs(r.length_ratio - 1) < 0.02);
  }
}
