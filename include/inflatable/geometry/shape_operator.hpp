// Discrete shape operator of a triangle mesh: per-vertex principal curvatures by local quadric fitting
// (in the style of Panozzo, Puppo and Rocca 2010, "Efficient multi-scale curvature and crease
// estimation"), and its one-point average onto the triangles used by the bending regularizer of the
// flattening (paper sec. 5.2, eq. 5: (v^T S v)^2 per triangle).
//
// Input everywhere: V (N_v x 3, mm), F (N_f x 3, 0-based vertex indices), a triangle mesh that is
// consistently oriented and manifold, possibly with boundary. Unreferenced vertices are allowed.
//
// SIGN CONVENTION. n is the area-weighted vertex normal (sum over incident faces of
// (x1 - x0) x (x2 - x0), normalized), i.e. it follows the orientation of F (counter-clockwise faces seen
// from the normal side). The normal curvature in a tangent direction t is II(t, t) / I(t, t) with the
// second fundamental form II measured against that normal:
//   k > 0  where the surface bends TOWARD n (the normal side is concave, e.g. the inside of a bowl whose
//          normals point into it),
//   k < 0  where it bends away from n.
// So a sphere of radius R with OUTWARD normals has k1 = k2 = -1/R, with inward normals +1/R; a cylinder
// with outward normals has k1 = 0 (along the axis) and k2 = -1/R (around the circumference).
// The flattening only uses (v^T S v)^2, which does not depend on the sign.
//
// QUADRIC FIT (per vertex i, unweighted least squares):
//   * neighbourhood radius r = radius_factor * (mean length of the mesh's unique edges);
//   * the neighbourhood is the connected part of the Euclidean ball |x_j - x_i| <= r that contains i:
//     a breadth-first search by rings from i that only continues through vertices inside the ball
//     (it stops when a whole ring lies beyond r); the vertex i itself is not a fit point (it is the
//     origin of the fit, the quadric passes through it);
//   * if that gives fewer than min_points vertices, whole rings are added (ignoring r) until there are
//     at least min_points or the connected component is exhausted;
//   * local frame: z = n, x = the projection onto the tangent plane of the edge to the lowest-index
//     one-ring neighbour with a non-zero projection, y = z x x (the result does not depend on this
//     choice up to round-off: the fitted function space is invariant under rotations about z);
//   * fit z = a x^2 + b x y + c y^2 + d x + e y (5 unknowns, coordinates scaled by the neighbourhood
//     size for conditioning, column-pivoted Householder QR);
//   * the shape operator of this height field at the origin uses its full first and second fundamental
//     forms: with W = sqrt(1 + d^2 + e^2),
//       I  = [[1 + d^2, d e], [d e, 1 + e^2]],   II = [[2a, b], [b, 2c]] / W,
//     the principal curvatures are the eigenvalues of I^{-1} II (k1 >= k2) and the principal directions
//     are the eigenvectors mapped to 3D tangent vectors u0 r_x + u1 r_y of the quadric, r_x = (1, 0, d),
//     r_y = (0, 1, e) in the local frame. They are tangent to the fitted quadric, whose normal
//     n_q = (-d, -e, 1) / W is close to, but not exactly, n.
// ACCURACY. The fit is unweighted (every fit point counts the same), so the neighbourhood size sets a
// bias: on a sphere of radius R it overestimates |k| by about 0.19 (r / R)^2 (2.6 % for the default
// radius on a sphere meshed with edges of 0.074 R), decreasing quadratically with r.
// DEGENERATE NEIGHBOURHOODS. If the fit is rank-deficient (fewer than 5 points, or projected points on
// which the 5 monomials are dependent, e.g. all on one or two parallel lines; QR pivot ratio < 1e-8,
// in coordinates scaled to the neighbourhood size), one more ring is added and the fit repeated, at most
// max_extra_rings times. If it still fails, or the vertex is unreferenced, the vertex gets zero
// curvature (k1 = k2 = 0), d1 = the frame's x axis, d2 = n x d1, and fit_points = 0. A vertex whose
// area-weighted normal vanishes (unreferenced, or all incident faces of zero area) gets n = (0, 0, 1)
// and the zero fallback. No output is ever NaN for finite input.
//
// Deterministic: vertices are processed in parallel (OpenMP) but independently; the result does not
// depend on the thread count. Cost: about 20 ms for the 3389-vertex lilium target (~86 fit points per
// vertex) on 2 cores at -O2.
#pragma once
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::geometry {

struct CurvatureOptions {
  double radius_factor = 5.0;  // neighbourhood radius as a multiple of the mean edge length (> 0)
  int min_points = 8;          // minimum number of fit points (>= 5)
  int max_extra_rings = 4;     // ring expansions allowed to repair a rank-deficient fit (>= 0)
};

struct VertexCurvature {
  VecX k1;                      // N_v, larger principal curvature (1/mm), sign convention above
  VecX k2;                      // N_v, smaller principal curvature (1/mm), k2 <= k1
  MatX3 d1;                     // N_v x 3, unit principal direction of k1 (sign arbitrary)
  MatX3 d2;                     // N_v x 3, unit principal direction of k2; d2 = n_q x d1 (d1 . d2 = 0)
  MatX3 normal;                 // N_v x 3, unit area-weighted vertex normal (the fit frame's z axis)
  std::vector<int> fit_points;  // N_v, number of points of the final fit; 0 = zero-curvature fallback
};

// Shape operator at the origin of the height field z = a x^2 + b x y + c y^2 + d x + e y (the formulas
// above), in the local (x, y, z) coordinates: k1 >= k2 (sign convention above with n = +z side, i.e.
// measured against the upward normal n_q = (-d, -e, 1) / W), d1, d2 unit tangent vectors of the height
// field at 0 with d2 = n_q x d1, normal = n_q. No throw; NaN only for non-finite input.
struct HeightFieldCurvature {
  double k1 = 0.0;
  double k2 = 0.0;
  Vec3 d1 = Vec3::UnitX();
  Vec3 d2 = Vec3::UnitY();
  Vec3 normal = Vec3::UnitZ();
};
HeightFieldCurvature height_field_curvature(double a, double b, double c, double d, double e);

// Unit area-weighted vertex normals (N_v x 3); (0, 0, 1) for unreferenced vertices or vertices whose
// incident faces have zero total normal. Throws Error(Input) if F indexes outside V or V is not finite.
MatX3 vertex_normals(const MatX3& V, const MatX3i& F);

// Per-vertex principal curvatures and directions by quadric fitting (see above).
// Throws Error(Input) if F indexes outside V or V is not finite, Error(Config) for invalid options.
VertexCurvature principal_curvatures(const MatX3& V, const MatX3i& F, const CurvatureOptions& options = {});

// The triangle frame of face f: B (3 x 2) with orthonormal columns spanning the triangle plane,
//   B.col(0) = (x1 - x0) / |x1 - x0|,   B.col(1) = n x B.col(0),   n = (x1 - x0) x (x2 - x0) normalized,
// with (x0, x1, x2) = the corners F(f, 0), F(f, 1), F(f, 2). So (B.col(0), B.col(1), n) is right-handed
// and the corners have frame coordinates B^T (x_k - x0): (0, 0), (|x1 - x0|, 0), (., > 0). A 3D tangent
// vector t has frame coordinates B^T t; for a map with per-triangle 2 x 3 Jacobian J, J B is the 2 x 2
// Jacobian in this frame. Throws Error(Input) if f is out of range, an index is out of range, or the
// triangle is degenerate (|x1 - x0| = 0 or |(x1 - x0) x (x2 - x0)| <= 1e-12 |x1 - x0| |x2 - x0|).
Mat32 triangle_frame(const MatX3& V, const MatX3i& F, Index f);

// triangle_frame for every face (N_f entries). Same throws.
std::vector<Mat32> triangle_frames(const MatX3& V, const MatX3i& F);

// Per-triangle shape operator (N_f entries), symmetric 2 x 2 in the triangle frame B above (1/mm):
//   S_T = (1/3) sum over the 3 corners of D diag(k1, k2) D^T,
//   D = [ B^T d1 / |B^T d1|,  B^T d2 / |B^T d2| ]  (the corner's principal directions projected onto the
//   triangle plane, in frame coordinates, renormalized).
// The normal curvature of the target along a unit frame vector v is v^T S_T v. If one projected
// direction is shorter than 1e-12 (a principal direction normal to the triangle) it is replaced by the
// other one rotated by 90 degrees in the frame (keeping direction 2 at +90 degrees from direction 1);
// if both are, the corner contributes zero.
// Throws Error(Input) as triangle_frame, or if vertex_data does not have V.rows() entries.
std::vector<Mat2> per_face_shape_operator(const MatX3& V, const MatX3i& F, const VertexCurvature& vertex_data);

}  // namespace inflatable::geometry
