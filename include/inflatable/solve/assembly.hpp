// Helpers shared by every element assembler (sheet, flattening): element colouring for race-free
// parallel scatter, projection of a dense element Hessian to positive semi-definite, and a compensated
// sum for energies made of many small element terms.
#pragma once
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <vector>

#include "inflatable/core/parallel.hpp"
#include "inflatable/core/types.hpp"

namespace inflatable::solve {

// Greedy colouring of elements with k node slots each (nodes.size() = k * num_elements; negative slots
// are ignored, repeated nodes inside one element are allowed): elements of one colour share no node, so
// they scatter in parallel without races. Deterministic; no limit on the number of colours.
std::vector<std::vector<Index>> colour_elements(const std::vector<int>& nodes, int k, Index num_nodes);

// Spatial (Morton, Z-curve) order of 2D points: a permutation of 0..n-1, ties by index. The sheet numbers its
// nodes in this order, so that a range of nodes is a compact patch of the sheet (block_schedule); in the
// mesher's vertex order the threads' writes share cache lines all over the arrays.
std::vector<Index> spatial_order(const MatX2& points);

// Stable-sorts the elements of every colour (of colour_elements(nodes, k, ...)) by their smallest node.
void sort_colours(std::vector<std::vector<Index>>& colours, const std::vector<int>& nodes, int k);

// The schedule of an element loop that scatters into per-node memory (parallel_for_phases), for nodes numbered
// in a spatial order (spatial_order). The node range is cut into contiguous blocks of about equal element
// counts (an element belongs to the block of its smallest node); phase 1 has one task per block with the
// elements whose nodes all lie in that block, in the order of their smallest node, so each thread sweeps one
// compact patch of the matrix (at 400 000 DoF the sheet's Hessian assembly took 115-125 ms against 185-206 ms
// with colour-by-colour sweeps, which stream through the whole matrix once per colour); the remaining elements (those that straddle blocks, a few per cent) follow
// colour by colour (colour_elements), each colour in chunks of 32 consecutive elements. Tasks of one phase
// share no node. Blocks hold at least min_block_elements elements and there are at most max_blocks of them;
// small loops get up to 8 blocks of at least 128 elements. The schedule depends on the mesh only, not on the
// thread count. Any numbering is race-free; a non-spatial one only leaves more elements to the colours.
TaskPhases block_schedule(const std::vector<int>& nodes, int k, Index num_nodes, Index min_block_elements = 4096,
                          int max_blocks = 16);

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
