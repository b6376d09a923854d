// Discrete-shell bending of one hinge (two sheet triangles sharing an edge) and the crease pair built
// from two hinges (below; the one InflatableSheet uses), a small, pressure-scaled regularization of the
// membrane model (paper sec. 3.3 has none): a membrane has no
// resistance to folding, so a free sheet has zero-energy hinge modes at the walls (a wall strip between
// two round tubes can tilt or fold at no cost, and a row of channels can accordion). A film of bending
// stiffness D resists those folds; at the walls the crease energies of the top and bottom sheets are
// balanced exactly when the wall leaves each tube symmetrically, which selects the flat configuration the
// metric model of the paper assumes.
//
// Hinge corners (columns of X, mm): x0, x1 the shared edge; x2 the opposite corner of triangle
// T1 = (x0, x1, x2), x3 the opposite corner of T2 = (x1, x0, x3) (both counter-clockwise at rest, so the
// normals n1 = (x1 - x0) x (x2 - x0) and n2 = (x3 - x0) x (x1 - x0) agree on a flat sheet).
//   theta  = atan2(((n1 x n2) . e) / |e|, n1 . n2),  e = x1 - x0   (signed dihedral angle, 0 when flat)
//   kappa = (D / 2) |e_rest|^2 / (A1_rest + A2_rest)
// (kappa theta^2 summed over a strip-meshed cylinder of radius R gives the continuum (D / 2) R^-2 per area).
// Gradient of theta (closed form, invariant under rigid motions):
//   g2 = -|e| n1 / |n1|^2,  g3 = -|e| n2 / |n2|^2,
//   g0 = -(1 - t1) g2 - (1 - t2) g3,  g1 = -t1 g2 - t2 g3,
//   t1 = (x2 - x0).e / |e|^2, t2 = (x3 - x0).e / |e|^2  (foot points of x2, x3 on the edge).
// The Hessian of theta is the exact derivative of these expressions.
// Ordering: (x0, x1, x2, x3), 3 components each. No heap allocation, no throw.
#pragma once
#include "inflatable/core/types.hpp"

namespace inflatable::sheet {

using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat12 = Eigen::Matrix<double, 12, 12>;
using Mat34 = Eigen::Matrix<double, 3, 4>;

// Signed dihedral angle (radians) of the hinge; optional gradient and Hessian.
double dihedral_angle(const Mat34& X, Vec12* grad, Mat12* hess);

// kappa from the rest hinge: (D / 2) |e|^2 / (A1 + A2) with rest edge length and triangle areas (mm, mm^2).
double hinge_stiffness(double bending_stiffness, double rest_edge_length, double rest_area_sum);

// Crease pair: one fused edge (x0, x1) seen by both sheets, with the opposite corners t2, t3 on the top
// sheet and b2, b3 on the bottom sheet (columns x0, x1, t2, t3, b2, b3; a fused corner appears in both
// places). energy = kappa (theta_top + theta_bottom)^2. It vanishes whenever the two sheets leave the
// edge mirror-symmetrically, whatever the tubes' curvature, so it removes the fold (hinge) mode at walls
// and fusing curves without stiffening the tubes; inside a wall (all corners fused) it is 4 kappa theta^2,
// plain bending that keeps the wall flat. Gradient 2 kappa s g, Hessian 2 kappa (g g^T + s H) with s the
// angle sum, g and H the sums of the two dihedral derivatives (indefinite in general; Newton's shift or
// the element projection handles it). gauss_newton: *hess is the positive semi-definite Gauss-Newton part
// 2 kappa g g^T instead (what the projected Hessian uses: at the walls the angle sum s is close to 0, so it
// is close to the exact Hessian there, and it costs no 18 x 18 eigen-decomposition).
using Vec18 = Eigen::Matrix<double, 18, 1>;
using Mat18 = Eigen::Matrix<double, 18, 18>;
using Mat36 = Eigen::Matrix<double, 3, 6>;
double crease_pair_element(const Mat36& X, double kappa, Vec18* grad, Mat18* hess, bool gauss_newton = false);

}  // namespace inflatable::sheet
