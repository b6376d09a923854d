// Zero-set extraction of a scalar field on a planar triangle mesh (adaptive marching triangles).
//
// Refined faces are split into the regular N x N sub-triangle grid; every sub-triangle with a sign change
// contributes one straight segment whose ends are the linear zeros on its sub-edges. A sample is negative iff
// value < 0 (0 counts as positive), so crossings are never degenerate. Samples on mesh vertices and edges are
// evaluated once and shared by the incident faces, so neighbouring faces agree exactly; segments are chained
// through their shared crossings into polylines.
//
// Adaptivity: refined = candidate faces + faces whose corners differ in sign, closed by repeatedly sampling
// all edges of refined faces at N+1 points and refining every face incident to an edge with a sign change.
// Faces never refined are trusted to have constant sign (a zero-set island inside one such face is missed).
//
// Orientation: every polyline has the NEGATIVE side on its LEFT (in the xy plane, whatever the face
// orientation): a closed curve around a negative region runs counter-clockwise, one around a positive hole
// clockwise. Open polylines start and end on mesh-boundary edges. Consecutive identical points (crossings
// that coincide at a zero-valued sample) are merged. Output order is deterministic (order of each
// polyline's first segment, faces in index order). The field is called serially, from the calling thread.
#pragma once
#include <array>
#include <functional>
#include <vector>

#include "inflatable/core/types.hpp"
#include "inflatable/mesh/mesh_topology.hpp"

namespace inflatable::trace {

struct ContourPolyline {
  std::vector<Vec2> points;  // in order; closed: first point not repeated
  bool closed = false;
  // Open polylines: the boundary edge (index into mesh_edges(F)) each end lies on; -1 for closed ones.
  std::array<Index, 2> end_edges{-1, -1};
};

struct ContourStats {
  Index faces_refined = 0;      // faces split into the sub-grid
  Index samples_evaluated = 0;  // calls of the field
  Index segments = 0;           // marching-triangle segments before chaining
  int closure_rounds = 0;       // rounds of the refinement closure (0 when nothing is refined)
};

// value(face, bary): the field at the point with barycentric coordinates bary w.r.t. corners F(face, 0..2).
// It must return finite values (throws Internal otherwise).
using FieldFn = std::function<double(Index face, const Vec3& bary)>;

// candidate: one flag per face (empty = none). subdivisions >= 1 (Config error otherwise).
// Throws Input for face indices outside V, Internal if a crossing does not have exactly two segments
// (one on a boundary edge), e.g. at non-manifold edges.
std::vector<ContourPolyline> extract_contours(const MatX2& V, const MatX3i& F, int subdivisions, const FieldFn& value,
                                              const std::vector<char>& candidate, ContourStats* stats = nullptr);

// Same, with the edge topology of F precomputed (edges = mesh::mesh_edges(F)).
std::vector<ContourPolyline> extract_contours(const MatX2& V, const MatX3i& F, const mesh::MeshEdges& edges,
                                              int subdivisions, const FieldFn& value,
                                              const std::vector<char>& candidate, ContourStats* stats = nullptr);

}  // namespace inflatable::trace
