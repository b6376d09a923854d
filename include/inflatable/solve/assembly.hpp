// Helpers shared by every element assembler (sheet, flattening): element colouring for race-free
// parallel scatter, projection of a dense element Hessian to positive semi-definite, and a compensated
// sum for energies made of many small element terms.
#pragma once
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::solve {

// Greedy colouring of elements with k node slots each (nodes.size() = k * num_elements; negative slots
// are ignored, repeated nodes inside one element are allowed): elements of one colour share no node, so
// they scatter in parallel without races. Deterministic; no limit on the number of colours.
std::vector<std::vector<Index>> colour_elements(const std::vector<int>& nodes, int k, Index num_nodes);

// Spatial (Morton, Z-curve) order of 2D points: a permutation of 0..n-1, ties by index. Numbering the nodes
// of a mesh in this order and sorting each colour by a spatial key (sort_colours) makes the static halves of a
// colour loop touch disjoint memory; in the mesher's vertex order the two threads' writes share cache lines
// all over the arrays, and the gradient and Hessian loops did not run any faster on two threads than on one.
std::vector<Index> spatial_order(const MatX2& points);

// Stable-sorts the elements of every colour (of colour_elements(nodes, k, ...)) by their smallest node.
void sort_colours(std::vector<std::vector<Index>>& colours, const std::vector<int>& nodes, int k);

// H <- V max(Lambda, 0) V^T (the nearest PSD matrix in the Frobenius norm); unchanged if already PSD.
template <int N>
void project_psd(Eigen::Matrix<double, N, N>& H) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> es(H);
  const auto& lam = es.eigenvalues();
  if (lam[0] >= 0) return;
  H = es.eigenvectors() * lam.cwiseMax(0.0).asDiagonal() * es.eigenvectors().transpose();
}

// Neumaier-compensated sum. Aligned to a cache line: per-thread partial sums (a vector of these) would
// otherwise share one line and make the threads' updates serialize.
struct alignas(64) CompensatedSum {
  double sum = 0, c = 0;
  void add(double v) {
    const double t = sum + v;
    if (std::abs(sum) >= std::abs(v))
      c += (sum - t) + v;
    else
      c += (v - t) + sum;
    sum = t;
  }
  double value() const { return sum + c; }
};

}  // namespace inflatable::solve
