// Closed form (metric): a disk whose radial wedge walls take a constant fraction f of the angle keeps its
// radial lengths and contracts circumferentially by c = (2w/pi + d)/(w + d) = (2/pi)(1 - f) + f, so it
// inflates to a cone with sin(half apex angle) = c (a point at geodesic distance s from the apex lies at
// distance s c from the axis).
//
// Measured: rings of wall-centre points at rest radii 24..48 mm (away from the fused hub, r <= 8, which
// does not contract, and from the free rim); the cone axis through the ring centroids; sin(beta) = slope
// of the ring radius over the rest radius (walls do not stretch along their length). Tolerance 5 %: the
// contraction formula is for long parallel channels, and here the channel width varies linearly along
// each wedge (about 1 channel width per 8 mm), which the metric prediction ignores; the tubes' own
// curvature (the ring points sit on wall centres, the channels bulge between them) adds about 1 %.
#include <catch2/catch.hpp>
#include <cmath>

#include "inflatable/sheet/layout_io.hpp"
#include "inflatable/simulate/simulate.hpp"
#include "../support/sample_paths.hpp"
#include "../support/sampling.hpp"

using namespace inflatable;


TEST_CASE("a disk with radial channels inflates to the predicted cone", "[physics][validation][cone]") {
  simulate::SimulateInput in;
  in.layout = sheet::read_layout_json(testing::sample("radial_disk/layout.json"));
  Json cfg = resolve_config(simulate::default_config(), Json::parse(R"({"newton": {"max_iterations": 4000}})"),
                            simulate::config_rules(), "test");
  simulate::SimulateResult r = simulate::run_simulate(in, cfg);
  INFO("status " << solve::to_string(r.report.status) << " after " << r.report.iterations << " iterations");
  REQUIRE(r.report.status == solve::NewtonStatus::Converged);
  const sheet::InflatableSheet& s = *r.sheet;
  const MatX3 P = s.positions(r.x, 0);
  const int walls = 24;
  const std::vector<double> radii = {24, 32, 40, 48};
  std::vector<std::vector<Vec3>> rings;
  std::vector<Vec3> centroids;
  for (double rr : radii) {
    std::vector<Vec3> ring;
    Vec3 c = Vec3::Zero();
    for (int k = 0; k < walls; ++k) {
      const double t = 2 * M_PI * k / walls;
      ring.push_back(testing::deployed_point(r.mesh, P, Vec2(rr * std::cos(t), rr * std::sin(t))));
      c += ring.back() / walls;
    }
    rings.push_back(ring);
    centroids.push_back(c);
  }
  const Vec3 axis = (centroids.back() - centroids.front()).normalized();
  std::vector<double> rho;
  for (std::size_t i = 0; i < radii.size(); ++i) {
    double sum = 0;
    for (const Vec3& q : rings[i]) {
      const Vec3 d = q - centroids[i];
      sum += (d - d.dot(axis) * axis).norm();
    }
    rho.push_back(sum / walls);
  }
  // least-squares slope of rho over the rest radius
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < radii.size(); ++i) {
    mx += radii[i] / radii.size();
    my += rho[i] / radii.size();
  }
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < radii.size(); ++i) {
    sxy += (radii[i] - mx) * (rho[i] - my);
    sxx += (radii[i] - mx) * (radii[i] - mx);
  }
  const double sin_beta = sxy / sxx;
  const double f = 0.2;  // wall fraction of the sample (scripts/make-samples)
  const double predicted = 2 / M_PI * (1 - f) + f;
  INFO("sin(half apex) measured " << sin_beta << " predicted " << predicted << "; apex angle measured "
                                   << 2 * std::asin(std::min(1.0, sin_beta)) * 180 / M_PI << " deg, predicted "
                                   << 2 * std::asin(predicted) * 180 / M_PI << " deg");
  CHECK(std::abs(sin_beta - predicted) / predicted < 0.05);
}
