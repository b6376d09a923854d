#include "inflatable/solve/assembly.hpp"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <numeric>

#include "inflatable/core/error.hpp"

namespace inflatable::solve {

std::vector<std::vector<Index>> colour_elements(const std::vector<int>& nodes, int k, Index num_nodes) {
  if (k <= 0) throw_internal("colour_elements: k must be positive");
  const Index ne = static_cast<Index>(nodes.size()) / k;
  // Colours are handled in words of 64: used[w][v] has bit c set when node v already has an element of
  // colour 64 w + c.
  std::vector<std::vector<std::uint64_t>> used(1, std::vector<std::uint64_t>(static_cast<std::size_t>(num_nodes), 0));
  std::vector<int> colour(static_cast<std::size_t>(ne), 0);
  int ncol = 0;
  for (Index e = 0; e < ne; ++e) {
    const int* nd = &nodes[static_cast<std::size_t>(k * e)];
    int c = -1;
    for (std::size_t w = 0; c < 0; ++w) {
      if (w == used.size()) used.emplace_back(static_cast<std::size_t>(num_nodes), 0);
      std::uint64_t mask = 0;
      for (int a = 0; a < k; ++a)
        if (nd[a] >= 0) mask |= used[w][nd[a]];
      if (~mask != 0) {
        int b = 0;
        while (mask >> b & 1u) ++b;
        c = static_cast<int>(64 * w) + b;
      }
    }
    colour[e] = c;
    const std::size_t w = static_cast<std::size_t>(c / 64);
    for (int a = 0; a < k; ++a)
      if (nd[a] >= 0) used[w][nd[a]] |= std::uint64_t(1) << (c % 64);
    ncol = std::max(ncol, c + 1);
  }
  std::vector<std::vector<Index>> colours(static_cast<std::size_t>(ncol));
  for (Index e = 0; e < ne; ++e) colours[colour[e]].push_back(e);
  return colours;
}

std::vector<Index> spatial_order(const MatX2& points) {
  const Index n = points.rows();
  std::vector<Index> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), Index(0));
  if (n == 0) return order;
  const Eigen::RowVector2d lo = points.colwise().minCoeff(), hi = points.colwise().maxCoeff();
  const double ext = std::max((hi - lo).maxCoeff(), 1e-300);
  auto spread = [](std::uint64_t v) {  // bits of a 21-bit integer to every other bit
    v &= 0x1fffff;
    v = (v | v << 16) & 0x0000ffff0000ffffULL;
    v = (v | v << 8) & 0x00ff00ff00ff00ffULL;
    v = (v | v << 4) & 0x0f0f0f0f0f0f0f0fULL;
    v = (v | v << 2) & 0x3333333333333333ULL;
    v = (v | v << 1) & 0x5555555555555555ULL;
    return v;
  };
  std::vector<std::uint64_t> code(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) {
    const double qx = std::clamp((points(i, 0) - lo[0]) / ext, 0.0, 1.0) * 2097151.0;
    const double qy = std::clamp((points(i, 1) - lo[1]) / ext, 0.0, 1.0) * 2097151.0;
    code[static_cast<std::size_t>(i)] =
        spread(static_cast<std::uint64_t>(qx)) | spread(static_cast<std::uint64_t>(qy)) << 1;
  }
  std::sort(order.begin(), order.end(), [&](Index a, Index b) {
    const auto ca = code[static_cast<std::size_t>(a)], cb = code[static_cast<std::size_t>(b)];
    return ca != cb ? ca < cb : a < b;
  });
  return order;
}

void sort_colours(std::vector<std::vector<Index>>& colours, const std::vector<int>& nodes, int k) {
  auto first_node = [&](Index e) {
    int lo = std::numeric_limits<int>::max();
    for (int a = 0; a < k; ++a) {
      const int v = nodes[static_cast<std::size_t>(k * e + a)];
      if (v >= 0) lo = std::min(lo, v);
    }
    return lo;
  };
  for (auto& col : colours)
    std::stable_sort(col.begin(), col.end(), [&](Index a, Index b) { return first_node(a) < first_node(b); });
}

TaskPhases block_schedule(const std::vector<int>& nodes, int k, Index num_nodes, Index min_block_elements,
                          int max_blocks) {
  if (k <= 0) throw_internal("block_schedule: k must be positive");
  const Index ne = static_cast<Index>(nodes.size()) / k;
  TaskPhases phases;
  if (ne == 0) return phases;
  auto lo_hi = [&](Index e) {
    int lo = std::numeric_limits<int>::max(), hi = -1;
    for (int a = 0; a < k; ++a) {
      const int v = nodes[static_cast<std::size_t>(k * e + a)];
      if (v >= 0) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
    return std::pair<int, int>(lo, hi);
  };
  // Blocks: cut the node range where the running count of elements (by smallest node) crosses i ne / nb.
  // Small loops still get up to 8 blocks (of at least 128 elements) so that they run in parallel.
  const Index nb = std::max<Index>(
      1, std::min<Index>(max_blocks, std::max<Index>(ne / std::max<Index>(1, min_block_elements), std::min<Index>(8, ne / 128))));
  std::vector<Index> per_node(static_cast<std::size_t>(num_nodes) + 1, 0);
  for (Index e = 0; e < ne; ++e) {
    const int lo = lo_hi(e).first;
    if (lo != std::numeric_limits<int>::max()) ++per_node[static_cast<std::size_t>(lo)];
  }
  std::vector<int> block_of(static_cast<std::size_t>(num_nodes), 0);
  {
    Index run = 0;
    int b = 0;
    for (Index v = 0; v < num_nodes; ++v) {
      while (b + 1 < nb && run >= (b + 1) * ne / nb) ++b;
      block_of[static_cast<std::size_t>(v)] = b;
      run += per_node[static_cast<std::size_t>(v)];
    }
  }
  std::vector<std::vector<Index>> blocks(static_cast<std::size_t>(nb));
  std::vector<int> rest_nodes;
  std::vector<Index> rest;
  for (Index e = 0; e < ne; ++e) {
    const auto [lo, hi] = lo_hi(e);
    if (hi < 0) continue;  // no node: nothing to scatter
    const int b = block_of[static_cast<std::size_t>(lo)];
    if (block_of[static_cast<std::size_t>(hi)] == b) {  // blocks are node ranges: lo and hi decide
      blocks[static_cast<std::size_t>(b)].push_back(e);
    } else {
      rest.push_back(e);
      rest_nodes.insert(rest_nodes.end(), nodes.begin() + k * e, nodes.begin() + k * (e + 1));
    }
  }
  sort_colours(blocks, nodes, k);
  phases.push_back(std::move(blocks));
  std::vector<std::vector<Index>> colours = colour_elements(rest_nodes, k, num_nodes);
  for (auto& col : colours)
    for (Index& i : col) i = rest[static_cast<std::size_t>(i)];
  sort_colours(colours, nodes, k);
  constexpr std::size_t kChunk = 32;
  for (const auto& col : colours) {
    std::vector<std::vector<Index>> tasks;
    for (std::size_t i = 0; i < col.size(); i += kChunk)
      tasks.emplace_back(col.begin() + static_cast<std::ptrdiff_t>(i),
                         col.begin() + static_cast<std::ptrdiff_t>(std::min(col.size(), i + kChunk)));
    phases.push_back(std::move(tasks));
  }
  return phases;
}

}  // namespace inflatable::solve
