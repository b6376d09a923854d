#include "inflatable/mesh/mesh_topology.hpp"

#include <algorithm>
#include <numeric>
#include <tuple>

namespace inflatable::mesh {
namespace {

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int i) {
    while (parent[static_cast<std::size_t>(i)] != i) {
      parent[static_cast<std::size_t>(i)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
      i = parent[static_cast<std::size_t>(i)];
    }
    return i;
  }
  void unite(int a, int b) { parent[static_cast<std::size_t>(find(a))] = find(b); }
};

int max_index(const MatX3i& F) { return F.rows() == 0 ? -1 : F.maxCoeff(); }

}  // namespace

MeshEdges mesh_edges(const MatX3i& F) {
  // (min, max, face, corner) for every face side, sorted: equal edges become adjacent.
  std::vector<std::array<int, 4>> sides;
  sides.reserve(static_cast<std::size_t>(3 * F.rows()));
  for (Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      sides.push_back({std::min(a, b), std::max(a, b), static_cast<int>(f), k});
    }
  std::sort(sides.begin(), sides.end());
  MeshEdges E;
  E.face_edges.resize(static_cast<std::size_t>(F.rows()));
  for (std::size_t i = 0; i < sides.size(); ++i) {
    const auto& s = sides[i];
    if (i == 0 || s[0] != sides[i - 1][0] || s[1] != sides[i - 1][1]) {
      E.vertices.push_back({s[0], s[1]});
      E.faces.emplace_back();
    }
    std::vector<int>& fs = E.faces.back();
    if (fs.empty() || fs.back() != s[2]) fs.push_back(s[2]);  // a face with a repeated vertex counts once
    E.face_edges[static_cast<std::size_t>(s[2])][static_cast<std::size_t>(s[3])] = static_cast<int>(E.vertices.size() - 1);
  }
  return E;
}

std::vector<std::vector<int>> boundary_loops(const MatX3i& F, const MeshEdges& E) {
  // Boundary edges directed as in their face, and the boundary edges at each vertex.
  const std::size_t nv = static_cast<std::size_t>(max_index(F) + 1);
  std::vector<std::array<int, 2>> dir(E.vertices.size(), {-1, -1});
  std::vector<std::vector<int>> at(nv);
  for (std::size_t e = 0; e < E.vertices.size(); ++e) {
    if (E.faces[e].size() != 1) continue;
    const int f = E.faces[e][0];
    for (int k = 0; k < 3; ++k)
      if (E.face_edges[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] == static_cast<int>(e))
        dir[e] = {F(f, k), F(f, (k + 1) % 3)};
    for (const int v : E.vertices[e]) at[static_cast<std::size_t>(v)].push_back(static_cast<int>(e));
  }
  std::vector<char> used(E.vertices.size(), 0);
  std::vector<std::vector<int>> loops;
  for (std::size_t e0 = 0; e0 < E.vertices.size(); ++e0) {
    if (dir[e0][0] < 0 || used[e0]) continue;
    used[e0] = 1;
    std::vector<int> loop = {dir[e0][0]};
    int cur = dir[e0][1];
    while (cur != loop.front()) {
      loop.push_back(cur);
      int next = -1;  // an unused boundary edge leaving cur, preferring one directed away from cur
      for (const int e : at[static_cast<std::size_t>(cur)]) {
        if (used[static_cast<std::size_t>(e)]) continue;
        if (next < 0 || dir[static_cast<std::size_t>(e)][0] == cur) next = e;
        if (dir[static_cast<std::size_t>(e)][0] == cur) break;
      }
      if (next < 0) break;  // open chain (non-manifold input)
      used[static_cast<std::size_t>(next)] = 1;
      const auto& d = dir[static_cast<std::size_t>(next)];
      cur = d[0] == cur ? d[1] : d[0];
    }
    loops.push_back(std::move(loop));
  }
  return loops;
}

std::vector<std::vector<int>> boundary_loops(const MatX3i& F) { return boundary_loops(F, mesh_edges(F)); }

FaceComponents connected_components(const MatX3i& F) {
  UnionFind uf(static_cast<std::size_t>(max_index(F) + 1));
  for (Index f = 0; f < F.rows(); ++f) {
    uf.unite(F(f, 0), F(f, 1));
    uf.unite(F(f, 0), F(f, 2));
  }
  FaceComponents c;
  std::vector<int> label(uf.parent.size(), -1);
  c.face_label.resize(static_cast<std::size_t>(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    int& l = label[static_cast<std::size_t>(uf.find(F(f, 0)))];
    if (l < 0) l = c.count++;
    c.face_label[static_cast<std::size_t>(f)] = l;
  }
  return c;
}

Index count_referenced_vertices(const MatX3i& F) {
  std::vector<char> seen(static_cast<std::size_t>(max_index(F) + 1), 0);
  for (Index i = 0; i < F.size(); ++i) seen[static_cast<std::size_t>(F.data()[i])] = 1;
  return std::count(seen.begin(), seen.end(), 1);
}

int euler_characteristic(const MatX3i& F, const MeshEdges& edges) {
  return static_cast<int>(count_referenced_vertices(F) - edges.size() + F.rows());
}

int euler_characteristic(const MatX3i& F) { return euler_characteristic(F, mesh_edges(F)); }

int genus(int euler, int boundary_loops, int components) {
  const int twice = 2 * components - boundary_loops - euler;
  return twice >= 0 ? twice / 2 : -((1 - twice) / 2);  // floor(twice / 2)
}

std::vector<int> vertex_fan_counts(const MatX3i& F, Index num_vertices) {
  // Corners sorted by vertex; around each vertex, faces sharing the other end of an edge are united.
  std::vector<std::tuple<int, int, int>> corners;  // (vertex, face, corner)
  corners.reserve(static_cast<std::size_t>(3 * F.rows()));
  for (Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) corners.emplace_back(F(f, k), static_cast<int>(f), k);
  std::sort(corners.begin(), corners.end());
  std::vector<int> fans(static_cast<std::size_t>(num_vertices), 0);
  std::vector<std::pair<int, int>> ends;  // (other vertex, local face)
  for (std::size_t i = 0; i < corners.size();) {
    std::size_t j = i;
    const int v = std::get<0>(corners[i]);
    while (j < corners.size() && std::get<0>(corners[j]) == v) ++j;
    ends.clear();
    for (std::size_t c = i; c < j; ++c) {
      const int f = std::get<1>(corners[c]), k = std::get<2>(corners[c]);
      ends.emplace_back(F(f, (k + 1) % 3), static_cast<int>(c - i));
      ends.emplace_back(F(f, (k + 2) % 3), static_cast<int>(c - i));
    }
    std::sort(ends.begin(), ends.end());
    UnionFind uf(j - i);
    for (std::size_t e = 1; e < ends.size(); ++e)
      if (ends[e].first == ends[e - 1].first) uf.unite(ends[e].second, ends[e - 1].second);
    int groups = 0;
    for (std::size_t c = 0; c < j - i; ++c) groups += uf.find(static_cast<int>(c)) == static_cast<int>(c);
    if (v >= 0 && v < num_vertices) fans[static_cast<std::size_t>(v)] = groups;
    i = j;
  }
  return fans;
}

}  // namespace inflatable::mesh
