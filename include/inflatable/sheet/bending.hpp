// Discrete-shells hinge bending energy (Grinspun et al. 2003) of one interior edge of a flat rest mesh.
//
// Hinge nodes (x0, x1, x2, x3): the edge is x0 -> x1, x2 is the opposite corner of the triangle
// (x0, x1, x2) and x3 the opposite corner of the triangle (x1, x0, x3) (both counter-clockwise at rest).
// With e = x1 - x0, nA = e x (x2 - x0), nB = (x3 - x0) x e the (unnormalized) normals, the bending angle
//   theta = atan2( (nA x nB) . e,  |e| nA . nB )      (0 for a flat hinge, +-pi fully folded)
// is evaluated in this atan2 form, smooth and well conditioned at theta = 0 and theta = pi.
// Energy of the hinge (rest flat, theta_0 = 0):
//   E = c theta^2,   c = k_b |e_rest|^2 / A_e,   A_e = sum of the two rest triangle areas.
// Constants: a smooth surface with mean curvature H = kappa_1 + kappa_2 has theta ~ H |e| A_e / (3 |e|^2)
// on average over edge directions (each triangle gives one third of its area to each of its edges), so
// sum_e theta^2 |e|^2 / A_e ~ 1/3 int H^2 dA. The plate energy D/2 int H^2 dA (developable bending, the
// Gaussian term integrates to a boundary term) is therefore matched by k_b = 3 D / 2, D = E h^3 / (12 (1 -
// nu^2)). On a mesh the constant is exact only on average over edge orientations; tests/derivatives/
// test_bending_derivatives.cpp measures the ratio for a strip rolled into a cylinder.
#pragma once
#include <Eigen/Core>

#include "inflatable/core/types.hpp"

namespace inflatable::sheet {

using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat12 = Eigen::Matrix<double, 12, 12>;

// Plate bending stiffness D = E h^3 / (12 (1 - nu^2)) (N mm) and the hinge constant k_b = 3 D / 2.
double plate_bending_stiffness(double youngs_modulus, double thickness, double poisson);
inline double hinge_stiffness(double plate_stiffness) { return 1.5 * plate_stiffness; }

// Bending angle of the hinge X = [x0 x1 x2 x3] (3x4) with optional gradient (12) and Hessian (12x12),
// variables ordered x0, x1, x2, x3 (3 each). A degenerate hinge (zero-area triangle) returns 0 with zero
// derivatives.
double dihedral_angle(const Eigen::Matrix<double, 3, 4>& X, Vec12* grad, Mat12* hess);

// E = c theta^2 with its derivatives (added nowhere: written to grad / hess when non-null).
double hinge_energy(const Eigen::Matrix<double, 3, 4>& X, double c, Vec12* grad, Mat12* hess);

}  // namespace inflatable::sheet
