#include "inflatable/solve/sparse.hpp"

#include <algorithm>

#include "inflatable/core/error.hpp"

namespace inflatable::solve {

Index SparsityPattern::find(Index row, Index col) const {
  if (row > col) std::swap(row, col);
  auto first = row_idx.begin() + col_ptr[col];
  auto last = row_idx.begin() + col_ptr[col + 1];
  auto it = std::lower_bound(first, last, row);
  if (it == last || *it != row) return -1;
  return static_cast<Index>(it - row_idx.begin());
}

void symmetric_multiply(const SparsityPattern& p, const std::vector<double>& values, const VecX& x, VecX& y) {
  y.setZero(p.n);
  for (Index j = 0; j < p.n; ++j) {
    for (Index k = p.col_ptr[j]; k < p.col_ptr[j + 1]; ++k) {
      const Index i = p.row_idx[k];
      y[i] += values[k] * x[j];
      if (i != j) y[j] += values[k] * x[i];
    }
  }
}

namespace {
// Calls f(family, slot, na, nb) for every ordered slot pair (a, b) of every element whose nodes are both present
// and na <= nb (the pairs that own a block of the upper triangle); slot = e k^2 + a k + b within its family.
template <class F>
void for_each_upper_pair(const std::vector<BlockScatter::Family>& families, F&& f) {
  for (std::size_t fi = 0; fi < families.size(); ++fi) {
    const std::vector<int>& nodes = *families[fi].nodes;
    const int k = families[fi].k;
    const Index ne = static_cast<Index>(nodes.size()) / k;
    for (Index e = 0; e < ne; ++e) {
      const int* n = nodes.data() + e * k;
      for (int a = 0; a < k; ++a)
        for (int b = 0; b < k; ++b)
          if (n[a] >= 0 && n[b] >= 0 && n[a] <= n[b]) f(fi, (e * k + a) * k + b, n[a], n[b]);
    }
  }
}
}  // namespace

void BlockScatter::build(Index num_nodes, const std::vector<Family>& families, int dim) {
  if (dim < 1) throw_internal("BlockScatter: block dimension must be positive");
  dim_ = dim;
  const int D = dim;
  // Block adjacency: for each block column nb, the sorted set of block rows na <= nb, in one compressed
  // array (start[nb] .. start[nb + 1]) rather than a vector per node (fewer allocations; see
  // InflatableSheet::build_topology for the measured set-up time).
  std::vector<Index> start(static_cast<std::size_t>(num_nodes + 1), 0);
  for (Index v = 0; v < num_nodes; ++v) start[v + 1] = 1;  // diagonal always present
  for_each_upper_pair(families, [&](std::size_t, Index, int, int nb) {
    if (nb >= num_nodes) throw_internal("BlockScatter: node index out of range");
    ++start[nb + 1];
  });
  for (Index v = 0; v < num_nodes; ++v) start[v + 1] += start[v];
  std::vector<int> adj(static_cast<std::size_t>(start[num_nodes]));
  {
    std::vector<Index> fill(start.begin(), start.end() - 1);
    for (Index v = 0; v < num_nodes; ++v) adj[fill[v]++] = static_cast<int>(v);
    for_each_upper_pair(families, [&](std::size_t, Index, int na, int nb) { adj[fill[nb]++] = na; });
  }
  // Sort and deduplicate each column in place, then compact.
  {
    Index out = 0;
    for (Index v = 0; v < num_nodes; ++v) {
      const auto first = adj.begin() + start[v], last = adj.begin() + start[v + 1];
      std::sort(first, last);
      const auto end = std::unique(first, last);
      const Index begin_out = out;
      for (auto it = first; it != end; ++it) adj[out++] = *it;
      start[v] = begin_out;
    }
    start[num_nodes] = out;
    adj.resize(static_cast<std::size_t>(out));
  }
  auto rows_begin = [&](Index v) { return adj.begin() + start[v]; };
  auto rows_end = [&](Index v) { return adj.begin() + start[v + 1]; };
  // Scalar pattern.
  pattern_.n = D * num_nodes;
  pattern_.col_ptr.assign(static_cast<std::size_t>(pattern_.n + 1), 0);
  for (Index nb = 0; nb < num_nodes; ++nb) {
    const Index off = start[nb + 1] - start[nb] - 1;  // off-diagonal blocks (diagonal always present)
    for (int c = 0; c < D; ++c) pattern_.col_ptr[D * nb + c + 1] = D * off + c + 1;
  }
  for (Index j = 0; j < pattern_.n; ++j) pattern_.col_ptr[j + 1] += pattern_.col_ptr[j];
  pattern_.row_idx.resize(static_cast<std::size_t>(pattern_.col_ptr[pattern_.n]));
  for (Index nb = 0; nb < num_nodes; ++nb) {
    for (int c = 0; c < D; ++c) {
      Index k = pattern_.col_ptr[D * nb + c];
      for (auto it = rows_begin(nb); it != rows_end(nb); ++it) {
        const int na = *it;
        if (na == nb) continue;
        for (int r = 0; r < D; ++r) pattern_.row_idx[k++] = D * Index(na) + r;
      }
      for (int r = 0; r <= c; ++r) pattern_.row_idx[k++] = D * nb + r;
    }
  }
  // Element maps: offset of block row na inside block column nb.
  rel_.clear();
  for (const Family& fam : families)
    rel_.emplace_back(static_cast<std::size_t>(static_cast<Index>(fam.nodes->size()) / fam.k * fam.k * fam.k), -1);
  for_each_upper_pair(families, [&](std::size_t fi, Index slot, int na, int nb) {
    const Index pos = std::lower_bound(rows_begin(nb), rows_end(nb), na) - rows_begin(nb);
    rel_[fi][static_cast<std::size_t>(slot)] = D * pos;  // diagonal block is last: pos = #off-diagonal
  });
}

}  // namespace inflatable::solve
