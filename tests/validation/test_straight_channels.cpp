// Closed form (paper sec. 3.1): straight parallel channels of width w between walls of width d contract
// across the channels to (2w/pi + d)/(w + d) and keep their length along them. Measured away from the
// sealed channel ends: wall centre to wall centre across the sheet at mid-length, and the length of the
// middle wall's centre line over the central half of the sheet.
#include <catch2/catch.hpp>
#include <cmath>

#include "inflatable/simulate/simulate.hpp"
#include "../support/sampling.hpp"

using namespace inflatable;

namespace {
// `n` channels of width w between n + 1 walls of width d, length `len` (mm), polylines sampled every `seg`.
sheet::Layout channel_layout(int n, double w, double d, double len, double seg) {
  sheet::Layout L;
  const int nx = static_cast<int>(std::round(len / seg));
  std::vector<double> ys;
  for (int c = 0; c <= n; ++c) {
    ys.push_back(c * (w + d));
    ys.push_back(c * (w + d) + d);
  }
  const double H = ys.back();
  sheet::Polyline b;
  b.closed = true;
  for (int i = 0; i < nx; ++i) b.points.emplace_back(len * i / nx, 0.0);
  for (std::size_t j = 0; j + 1 < ys.size(); ++j) b.points.emplace_back(len, ys[j]);
  for (int i = nx; i > 0; --i) b.points.emplace_back(len * i / nx, H);
  for (std::size_t j = ys.size() - 1; j > 0; --j) b.points.emplace_back(0.0, ys[j]);
  L.boundary.push_back(b);
  for (std::size_t j = 1; j + 1 < ys.size(); ++j) {
    sheet::Polyline wall;
    for (int i = 0; i <= nx; ++i) wall.points.emplace_back(len * i / nx, ys[j]);
    L.walls.push_back(wall);
  }
  for (int c = 0; c <= n; ++c) L.fused_seeds.emplace_back(len / 2, c * (w + d) + d / 2);
  L.spacing_mm = w + d;
  L.source = "channels";
  return L;
}
}  // namespace

TEST_CASE("straight channels contract by (2w/pi + d)/(w + d) and keep their length", "[physics][validation][channels]") {
  for (double ratio : {2.0, 4.0}) {
    const double d = 2.0, w = ratio * d, len = 60.0;
    const int n = 5;
    simulate::SimulateInput in;
    in.layout = channel_layout(n, w, d, len, 1.0);
    Json cfg = resolve_config(simulate::default_config(), Json::parse(R"({"newton": {"max_iterations": 3000}})"),
                              simulate::config_rules(), "test");
    simulate::SimulateResult r = simulate::run_simulate(in, cfg);
    INFO("w/d = " << ratio << ": " << solve::to_string(r.report.status) << " after " << r.report.iterations
                  << " iterations, " << r.sim_dof << " DoF");
    REQUIRE(r.report.status == solve::NewtonStatus::Converged);
    sheet::InflatableSheet s(r.mesh, r.physics);
    const MatX3 P = s.positions(r.x, 0);
    auto centre = [&](int wall, double x) {
      return testing::deployed_point(r.mesh, P, Vec2(x, wall * (w + d) + d / 2));
    };
    // contraction: sum of wall-centre to wall-centre distances across the sheet at mid-length
    double across = 0;
    for (int c = 0; c < n; ++c) across += (centre(c + 1, len / 2) - centre(c, len / 2)).norm();
    const double contraction = across / (n * (w + d));
    const double expected = (2 * w / M_PI + d) / (w + d);
    // length: polyline along the middle wall over [len/4, 3 len/4]
    double along = 0;
    const int steps = 30;
    for (int i = 0; i < steps; ++i)
      along += (centre(n / 2, len / 4 + len / 2 * (i + 1) / steps) - centre(n / 2, len / 4 + len / 2 * i / steps)).norm();
    const double length_ratio = along / (len / 2);
    INFO("contraction " << contraction << " expected " << expected << "; length ratio " << length_ratio);
    CHECK(std::abs(contraction - expected) / expected < 0.03);
    CHECK(std::abs(length_ratio - 1) < 0.02);
  }
}
