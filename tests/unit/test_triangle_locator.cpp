// Point location (geometry/triangle_locator): inside points with exact barycentric coordinates, points on
// edges, points outside the mesh (nearest triangle, clamped coordinates, distance), far outside the grid
// and non-finite queries.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "../support/test_meshes.hpp"
#include "inflatable/geometry/triangle_locator.hpp"

using namespace inflatable;

TEST_CASE("triangle locator finds containing faces and nearest faces", "[geometry][locator]") {
  const auto g = testing::grid(21, 11);  // [0, 20] x [0, 10], unit spacing
  const MatX2 V = g.V.leftCols(2);
  const MatX3i F = g.F;
  const geometry::TriangleLocator loc(V, F);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int i = 0; i < 500; ++i) {
    const Vec2 p(20 * U(rng), 10 * U(rng));
    const geometry::Location L = loc.locate(p);
    REQUIRE(L.face >= 0);
    CHECK(L.distance == 0.0);
    CHECK(L.bary.minCoeff() >= -1e-12);
    CHECK(L.bary.sum() == Approx(1.0));
    const Vec2 q = L.bary[0] * V.row(F(L.face, 0)) + L.bary[1] * V.row(F(L.face, 1)) + L.bary[2] * V.row(F(L.face, 2));
    CHECK((q - p).norm() < 1e-12);
  }
  // Outside: the nearest point of the mesh, its distance.
  const geometry::Location out = loc.locate(Vec2(25.0, 5.5));
  REQUIRE(out.face >= 0);
  CHECK(out.distance == Approx(5.0));
  const Vec2 q = out.bary[0] * V.row(F(out.face, 0)) + out.bary[1] * V.row(F(out.face, 1)) + out.bary[2] * V.row(F(out.face, 2));
  CHECK((q - Vec2(20.0, 5.5)).norm() < 1e-12);
  // Far outside the bucket grid (more rings than the grid has) and below it.
  const geometry::Location far = loc.locate(Vec2(1000.0, -500.0));
  REQUIRE(far.face >= 0);
  CHECK(far.distance == Approx((Vec2(1000.0, -500.0) - Vec2(20.0, 0.0)).norm()));
  // Non-finite queries find nothing.
  CHECK(loc.locate(Vec2(std::numeric_limits<double>::quiet_NaN(), 0.0)).face == -1);
}
