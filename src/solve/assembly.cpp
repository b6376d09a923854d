#include "inflatable/solve/assembly.hpp"

#include <algorithm>
#include <cstdint>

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

}  // namespace inflatable::solve
