// Loop subdivision (C. Loop, "Smooth subdivision surfaces based on triangles", 1987), with Loop's original
// weights: an interior vertex of valence n moves to (1 - n beta) v + beta sum(neighbours),
// beta = (5/8 - (3/8 + cos(2 pi / n) / 4)^2) / n; an interior edge point is 3/8 (a + b) + 1/8 (c + d)
// (c, d opposite). Boundary (crease) rules: an edge point on a boundary edge is the midpoint 1/2 (a + b);
// a boundary vertex moves to 1/8 (p + 6 v + q) with p, q its boundary neighbours (cubic B-spline), so the
// boundary converges to the B-spline of the boundary polygon and depends only on boundary vertices. A
// vertex with more than two boundary edges (non-manifold) stays fixed; unreferenced vertices are copied.
//
// Output order: the n old vertices first (same order, moved), then one new vertex per edge, in the order
// of mesh_edges (sorted by endpoints). Face f (a, b, c) becomes faces 4f..4f+3: (a, ab, ca), (ab, b, bc),
// (ca, bc, c), (ab, bc, ca), keeping the orientation. One level: V + E vertices, 4 F faces.
// Throws Error(Config) for levels < 0 and Error(Input) "loop_subdivide: non-manifold edge (a, b) ..." if an
// edge has more than two faces.
#pragma once
#include "inflatable/mesh/tri_mesh.hpp"

namespace inflatable::mesh {

TriMesh loop_subdivide(const TriMesh& mesh, int levels = 1);

}  // namespace inflatable::mesh
