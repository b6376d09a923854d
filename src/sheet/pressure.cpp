// Pressure potential -p s det(X)/6 of one sheet triangle (see pressure.hpp).
#include "inflatable/sheet/pressure.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace inflatable::sheet {

double volume_element(const Mat3& X, double sign) { return sign * X.determinant() / 6.0; }

double pressure_element(const Mat3& X, double pressure, double sign, Vec9* grad, Mat9* hess) {
  const double c = -pressure * sign / 6.0;  // E = c det(X)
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
  const double w = -(-pressure * sign / 6.0);  // -c
  // d/dx_b (c x_b x x_c) = -c [x_c]_x for the cyclic pair (a, b); block (b, a) is the transpose. [v]_x has a
  // zero diagonal, so only its six off-diagonal entries are added (the same products as -c [v]_x).
  const auto add = [&](int a, int b, const Vec3& v) {
    const double bxy = w * -v.z(), bxz = w * v.y(), byx = w * v.z(), byz = w * -v.x(), bzx = w * -v.y(),
                 bzy = w * v.x();
    const int ra = 3 * a, rb = 3 * b;
    H(ra + 0, rb + 1) += bxy;
    H(ra + 0, rb + 2) += bxz;
    H(ra + 1, rb + 0) += byx;
    H(ra + 1, rb + 2) += byz;
    H(ra + 2, rb + 0) += bzx;
    H(ra + 2, rb + 1) += bzy;
    H(rb + 1, ra + 0) += bxy;
    H(rb + 2, ra + 0) += bxz;
    H(rb + 0, ra + 1) += byx;
    H(rb + 2, ra + 1) += byz;
    H(rb + 0, ra + 2) += bzx;
    H(rb + 1, ra + 2) += bzy;
  };
  add(0, 1, X.col(2));
  add(1, 2, X.col(0));
  add(2, 0, X.col(1));
}

}  // namespace inflatable::sheet
