#include "inflatable/sheet/bending.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace inflatable::sheet {

namespace {
Mat3 cross_matrix(const Vec3& v) {
  Mat3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}
}  // namespace

double dihedral_angle(const Mat34& X, Vec12* grad, Mat12* hess) {
  const Vec3 a = X.col(1) - X.col(0);  // shared edge e
  const Vec3 b = X.col(2) - X.col(0);
  const Vec3 c = X.col(3) - X.col(0);
  const Vec3 n1 = a.cross(b), n2 = c.cross(a);
  const double el = a.norm();
  const double theta = std::atan2(n1.cross(n2).dot(a) / el, n1.dot(n2));
  if (!grad && !hess) return theta;

  const double a2 = a.squaredNorm(), n1s = n1.squaredNorm(), n2s = n2.squaredNorm();
  const double t1 = b.dot(a) / a2, t2 = c.dot(a) / a2;
  const Vec3 g2 = -el / n1s * n1, g3 = -el / n2s * n2;
  Vec12 g;
  g.segment<3>(0) = -(1 - t1) * g2 - (1 - t2) * g3;
  g.segment<3>(3) = -t1 * g2 - t2 * g3;
  g.segment<3>(6) = g2;
  g.segment<3>(9) = g3;
  if (grad) *grad = g;
  if (!hess) return theta;

  // Derivatives (3x3 blocks, column j = corner j) of n1, n2, |e|, t1, t2.
  const Mat3 I = Mat3::Identity();
  const Mat3 Ax = cross_matrix(a), Bx = cross_matrix(b), Cx = cross_matrix(c);
  const Mat3 dn1[4] = {Bx - Ax, -Bx, Ax, Mat3::Zero()};
  const Mat3 dn2[4] = {Ax - Cx, Cx, Mat3::Zero(), -Ax};
  const Vec3 eh = a / el;
  const Vec3 del[4] = {-eh, eh, Vec3::Zero(), Vec3::Zero()};
  const double ba = b.dot(a), ca = c.dot(a);
  const Vec3 dt1[4] = {(-a - b) / a2 + 2 * ba / (a2 * a2) * a, b / a2 - 2 * ba / (a2 * a2) * a, a / a2, Vec3::Zero()};
  const Vec3 dt2[4] = {(-a - c) / a2 + 2 * ca / (a2 * a2) * a, c / a2 - 2 * ca / (a2 * a2) * a, Vec3::Zero(), a / a2};
  const Mat3 P1 = I - 2.0 / n1s * n1 * n1.transpose();
  const Mat3 P2 = I - 2.0 / n2s * n2 * n2.transpose();
  Mat12 H;
  for (int j = 0; j < 4; ++j) {
    const Mat3 Dg2 = -(n1 / n1s) * del[j].transpose() - (el / n1s) * P1 * dn1[j];
    const Mat3 Dg3 = -(n2 / n2s) * del[j].transpose() - (el / n2s) * P2 * dn2[j];
    H.block<3, 3>(0, 3 * j) = -(1 - t1) * Dg2 + g2 * dt1[j].transpose() - (1 - t2) * Dg3 + g3 * dt2[j].transpose();
    H.block<3, 3>(3, 3 * j) = -t1 * Dg2 - g2 * dt1[j].transpose() - t2 * Dg3 - g3 * dt2[j].transpose();
    H.block<3, 3>(6, 3 * j) = Dg2;
    H.block<3, 3>(9, 3 * j) = Dg3;
  }
  *hess = 0.5 * (H + H.transpose());
  return theta;
}

double hinge_stiffness(double bending_stiffness, double rest_edge_length, double rest_area_sum) {
  return 0.5 * bending_stiffness * rest_edge_length * rest_edge_length / rest_area_sum;
}

double crease_pair_element(const Mat36& X, double kappa, Vec18* grad, Mat18* hess, bool gauss_newton) {
  static constexpr int top[4] = {0, 1, 2, 3}, bot[4] = {0, 1, 4, 5};
  Mat34 XT, XB;
  for (int k = 0; k < 4; ++k) {
    XT.col(k) = X.col(top[k]);
    XB.col(k) = X.col(bot[k]);
  }
  const bool deriv = grad || hess;
  Vec12 gT, gB;
  Mat12 HT, HB;
  // Wrapped to [-pi, pi]: at a zero-width fusing curve between two round tubes each sheet folds by
  // nearly pi, theta_top ~ pi and theta_bottom ~ -pi, and either may wrap across +-pi; their sum does not.
  const bool second = hess && !gauss_newton;
  const double s = std::remainder(dihedral_angle(XT, deriv ? &gT : nullptr, second ? &HT : nullptr) +
                                      dihedral_angle(XB, deriv ? &gB : nullptr, second ? &HB : nullptr),
                                  2 * M_PI);
  if (!deriv) return kappa * s * s;
  Vec18 g = Vec18::Zero();
  for (int k = 0; k < 4; ++k) {
    g.segment<3>(3 * top[k]) += gT.segment<3>(3 * k);
    g.segment<3>(3 * bot[k]) += gB.segment<3>(3 * k);
  }
  if (grad) *grad = 2 * kappa * s * g;
  if (hess && gauss_newton) *hess = 2 * kappa * g * g.transpose();
  if (second) {
    Mat18 H = Mat18::Zero();
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        H.block<3, 3>(3 * top[a], 3 * top[b]) += HT.block<3, 3>(3 * a, 3 * b);
        H.block<3, 3>(3 * bot[a], 3 * bot[b]) += HB.block<3, 3>(3 * a, 3 * b);
      }
    *hess = 2 * kappa * (g * g.transpose() + s * H);
  }
  return kappa * s * s;
}

}  // namespace inflatable::sheet
