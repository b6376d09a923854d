// Pressure potential -p s det(X)/6 of one sheet triangle (see pressure.hpp).
#include "inflatable/sheet/pressure.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace inflatable::sheet {

namespace {

// [v]_x, the matrix with [v]_x w = v x w.
inline Mat3 cross_matrix(const Vec3& v) {
  Mat3 M;
  M << 0.0, -v.z(), v.y(),  //
      v.z(), 0.0, -v.x(),   //
      -v.y(), v.x(), 0.0;
  return M;
}

}  // namespace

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
    // d/dx_b (c x_b x x_c) = -c [x_c]_x for the cyclic pair (a, b); block (b, a) is the transpose.
    for (int a = 0; a < 3; ++a) {
      const int b = (a + 1) % 3, e = (a + 2) % 3;
      const Mat3 B = -c * cross_matrix(X.col(e));
      hess->block<3, 3>(3 * a, 3 * a).setZero();
      hess->block<3, 3>(3 * a, 3 * b) = B;
      hess->block<3, 3>(3 * b, 3 * a) = B.transpose();
    }
  }
  return c * X.determinant();
}

}  // namespace inflatable::sheet
