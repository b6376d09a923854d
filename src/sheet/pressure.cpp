// Pressure potential -p s det(X)/6 of one sheet triangle (see pressure.hpp).
#include "inflatable/sheet/pressure.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace inflatable::sheet {

double volume_element(const Mat3& X, double sign) { return sign * X.determinant() / 6.0; }

namespace {
double energy_factor(double pressure, double sign) { return -pressure * sign / 6.0; }  // E = c det(X)
}  // namespace

double pressure_element(const Mat3& X, double pressure, double sign, Vec9* grad, Mat9* hess) {
  const double c = energy_factor(pressure, sign);
  if (grad) {
    for (int a = 0; a < 3; ++a) {
      const int b = (a + 1) % 3, e = (a + 2) % 3;
      grad->segment<3>(3 * a) = c * X.col(b).cross(X.col(e));
    }
  }
  if (hess) {
    hess->setZero();
    add_pressure_hessian(X, pressure, sign, *hess);
  }
  return c * X.determinant();
}

void add_pressure_hessian(const Mat3& X, double pressure, double sign, Mat9& H) {
  const double w = -energy_factor(pressure, sign);
  // d/dx_b (c x_b x x_c) = -c [x_c]_x for the cyclic pair (a, b); block (b, a) is the transpose. [v]_x has a
  // zero diagonal, so only its six off-diagonal entries (row r[k], column q[k]) are added.
  static constexpr int r[6] = {0, 0, 1, 1, 2, 2}, q[6] = {1, 2, 0, 2, 0, 1};
  const auto add = [&](int a, int b, const Vec3& v) {
    const double m[6] = {w * -v.z(), w * v.y(), w * v.z(), w * -v.x(), w * -v.y(), w * v.x()};
    for (int k = 0; k < 6; ++k) {
      H(3 * a + r[k], 3 * b + q[k]) += m[k];
      H(3 * b + q[k], 3 * a + r[k]) += m[k];
    }
  };
  add(0, 1, X.col(2));
  add(1, 2, X.col(0));
  add(2, 0, X.col(1));
}

}  // namespace inflatable::sheet
