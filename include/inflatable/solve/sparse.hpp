// Symmetric sparsity patterns in upper-triangular compressed-column form (row <= col), the form CHOLMOD
// factorizes (stype = 1). Built once per problem; values live in plain arrays in pattern order.
#pragma once
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::solve {

struct SparsityPattern {
  Index n = 0;                  // matrix dimension
  std::vector<Index> col_ptr;   // n + 1 offsets
  std::vector<Index> row_idx;   // nnz row indices, strictly increasing within a column, row <= col

  Index nnz() const { return static_cast<Index>(row_idx.size()); }
  // Position of entry (row, col) (row <= col required) in the value array, or -1 when absent.
  Index find(Index row, Index col) const;
};

// y = A x for the symmetric matrix whose upper triangle is (pattern, values).
void symmetric_multiply(const SparsityPattern& p, const std::vector<double>& values, const VecX& x, VecX& y);

// Assembly map for matrices made of D x D node blocks (node v owns scalar variables D v ... D v + D - 1;
// D = 3 for sheets in 3D, D = 2 for flattening in the plane).
// build() takes the node lists of all elements (K nodes each, negative = node absent, e.g. a fixed
// vertex) and constructs, once, the upper-triangular pattern coupling every pair of nodes that share an
// element, plus a per-element map to the value positions, so scatter() never searches.
// Within block column nb the off-diagonal blocks come first in increasing block row, the diagonal block
// last; every off-diagonal block has 3 rows in each of the 3 scalar columns, so a block's offset inside a
// column is the same for the D columns.
class BlockScatter {
 public:
  BlockScatter() = default;
  // Several element families can share one pattern: pass all their node lists (each with its K).
  struct Family {
    const std::vector<int>* nodes;  // size = num_elements * k
    int k;
  };
  void build(Index num_nodes, const std::vector<Family>& families, int dim = 3);
  int dim() const { return dim_; }
  const SparsityPattern& pattern() const { return pattern_; }

  // Scatter element `element` of family `family`: its dense (D K x D K) Hessian into `values` (only the
  // upper-triangular entries are read). D must equal the dim() given to build().
  template <int K, int D = 3>
  void scatter(int family, Index element, const Eigen::Matrix<double, D * K, D * K>& H, const int* nodes,
               double* values) const;

 private:
  SparsityPattern pattern_;
  int dim_ = 3;
  // Per family, per element, per ordered slot pair (a, b): offset of the block's first row inside its
  // scalar column D max(na, nb) relative to that column's start (-1 when a node is absent).
  std::vector<std::vector<Index>> rel_;
};

template <int K, int D>
void BlockScatter::scatter(int family, Index element, const Eigen::Matrix<double, D * K, D * K>& H,
                           const int* nodes, double* values) const {
  const Index base = element * K * K;
  const std::vector<Index>& rel_f = rel_[family];
  for (int a = 0; a < K; ++a) {
    if (nodes[a] < 0) continue;
    for (int b = 0; b < K; ++b) {
      if (nodes[b] < 0) continue;
      const int na = nodes[a], nb = nodes[b];
      if (na > nb) continue;  // the (b, a) pair stores this block
      const Index rel = rel_f[base + a * K + b];
      if (na < nb) {
        for (int c = 0; c < D; ++c) {
          double* col = values + pattern_.col_ptr[D * nb + c] + rel;
          for (int r = 0; r < D; ++r) col[r] += H(D * a + r, D * b + c);
        }
      } else {
        // Diagonal block (a == b, or two slots of one element on the same node): upper part only; the
        // pair (a, b), a != b, adds both H_ab and H_ba once.
        if (a > b) continue;
        for (int c = 0; c < D; ++c) {
          double* col = values + pattern_.col_ptr[D * nb + c] + rel;
          for (int r = 0; r <= c; ++r) {
            double v = H(D * a + r, D * b + c);
            if (a != b) v += H(D * b + r, D * a + c);
            col[r] += v;
          }
        }
      }
    }
  }
}

}  // namespace inflatable::solve
