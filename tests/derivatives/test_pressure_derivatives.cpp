// Pressure element: FD gradient/Hessian, block structure, closed-surface volume and area-normal identity.
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <catch2/catch.hpp>
#include <random>

#include "../support/finite_difference.hpp"
#include "inflatable/sheet/pressure.hpp"

using namespace inflatable;
using namespace inflatable::sheet;
using inflatable::testing::check_gradient;
using inflatable::testing::check_hessian;
using inflatable::testing::FdOptions;

namespace {
Mat3 unflat(const Eigen::VectorXd& x) { return Eigen::Map<const Mat3>(x.data()); }
Eigen::VectorXd flat(const Mat3& X) { return Eigen::Map<const Vec9>(X.data()); }
Mat3 face(const Vec3& a, const Vec3& b, const Vec3& c) {
  Mat3 X;
  X << a, b, c;
  return X;
}
}  // namespace

TEST_CASE("pressure element FD gradient and Hessian", "[pressure][derivatives]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-2, 2);
  for (const double sign : {1.0, -1.0}) {
    for (int trial = 0; trial < 10; ++trial) {
      Mat3 X;
      for (int i = 0; i < 9; ++i) X.data()[i] = u(rng);
      const double p = 0.02;  // MPa
      auto f = [&](const Eigen::VectorXd& x) { return pressure_element(unflat(x), p, sign, nullptr, nullptr); };
      auto g = [&](const Eigen::VectorXd& x) {
        Vec9 gr;
        pressure_element(unflat(x), p, sign, &gr, nullptr);
        return Eigen::VectorXd(gr);
      };
      Vec9 grad;
      Mat9 hess;
      const double E = pressure_element(X, p, sign, &grad, &hess);
      CHECK(E == Approx(-p * sign * X.determinant() / 6.0).epsilon(1e-14));
      CHECK(E == Approx(-p * volume_element(X, sign)).epsilon(1e-14));
      FdOptions opt;
      // det(X) is affine in each single coordinate, so central differences along coordinate axes are exact
      // up to round-off for both the gradient and the Hessian: demand round-off accuracy instead of h^2.
      opt.rel_tol = 1e-9;
      opt.label = "pressure gradient";
      check_gradient(f, flat(X), grad, opt);
      opt.label = "pressure Hessian";
      check_hessian(g, flat(X), hess, opt);
      // Structure: zero diagonal blocks; block (a, a+1) = (p s / 6) [x_c]_x.
      for (int a = 0; a < 3; ++a) {
        CHECK(hess.block<3, 3>(3 * a, 3 * a).isZero(0.0));
        const int b = (a + 1) % 3, c = (a + 2) % 3;
        const Vec3 w(0.3, -0.7, 1.1);
        CHECK((hess.block<3, 3>(3 * a, 3 * b) * w - (p * sign / 6.0) * X.col(c).cross(w)).norm() < 1e-14);
        CHECK((grad.segment<3>(3 * a) + (p * sign / 6.0) * X.col(b).cross(X.col(c))).norm() < 1e-15);
      }
    }
  }
}

TEST_CASE("pressure: closed tetrahedron volume and area-weighted normals", "[pressure]") {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int trial = 0; trial < 10; ++trial) {
    Vec3 v[4];
    for (auto& q : v) q = Vec3(u(rng), u(rng), u(rng));
    Mat3 E;
    E << v[1] - v[0], v[2] - v[0], v[3] - v[0];
    if (E.determinant() < 0) std::swap(v[1], v[2]);
    E << v[1] - v[0], v[2] - v[0], v[3] - v[0];
    const double vol = E.determinant() / 6.0;
    REQUIRE(vol > 1e-3);
    // Outward oriented faces of a positively oriented tetrahedron.
    const int faces[4][3] = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
    double sum = 0.0;
    Vec3 shift(10, -20, 30);
    double sum_shifted = 0.0;
    const double p = 0.05;
    Eigen::Matrix<double, 3, 4> vgrad = Eigen::Matrix<double, 3, 4>::Zero();  // dE/dv
    Eigen::Matrix<double, 3, 4> normals = Eigen::Matrix<double, 3, 4>::Zero();  // sum of A n over incident faces
    for (const auto& fc : faces) {
      const Mat3 X = face(v[fc[0]], v[fc[1]], v[fc[2]]);
      sum += volume_element(X, 1.0);
      sum_shifted += volume_element(X.colwise() + shift, 1.0);
      // A top face (s=+1) equals the reversed face on the bottom sheet (s=-1).
      CHECK(volume_element(X, 1.0) == Approx(volume_element(face(v[fc[0]], v[fc[2]], v[fc[1]]), -1.0)));
      Vec9 g;
      pressure_element(X, p, 1.0, &g, nullptr);
      const Vec3 an = 0.5 * (X.col(1) - X.col(0)).cross(X.col(2) - X.col(0));
      for (int a = 0; a < 3; ++a) {
        vgrad.col(fc[a]) += g.segment<3>(3 * a);
        normals.col(fc[a]) += an;
      }
    }
    CHECK(sum == Approx(vol).epsilon(1e-12));
    CHECK(sum_shifted == Approx(vol).epsilon(1e-9));
    // Over a closed fan the triple-product gradient equals -p (1/3) sum A n.
    CHECK((vgrad + (p / 3.0) * normals).norm() < 1e-12 * normals.norm());
  }
}
