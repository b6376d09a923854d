#include "inflatable/geometry/svd2.hpp"

#include <cmath>

namespace inflatable::geometry {

namespace {
// Second-order forward-mode number over the 4 entries of vec(J): value, gradient, Hessian.
struct D2 {
  double v = 0;
  Vec4 g = Vec4::Zero();
  Mat4 h = Mat4::Zero();
};
D2 operator+(const D2& x, const D2& y) { return {x.v + y.v, x.g + y.g, x.h + y.h}; }
D2 operator-(const D2& x, const D2& y) { return {x.v - y.v, x.g - y.g, x.h - y.h}; }
D2 operator*(const D2& x, const D2& y) {
  return {x.v * y.v, x.v * y.g + y.v * x.g, x.v * y.h + y.v * x.h + x.g * y.g.transpose() + y.g * x.g.transpose()};
}
// f(x) with f' and f'' given.
D2 apply(const D2& x, double f, double df, double ddf) { return {f, df * x.g, df * x.h + ddf * x.g * x.g.transpose()}; }
D2 sqrt_d(const D2& x) {
  const double s = std::sqrt(x.v);
  return apply(x, s, 0.5 / s, -0.25 / (s * x.v));
}
D2 inverse(const D2& x) { return apply(x, 1.0 / x.v, -1.0 / (x.v * x.v), 2.0 / (x.v * x.v * x.v)); }
D2 linear(double a, double b, double c, double d) {  // a J00 + b J01 + c J10 + d J11
  D2 r;
  r.g << a, b, c, d;
  return r;
}
Scalar4 out(const D2& x, bool hessians) {
  Scalar4 s;
  s.v = x.v;
  s.g = x.g;
  if (hessians) s.h = 0.5 * (x.h + x.h.transpose());
  return s;
}
}  // namespace

Svd2 svd2(const Mat2& J) {
  const double E = 0.5 * (J(0, 0) + J(1, 1)), F = 0.5 * (J(0, 0) - J(1, 1));
  const double G = 0.5 * (J(1, 0) + J(0, 1)), H = 0.5 * (J(1, 0) - J(0, 1));
  const double Q = std::hypot(E, H), R = std::hypot(F, G);
  const double a1 = std::atan2(G, F), a2 = std::atan2(H, E);
  const double bu = 0.5 * (a1 + a2), bv = 0.5 * (a1 - a2);
  Svd2 s;
  s.s0 = Q + R;
  s.s1 = Q - R;
  s.u0 = Vec2(std::cos(bu), std::sin(bu));
  s.u1 = Vec2(-s.u0.y(), s.u0.x());
  s.v0 = Vec2(std::cos(bv), std::sin(bv));
  s.v1 = Vec2(-s.v0.y(), s.v0.x());
  return s;
}

Svd2Derivatives svd2_derivatives(const Mat2& J, bool hessians) {
  D2 E = linear(0.5, 0, 0, 0.5), F = linear(0.5, 0, 0, -0.5), G = linear(0, 0.5, 0.5, 0), H = linear(0, -0.5, 0.5, 0);
  E.v = 0.5 * (J(0, 0) + J(1, 1));
  F.v = 0.5 * (J(0, 0) - J(1, 1));
  G.v = 0.5 * (J(1, 0) + J(0, 1));
  H.v = 0.5 * (J(1, 0) - J(0, 1));
  const double Qv = std::hypot(E.v, H.v), Rv = std::hypot(F.v, G.v);
  Svd2Derivatives r;
  // Q = |p| and R = |q| with their derivatives; at exactly 0 the cone has no derivative: use 0.
  auto norm2 = [&](const D2& x, const D2& y, double n) {
    if (n <= 0) return D2{};
    return sqrt_d(x * x + y * y);
  };
  const D2 Q = norm2(E, H, Qv), R = norm2(F, G, Rv);
  r.s0 = out(Q + R, hessians);
  r.s1 = out(Q - R, hessians);
  r.degenerate = !(Rv > 1e-12 * (Qv + Rv)) || !(Qv > 0);
  if (r.degenerate) return r;
  const D2 inv_qr = inverse(Q * R);
  // p q = (E F - H G) + i (E G + H F);  q conj(p) = (F E + G H) + i (G E - F H).
  r.dir_u[0] = out((E * F - H * G) * inv_qr, hessians);
  r.dir_u[1] = out((E * G + H * F) * inv_qr, hessians);
  r.dir_v[0] = out((F * E + G * H) * inv_qr, hessians);
  r.dir_v[1] = out((G * E - F * H) * inv_qr, hessians);
  return r;
}

}  // namespace inflatable::geometry
