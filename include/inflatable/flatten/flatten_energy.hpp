// The flattening energy of the paper (sec. 5, eq. 4 and 5; ALGORITHMS.md 2.3) on a fixed target mesh,
// as a function of the planar coordinates uv of its vertices:
//
//   E = 1/(2|M|) sum_T A_T [ (s1 - 1)^2 + dist(s0, [sigma_min, sigma_max])^2 ]           (singular-value fit)
//     + w_sigma/2 sum_(i,j) l_ij (s0_i - s0_j)^2                                          (stretch regularizer)
//     + w_phi/2   sum_(i,j) l_ij |u0_i x u0_j|^2 = w_phi/4 sum l_ij (1 - d_i . d_j)      (direction regularizer)
//     + w_kappa/4 sum_T A_T (v1_T^T S_T v1_T)^2                                            (bending regularizer)
//
// s0 >= s1 are the singular values of the triangle's Jacobian J (2x2: triangle frame -> plane), s1 signed
// (negative for an inverted triangle), u0 the stretched direction in the plane (d its doubled-angle unit
// vector), v1 the channel direction on the target in the triangle frame, S_T the target's shape operator in
// that frame, (i, j, l_ij) the stencil pairs (primal faces i, j; l_ij the cotangent weight of the dual
// mesh's intrinsic Delaunay triangulation, or another stencil). Every term is invariant under scaling of
// the target (the fit is area-normalized, the others are Dirichlet-type or dimensionless), so the energy
// can be evaluated in any length unit.
//
// Triangle frame (geometry::triangle_frame, the shape operator's): B = [e1 e2], e1 = (x1 - x0)/|x1 - x0|,
// e2 = n x e1, n the unit normal of (x1 - x0) x (x2 - x0).
// Variables: x = [u_0 v_0 u_1 v_1 ...] (2 per vertex). Hessians are assembled into one upper-triangular
// pattern over all variables (2x2 vertex blocks). With projection the assembled matrix is PSD: each face's
// Hessian is projected to PSD in the space of its Jacobian (4x4) before the linear map to uv, and each
// stencil pair uses its Gauss-Newton Hessian (the regularizers are sums of squared differences; the
// residual-curvature terms are dropped), which is PSD by construction and needs no eigensolve.
#pragma once
#include <vector>

#include "inflatable/core/parallel.hpp"
#include "inflatable/core/types.hpp"
#include "inflatable/geometry/dual_laplacian.hpp"
#include "inflatable/geometry/svd2.hpp"
#include "inflatable/solve/newton.hpp"
#include "inflatable/solve/sparse.hpp"

namespace inflatable::flatten {

using geometry::StencilPair;  // (i, j) primal faces, w = l_ij >= 0

struct FlattenWeights {
  double stretch = 0;    // w_sigma
  double direction = 0;  // w_phi
  double bending = 0;    // w_kappa
};

struct FlattenTerms {
  double fit = 0, stretch = 0, direction = 0, bending = 0;  // weighted contributions
  double total() const { return fit + stretch + direction + bending; }
};

// Gradients of the barycentric coordinates of face f in its triangle frame (rows = corners, 3x2), so the
// Jacobian of a map with corner values uv_k is J = sum_k uv_k G.row(k); `area` (if given) receives the
// face area. Throws Error(Internal) for a degenerate face (validate the target first).
Mat32 barycentric_gradients(const MatX3& V, const MatX3i& F, Index f, double* area = nullptr);

class FlattenEnergy {
 public:
  // shape_operators: one symmetric 2x2 per face in the triangle frame (empty = flat target, no bending).
  // Throws Error(Internal) on inconsistent sizes or a degenerate triangle (validate the target first).
  FlattenEnergy(const MatX3& V, const MatX3i& F, std::vector<StencilPair> stencil, std::vector<Mat2> shape_operators,
                double sigma_min, double sigma_max);

  void set_weights(const FlattenWeights& w) { weights_ = w; }
  const FlattenWeights& weights() const { return weights_; }

  Index num_vars() const { return 2 * num_vertices_; }
  Index num_vertices() const { return num_vertices_; }
  Index num_faces() const { return static_cast<Index>(F_.rows()); }
  double total_area() const { return total_area_; }

  void set_vars(const VecX& x);
  FlattenTerms terms();
  double energy() { return terms().total(); }
  void gradient(VecX& g);
  const solve::SparsityPattern& hessian_pattern() const { return scatter_.pattern(); }
  void hessian(std::vector<double>& values, bool project);

  // Jacobian of face f at the current iterate.
  Mat2 jacobian(Index f) const;

 private:
  void ensure_cache();
  Eigen::Matrix<double, 4, 6> jac_map(Index f) const;  // d vec(J) / d (uv of the face's corners)

  MatX3i F_;
  Index num_vertices_ = 0;
  std::vector<Mat32> grad_;   // G: rows = gradients of the barycentric coordinates in the frame
  std::vector<double> area_;
  double total_area_ = 0;
  std::vector<StencilPair> stencil_;
  std::vector<Mat2> shape_;
  double sigma_min_, sigma_max_;
  FlattenWeights weights_;
  VecX x_;
  bool cache_valid_ = false;
  std::vector<geometry::Svd2Derivatives> svd_;
  std::vector<int> face_nodes_, pair_nodes_;
  TaskPhases face_schedule_, pair_schedule_;  // race-free parallel order of the element loops
  solve::BlockScatter scatter_;
};

// solve::Problem over an energy with the rigid-motion pins of ALGORITHMS.md 2.3 (or any fixed variables).
class FlattenProblem : public solve::Problem {
 public:
  FlattenProblem(FlattenEnergy& energy, std::vector<Index> fixed) : e_(energy), fixed_(std::move(fixed)) {}
  Index num_vars() const override { return e_.num_vars(); }
  void set_vars(const VecX& x) override { e_.set_vars(x); }
  double energy() override { return e_.energy(); }
  void gradient(VecX& g) override { e_.gradient(g); }
  const solve::SparsityPattern& hessian_pattern() override { return e_.hessian_pattern(); }
  void hessian(std::vector<double>& values) override { e_.hessian(values, project_); }
  std::vector<Index> fixed_vars() const override { return fixed_; }
  void set_hessian_projection(bool project) override { project_ = project; }

 private:
  FlattenEnergy& e_;
  std::vector<Index> fixed_;
  bool project_ = true;
};

}  // namespace inflatable::flatten
