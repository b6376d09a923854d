// Discrete-shells hinge energy (see bending.hpp). The angle is written as atan2(Y, X) of two smooth
// functions of the relative positions e = x1 - x0, p = x2 - x0, q = x3 - x0 (9 variables, translation
// invariance removed); their exact first and second derivatives are propagated by a small second-order
// forward-mode type (value, gradient, Hessian), then mapped back to the 12 node coordinates.
#include "inflatable/sheet/bending.hpp"

#include <array>
#include <cmath>

namespace inflatable::sheet {

namespace {

using G9 = Eigen::Matrix<double, 9, 1>;
using H9 = Eigen::Matrix<double, 9, 9>;

// Second-order forward-mode number over 9 variables. WithHess = false skips the Hessian.
template <bool WithHess>
struct Jet {
  double v = 0;
  G9 g = G9::Zero();
  H9 h;  // only meaningful when WithHess
  Jet() {
    if constexpr (WithHess) h.setZero();
  }
  static Jet variable(double value, int i) {
    Jet j;
    j.v = value;
    j.g[i] = 1.0;
    return j;
  }
};

template <bool W>
Jet<W> operator+(const Jet<W>& a, const Jet<W>& b) {
  Jet<W> r;
  r.v = a.v + b.v;
  r.g = a.g + b.g;
  if constexpr (W) r.h = a.h + b.h;
  return r;
}
template <bool W>
Jet<W> operator-(const Jet<W>& a, const Jet<W>& b) {
  Jet<W> r;
  r.v = a.v - b.v;
  r.g = a.g - b.g;
  if constexpr (W) r.h = a.h - b.h;
  return r;
}
template <bool W>
Jet<W> operator*(const Jet<W>& a, const Jet<W>& b) {
  Jet<W> r;
  r.v = a.v * b.v;
  r.g = a.v * b.g + b.v * a.g;
  if constexpr (W) {
    const H9 outer = a.g * b.g.transpose();
    r.h = a.v * b.h + b.v * a.h + outer + outer.transpose();
  }
  return r;
}
// Scalar function f of a jet with f' = d1 and f'' = d2 at a.v.
template <bool W>
Jet<W> chain(const Jet<W>& a, double f, double d1, double d2) {
  Jet<W> r;
  r.v = f;
  r.g = d1 * a.g;
  if constexpr (W) r.h = d1 * a.h + d2 * (a.g * a.g.transpose());
  return r;
}

template <bool W>
using JVec = std::array<Jet<W>, 3>;

template <bool W>
JVec<W> cross(const JVec<W>& a, const JVec<W>& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
template <bool W>
Jet<W> dot(const JVec<W>& a, const JVec<W>& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// theta(e, p, q) with derivatives w.r.t. the 9 relative variables; returns false when degenerate.
template <bool W>
bool angle_jet(const Vec3& e0, const Vec3& p0, const Vec3& q0, double& theta, G9& g, H9* h) {
  JVec<W> e, p, q;
  for (int c = 0; c < 3; ++c) {
    e[c] = Jet<W>::variable(e0[c], c);
    p[c] = Jet<W>::variable(p0[c], 3 + c);
    q[c] = Jet<W>::variable(q0[c], 6 + c);
  }
  const JVec<W> a = cross(e, p);  // normal of (x0, x1, x2)
  const JVec<W> b = cross(q, e);  // normal of (x1, x0, x3)
  const Jet<W> ee = dot(e, e);
  const double len = std::sqrt(ee.v);
  const double na2 = a[0].v * a[0].v + a[1].v * a[1].v + a[2].v * a[2].v;
  const double nb2 = b[0].v * b[0].v + b[1].v * b[1].v + b[2].v * b[2].v;
  if (!(len > 0) || !(na2 > 1e-30 * ee.v * ee.v) || !(nb2 > 1e-30 * ee.v * ee.v)) return false;
  const Jet<W> le = chain(ee, len, 0.5 / len, -0.25 / (len * ee.v));
  const Jet<W> Y = dot(cross(a, b), e);  // = |e| |a| |b| sin(theta)
  const Jet<W> X = le * dot(a, b);       // = |e| |a| |b| cos(theta)
  const double r2 = X.v * X.v + Y.v * Y.v;
  if (!(r2 > 0)) return false;
  theta = std::atan2(Y.v, X.v);
  const double tY = X.v / r2, tX = -Y.v / r2;
  g = tY * Y.g + tX * X.g;
  if constexpr (W) {
    const double r4 = r2 * r2;
    const double tYY = -2 * X.v * Y.v / r4, tXX = 2 * X.v * Y.v / r4, tXY = (Y.v * Y.v - X.v * X.v) / r4;
    const H9 xy = X.g * Y.g.transpose();
    *h = tY * Y.h + tX * X.h + tYY * (Y.g * Y.g.transpose()) + tXX * (X.g * X.g.transpose()) +
         tXY * (xy + xy.transpose());
  }
  return true;
}

}  // namespace

double plate_bending_stiffness(double youngs_modulus, double thickness, double poisson) {
  return youngs_modulus * thickness * thickness * thickness / (12.0 * (1.0 - poisson * poisson));
}

double dihedral_angle(const Eigen::Matrix<double, 3, 4>& X, Vec12* grad, Mat12* hess) {
  const Vec3 e = X.col(1) - X.col(0), p = X.col(2) - X.col(0), q = X.col(3) - X.col(0);
  double theta = 0;
  G9 g;
  H9 h;
  bool ok;
  if (hess)
    ok = angle_jet<true>(e, p, q, theta, g, &h);
  else
    ok = angle_jet<false>(e, p, q, theta, g, nullptr);
  if (!ok) {
    if (grad) grad->setZero();
    if (hess) hess->setZero();
    return 0.0;
  }
  // Node coordinates: e = x1 - x0, p = x2 - x0, q = x3 - x0, i.e. x_k -> relative block k - 1, and x0
  // enters every block with a minus sign.
  if (grad) {
    grad->segment<3>(3) = g.segment<3>(0);
    grad->segment<3>(6) = g.segment<3>(3);
    grad->segment<3>(9) = g.segment<3>(6);
    grad->segment<3>(0) = -(g.segment<3>(0) + g.segment<3>(3) + g.segment<3>(6));
  }
  if (hess) {
    // Rows/columns 3..11 are h; row/column 0..2 are minus the sums of the relative blocks.
    hess->block<9, 9>(3, 3) = h;
    Eigen::Matrix<double, 9, 3> colsum = h.block<9, 3>(0, 0) + h.block<9, 3>(0, 3) + h.block<9, 3>(0, 6);
    hess->block<9, 3>(3, 0) = -colsum;
    hess->block<3, 9>(0, 3) = -colsum.transpose();
    hess->block<3, 3>(0, 0) = colsum.block<3, 3>(0, 0) + colsum.block<3, 3>(3, 0) + colsum.block<3, 3>(6, 0);
  }
  return theta;
}

double hinge_energy(const Eigen::Matrix<double, 3, 4>& X, double c, Vec12* grad, Mat12* hess) {
  Vec12 gt;
  Mat12 ht;
  const double theta = dihedral_angle(X, (grad || hess) ? &gt : nullptr, hess ? &ht : nullptr);
  if (grad) *grad = 2 * c * theta * gt;
  if (hess) *hess = 2 * c * (gt * gt.transpose() + theta * ht);
  return c * theta * theta;
}

}  // namespace inflatable::sheet
