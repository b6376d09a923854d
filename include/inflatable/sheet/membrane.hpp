// Incompressible neo-Hookean membrane with tension-field relaxation, for one sheet triangle
// (ALGORITHMS.md 1.2-1.3; paper sec. 3.3, after Skouras et al. 2014).
//
// Units: rest positions and deformed positions in mm, stiffness k = E h / 6 in N/mm (MPa * mm), so the
// density psi is an energy per rest area (N/mm = mJ/mm^2) and the element energy area * psi is in N mm.
//
// Kinematics. A rest triangle lives in its own 2D plane with corners p0, p1, p2 (counter-clockwise).
// D (2x3) holds in column a the rest-plane gradient of barycentric coordinate a, so that for deformed
// corners X = [x0 x1 x2] (3x3, one corner per column) the deformation gradient is F = X D^T (3x2) and the
// right Cauchy-Green tensor is C = F^T F (2x2, SPD for a non-degenerate deformed triangle).
//
// Density. With lambda_1 >= lambda_2 the eigenvalues of C (squared principal stretches) and q_1, q_2 the unit
// eigenvectors:
//   state Slack    (lambda_1 < 1 and lambda_2 < 1):   psi = 0
//   state Uniaxial (lambda_2 < lambda_1^{-1/2}):      psi = k (lambda_1 + 2 lambda_1^{-1/2} - 3)
//   state Biaxial  (otherwise):                       psi = k (tr C + 1/det C - 3)
// psi is C^1 across the state transitions; its Hessian jumps. The relaxation terms
//   Slack:    + eps k (tr(dC) I + dC)
//   Uniaxial: + eps k (q_2^T dC q_2) q_2 q_2^T
// are added to the second derivative d(dpsi/dC)[dC] ONLY (energy and gradient are untouched), with
// eps = MembraneParams::relax_eps. With tension_field = false the Biaxial formula is used everywhere (full
// incompressible neo-Hookean; compression is resisted, and no eps term is added).
//
// Orientation. psi depends only on the eigenvalues of C, so the membrane energy is independent of the
// orientation of the rest frame: the bottom sheet (the rest triangle with its orientation flipped,
// F' = F diag(1,-1), C' = diag(1,-1) C diag(1,-1)) has exactly the same energy, gradient and Hessian as a
// function of the deformed corners. The bottom sheet therefore uses the same RestTriangle as the top sheet.
//
// Design sensitivities. The element is split into (i) rest bookkeeping (area, D; recomputable from the rest
// corners with make_rest_triangle whenever they move), (ii) the density as a function of C alone
// (membrane_density), and (iii) the chain rule through F. A later d2E/dx dP only needs the derivatives of
// area and D with respect to the rest corners combined with the F-level quantities exposed here.
#pragma once
#include "inflatable/core/types.hpp"

