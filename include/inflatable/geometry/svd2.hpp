// Closed-form SVD of a real 2x2 matrix and the exact first and second derivatives of the quantities the
// flattening energy uses.
//
// Write J = [a b; c d] as the complex-linear map z -> p z + q conj(z) with p = E + iH, q = F + iG,
// E = (a+d)/2, F = (a-d)/2, G = (c+b)/2, H = (c-b)/2. With Q = |p|, R = |q|, p = Q e^{i a2}, q = R e^{i a1}:
//   J = U diag(s0, s1) V^T,  U = Rot((a1+a2)/2),  V = Rot((a1-a2)/2),  s0 = Q + R >= |s1|,  s1 = Q - R.
// s1 is SIGNED: negative exactly when det J = Q^2 - R^2 < 0 (an inverted triangle), so U and V are always
// rotations. The doubled angles of the singular vectors are smooth away from R = 0:
//   e^{2i angle(u0)} = p q / (Q R)        ("dir_u": the channel-direction field, invariant under u0 -> -u0)
//   e^{2i angle(v0)} = q conj(p) / (Q R)  ("dir_v": the stretched direction in the triangle's frame)
// At R = 0 (J a scaled rotation: the two singular values coincide) the singular vectors are undefined;
// there the direction quantities and their derivatives are returned as zero (the convention of the
// reference implementation, which zeroes the inverse gap), and s0 is not differentiable (a cone in R).
//
// Derivatives are taken with respect to vec(J) = (J00, J01, J10, J11) = (a, b, c, d).
#pragma once
#include <Eigen/Core>

#include "inflatable/core/types.hpp"

namespace inflatable::geometry {

using Vec4 = Eigen::Vector4d;
using Mat4 = Eigen::Matrix4d;

struct Svd2 {
  double s0 = 0, s1 = 0;  // s0 >= |s1|, s1 signed
  Vec2 u0, u1, v0, v1;    // J v_i = s_i u_i; [u0 u1] and [v0 v1] are rotations
};
Svd2 svd2(const Mat2& J);

// A scalar with its gradient and Hessian with respect to vec(J).
struct Scalar4 {
  double v = 0;
  Vec4 g = Vec4::Zero();
  Mat4 h = Mat4::Zero();
};

struct Svd2Derivatives {
  Scalar4 s0, s1;
  Scalar4 dir_u[2];  // (cos, sin) of 2 angle(u0)
  Scalar4 dir_v[2];  // (cos, sin) of 2 angle(v0)
  bool degenerate = false;  // R below the threshold: directions (and their derivatives) set to zero
};
// `hessians` false skips the second derivatives (h left zero). degenerate when R <= 1e-12 (Q + R).
Svd2Derivatives svd2_derivatives(const Mat2& J, bool hessians = true);

}  // namespace inflatable::geometry
