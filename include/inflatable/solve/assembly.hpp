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

// H <- V max(Lambda, 0) V^T (the nearest PSD matrix in the Frobenius norm); unchanged if already PSD.
template <int N>
void project_psd(Eigen::Matrix<double, N, N>& H) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> es(H);
  const auto& lam = es.eigenvalues();
  if (lam[0] >= 0) return;
  H = es.eigenvectors() * lam.cwiseMax(0.0).asDiagonal() * es.eigenvectors().transpose();
}

// Neumaier-compensated sum.
struct CompensatedSum {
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