namespace inflatable::sheet {

// Rest data of one sheet triangle. area > 0 (mm^2); D (2x3, 1/mm): column a = grad of barycentric a.
struct RestTriangle {
  double area = 0.0;
  Mat23 D = Mat23::Zero();
};

// Rest data from the rest corners (mm, counter-clockwise). Throws Error(Internal) if the signed area is not
// positive (clockwise or degenerate triangle) or not finite.
RestTriangle make_rest_triangle(const Vec2& p0, const Vec2& p1, const Vec2& p2);

struct MembraneParams {
  double stiffness = 3.75;  // k = E h / 6, N/mm (E = 300 MPa, h = 0.075 mm)
  double relax_eps = 1e-6;  // Hessian-only relaxation stiffness factor (dimensionless)
  bool tension_field = true;
  // With tension_field: eps_c x the unrelaxed Biaxial density is added to the relaxed one (energy,
  // gradient and Hessian), a small real compression stiffness that makes slack and wrinkled directions
  // determinate and keeps triangles from collapsing (psi -> inf as det C -> 0). 0 = pure tension field.
  double compression_eps = 0.0;
};

enum class TensionState : int { Slack = 0, Uniaxial = 1, Biaxial = 2 };

// Closed-form eigen-decomposition of a symmetric 2x2 matrix: lambda(0) >= lambda(1), q1, q2 orthonormal
// eigenvectors (q1 for lambda(0)). For a (numerically) isotropic matrix q1 = e_x, q2 = e_y.
struct SymEig2 {
  Vec2 lambda;
  Vec2 q1;
  Vec2 q2;
  double gap;  // lambda(0) - lambda(1) >= 0, computed without cancellation
};
SymEig2 sym_eig2(const Mat2& C);

// Orthonormal coordinates of a symmetric 2x2 matrix: v(A) = [A00, A11, sqrt(2) A01], so that
// v(A) . v(B) = A : B. Second derivatives in C are stored as 3x3 matrices in these coordinates.
Vec3 sym_to_vec(const Mat2& A);
Mat2 vec_to_sym(const Vec3& v);

// Density evaluated at one C. d2psi_dC2 is the matrix L with v(d(dpsi/dC)[dC]) = L v(dC), including the eps
// terms; it is only filled when requested (otherwise zero).
struct MembraneDensity {
  double psi = 0.0;
  Mat2 dpsi_dC = Mat2::Zero();
  Mat3 d2psi_dC2 = Mat3::Zero();
  TensionState state = TensionState::Slack;
};

// psi(C) and its derivatives. C must be symmetric. In the Biaxial formula det C <= 0 (collapsed or inverted
// triangle) gives psi = +inf and NaN derivatives; no throw (hot path). With tension_field = true a collapsed
// triangle under tension is Uniaxial and stays finite.
MembraneDensity membrane_density(const Mat2& C, const MembraneParams& p, bool with_hessian);

// d(dpsi/dC)[dC] for a symmetric perturbation dC (uses d.d2psi_dC2, so d must be computed with the Hessian).
Mat2 apply_density_hessian(const MembraneDensity& d, const Mat2& dC);

// Tension-field state of C (eigenvalue test of the table above), independent of MembraneParams.
TensionState classify_tension_state(const Mat2& C);

// F = X D^T (3x2).
Mat32 deformation_gradient(const Mat3& X, const RestTriangle& r);

// Element energy area * psi(C(X)) in N mm. X: deformed corners as columns (mm).
// grad (optional): dE/dx, ordered (x0,y0,z0, x1,y1,z1, x2,y2,z2).
// hess (optional): 9x9 symmetric, same ordering; exact second derivative within the current state plus the
//   eps terms.
// project: hess is made positive semi-definite in the density's own coordinates: the 3x3 second derivative
//   in C and the 2x2 stress of the geometric term A (D^T S D) (x) I_3 are each replaced by their PSD parts
//   (closed-form 3x3 and 2x2 eigen-decompositions), so H = A [W^T L+ W + (D^T S+ D) (x) I_3] is PSD by
//   construction. It equals the exact Hessian whenever L and S are PSD (e.g. every taut state near rest)
//   and costs a fraction of a 9x9 eigen-decomposition (the 400k-DoF benchmark's fine-level Hessian assembly went
//   from 18 s to 6-8 s). Not the Frobenius-nearest PSD matrix; Newton only needs a PSD model.
// state (optional): the branch of the density that was used (always Biaxial when tension_field = false; use
//   tension_state() for the physical classification).
// No heap allocation.
double membrane_element(const Mat3& X, const RestTriangle& r, const MembraneParams& p, Vec9* grad,
                        Mat9* hess, TensionState* state = nullptr, bool project = false);

// Principal stretches sigma_0 >= sigma_1 >= 0 (singular values of F).
Vec2 principal_stretches(const Mat3& X, const RestTriangle& r);

// Tension-field state of the deformed triangle (for output fields).
TensionState tension_state(const Mat3& X, const RestTriangle& r);

}  // namespace inflatable::sheet
