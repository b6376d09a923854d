// Combinatorial topology of a triangle mesh: unique edges with their faces, boundary loops, connected
// components, Euler characteristic, genus, and the fans of faces around each vertex (manifoldness).
//
// Every function takes F (m x 3, 0-based) and requires non-negative indices (validate_target_surface
// checks them first); the vertex count is max index + 1 unless given. Unreferenced vertices are ignored:
// they are not counted in the Euler characteristic and do not form components.
#pragma once
#include <array>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::mesh {

struct MeshEdges {
  std::vector<std::array<int, 2>> vertices;    // E: endpoints, [0] < [1] (== only for a face repeating a vertex), sorted
  std::vector<std::vector<int>> faces;         // E: incident faces, ascending (1 boundary, 2 interior, >2 non-manifold)
  std::vector<std::array<int, 3>> face_edges;  // F: face_edges[f][k] = edge from corner k to corner (k+1)%3

  Index size() const { return static_cast<Index>(vertices.size()); }
  bool is_boundary(Index e) const { return faces[static_cast<std::size_t>(e)].size() == 1; }
};

MeshEdges mesh_edges(const MatX3i& F);

// Boundary loops as ordered vertex lists (first vertex not repeated). Each loop follows the direction of
// its edges in their faces, so with counter-clockwise faces the surface lies to the left of the loop.
// Loops are listed in the order of their first (smallest) boundary edge. For non-manifold input a walk
// may stop early (open chain); validate first.
std::vector<std::vector<int>> boundary_loops(const MatX3i& F, const MeshEdges& edges);
std::vector<std::vector<int>> boundary_loops(const MatX3i& F);

// Components of faces connected through shared vertices, labelled 0..count-1 in order of first face.
struct FaceComponents {
  int count = 0;
  std::vector<int> face_label;  // F
};
FaceComponents connected_components(const MatX3i& F);

// Vertices that appear in at least one face.
Index count_referenced_vertices(const MatX3i& F);

// chi = V - E + F, with V the referenced vertices.
int euler_characteristic(const MatX3i& F, const MeshEdges& edges);
int euler_characteristic(const MatX3i& F);

// Total genus of an orientable manifold surface from chi = 2c - 2g - b (c components, b boundary loops).
// Meaningless (and rounded down) for non-manifold or non-orientable input.
int genus(int euler, int boundary_loops, int components = 1);

// For each of num_vertices vertices: how many fans its faces form, a fan being a set of faces around the
// vertex connected through edges at that vertex. 0 = unreferenced, 1 = manifold (disk or half-disk),
// >1 = non-manifold ("bow-tie": fans joined only at the vertex).
std::vector<int> vertex_fan_counts(const MatX3i& F, Index num_vertices);

}  // namespace inflatable::mesh
