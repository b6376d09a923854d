// Target attraction: closed form and FD gradient/Hessian.
#include <catch2/catch.hpp>
#include <random>

#include "../support/finite_difference.hpp"
#include "inflatable/sheet/attraction.hpp"

using namespace inflatable;
using namespace inflatable::sheet;
using inflatable::testing::check_gradient;
using inflatable::testing::check_hessian;
using inflatable::testing::FdOptions;

TEST_CASE("attraction vertex: closed form", "[attraction]") {
  Vec3 g;
  Mat3 H;
  const Vec3 x(1, 2, 3), t(1, 0, 3);
  CHECK(attraction_vertex(x, t, 0.5, &g, &H) == Approx(0.5 * 0.5 * 4.0));
  CHECK((g - Vec3(0, 1.0, 0)).norm() < 1e-15);
  CHECK((H - 0.5 * Mat3::Identity()).norm() < 1e-15);
  CHECK(attraction_vertex(t, t, 0.5, &g, nullptr) == 0.0);
  CHECK(g.isZero(0.0));
}

TEST_CASE("attraction vertex FD gradient and Hessian", "[attraction][derivatives]") {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> u(-5, 5);
  for (int trial = 0; trial < 10; ++trial) {
    const Vec3 x(u(rng), u(rng), u(rng)), t(u(rng), u(rng), u(rng));
    const double w = 0.1 + 0.1 * trial;
    auto f = [&](const Eigen::VectorXd& y) { return attraction_vertex(Vec3(y), t, w, nullptr, nullptr); };
    auto g = [&](const Eigen::VectorXd& y) {
      Vec3 gr;
      attraction_vertex(Vec3(y), t, w, &gr, nullptr);
      return Eigen::VectorXd(gr);
    };
    Vec3 grad;
    Mat3 hess;
    attraction_vertex(x, t, w, &grad, &hess);
    FdOptions opt;
    opt.rel_tol = 1e-9;  // quadratic energy: central differences are exact up to round-off
    opt.label = "attraction gradient";
    check_gradient(f, Eigen::VectorXd(x), Eigen::VectorXd(grad), opt);
    opt.label = "attraction Hessian";
    check_hessian(g, Eigen::VectorXd(x), Eigen::MatrixXd(hess), opt);
  }
}
