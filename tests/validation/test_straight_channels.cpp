// Closed form (paper sec. 3.1): straight parallel channels of width w between walls of width d contract
// across the channels to (2w/pi + d)/(w + d) and keep their length along them. Measured away from the
// sealed channel ends: wall centre to wall centre across the sheet at mid-length, and the length of the
// middle wall's centre line over the central half of the sheet.
#include <catch2/catch.hpp>
#include <cmath>

#include "inflatable/simulate/simulate.hpp"
#include "../support/channel_layout.hpp"
#include "../support/sampling.hpp"

using namespace inflatable;


TEST_CASE("straight channels contract by (2w/pi + d)/(w + d) and keep their length", "[physics][validation][channels]") {
  for (double ratio : {2.0, 4.0}) {
    const double d = 2.0, w = ratio * d, len = 60.0;
    const int n = 5;
    simulate::SimulateInput in;
    in.layout = testing::channel_layout(n, w, d, len, 1.0);
    Json cfg = resolve_config(simulate::default_config(), Json::parse(R"({"newton": {"max_iterations": 3000}})"),
                              simulate::config_rules(), "test");
    simulate::SimulateResult r = simulate::run_simulate(in, cfg);
    INFO("w/d = " << ratio << ": " << solve::to_string(r.report.status) << " after " << r.report.iterations
                  << " iterations, " << r.sim_dof << " DoF");
    REQUIRE(r.report.status == solve::NewtonStatus::Converged);
    const sheet::InflatableSheet& s = *r.sheet;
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
