// Laplacian stencils between the TRIANGLES of a mesh, for the smoothness regularizers of the flattening
// (paper sec. 5: Dirichlet energy of per-triangle fields on the barycentric dual mesh).
//
// Input everywhere: V (N_v x 3, mm), F (N_f x 3, 0-based), a consistently oriented manifold triangle
// mesh, possibly with boundary. Throws Error(Input) if an index is out of range, a coordinate is not
// finite, a face repeats a vertex, or an oriented edge is used by two faces (non-manifold edge or
// inconsistent orientation); the message names the face(s).
//
// BARYCENTRIC DUAL MESH. Dual vertex i = barycentre of primal face i (3D, on the target). Every INTERIOR
// primal vertex v (its incident faces form one closed fan) gets one dual polygon: the barycentres of its
// incident faces in counter-clockwise order around v (as seen from the side the face orientation points
// to). Boundary primal vertices, non-manifold vertices (several fans) and interior vertices of valence
// < 3 get NO polygon, so the dual mesh of a disk is a smaller disk whose boundary runs through the
// barycentres of the faces along the primal boundary; faces with all three corners on the boundary may
// be isolated dual vertices (no stencil pairs other than in the dual graph).
// Each polygon p_0 .. p_{n-1} is triangulated without new vertices by a zig-zag strip alternating from
// both ends: (p_0, p_1, p_{n-1}), (p_1, p_{n-2}, p_{n-1}), (p_1, p_2, p_{n-2}), (p_2, p_{n-3}, p_{n-2}),
// ... (n - 2 triangles, oriented like the primal faces).
//
// INTRINSIC DELAUNAY (IDT). The dual triangle mesh, seen as a flat-cone surface given by its 3D edge
// lengths, is made intrinsically Delaunay by edge flips (edge lengths and a half-edge connectivity only;
// a flipped edge gets the length of the diagonal of the two triangles unfolded into the plane). Every
// interior edge with opposite-angle sum alpha + beta > pi (+1e-12) is flipped, driven by a queue, until
// none is left (cap: 100 * (number of edges) + 1000 flips). The result may be non-simplicial (two edges
// between the same dual vertices, or loops); it is handled as such. Boundary edges are never flipped.
//
// STENCIL. For every edge ij of the final triangulation, w_ij = (1/2)(cot alpha + cot beta) (only the
// one existing term on a boundary edge), the off-diagonal entry of the cotan Laplacian, computed from
// edge lengths (Heron area, floored at 1e-12 (sum of squared lengths) / 4 so that a zero-area triangle
// cannot produce inf or NaN). Pairs are reported with i < j, sorted by (i, j), weights of parallel edges
// between the same pair summed, loops (i == j) dropped. Then
//   sum_pairs w_ij (f_i - f_j)^2 = integral over the dual triangulation of |grad f|^2
// for the piecewise linear interpolation of the dual vertex values f, so for a planar primal mesh whose
// dual triangles are not inverted and a linear f (gradient g): sum w_ij (f_i - f_j)^2 = |g|^2 * area
// (with no boundary weight clamped, see below).
// Weights of interior IDT edges are >= 0: a negative one can only come from the 1e-12 angle tolerance,
// round-off, or an edge that cannot be flipped (both its sides in one triangle), and is set to 0.
// A BOUNDARY edge's weight (1/2) cot alpha is negative when its one opposite angle is obtuse; the IDT
// cannot flip it. `clamp_boundary_negatives` (default true) sets such weights to 0 (the stencil is then
// a nonnegative "graph" Laplacian, energy >= 0 termwise, at the price of the exact linear-field identity
// near the boundary); `boundary_negatives` counts how many were clamped (or left negative). None occur
// on the lilium target or the test grids.
//
// Three variants are offered (the reference implementation has the first as DualMeshIDT and the third
// as DualGraph, its default):
//   dual_idt_stencil:   the paper's version (IDT cotan weights) -- recommended;
//   dual_fan_stencil:   cotan weights of the zig-zag fan triangulation itself (no flips; may be negative
//                       on interior edges; never clamped);
//   dual_graph_stencil: pairs of edge-adjacent faces (across every interior primal edge), w = 1.
// Cost: about 25 ms for the IDT stencil of the 6590-face lilium target (7353 flips), single-threaded.
#pragma once
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::geometry {

struct BarycentricDualMesh {
  MatX3 vertices;                   // N_f x 3, barycentre of each primal face (mm)
  MatX3i triangles;                 // M x 3, dual triangles (indices = primal face indices), CCW
  std::vector<int> polygon_vertex;  // M, the interior primal vertex whose polygon the triangle belongs to
};

// The zig-zag triangulated barycentric dual described above. Throws as documented at the top.
BarycentricDualMesh barycentric_dual_mesh(const MatX3& V, const MatX3i& F);

// The dual triangulation as an intrinsic (edge-length) triangulation, after the Delaunay flips if
// `delaunay` (the IDT the stencil is computed from), else the zig-zag fan itself. Half-edge slot
// h = 3 t + k is the edge from corner k to corner (k + 1) % 3 of triangle t. The triangulation may be
// non-simplicial (parallel edges, loops), which is why twins are given explicitly.
struct IntrinsicTriangulation {
  MatX3i triangles;      // M x 3, dual vertex (= primal face) indices, CCW
  MatX3 lengths;         // M x 3, lengths(t, k) = length of edge (corner k -> corner k+1), mm
  MatX3i twin;           // M x 3, slot 3 t' + k' of the same edge in the neighbouring triangle, -1 = boundary
  Index num_flips = 0;   // flips performed
};
// Throws as barycentric_dual_mesh.
IntrinsicTriangulation dual_intrinsic_triangulation(const MatX3& V, const MatX3i& F, bool delaunay = true);

struct StencilPair {
  int i;     // primal face index (dual vertex), i < j
  int j;     // primal face index (dual vertex)
  double w;  // weight (dimensionless for the cotan variants)
};

struct DualStencil {
  std::vector<StencilPair> pairs;  // sorted by (i, j), i < j, unique
  Index num_dual_vertices = 0;     // = N_f
  Index num_dual_triangles = 0;    // M (0 for the dual graph)
  Index num_edges = 0;             // edges of the triangulation, parallel edges and loops counted
                                   // separately (= number of primal interior edges for the dual graph)
  Index num_flips = 0;             // intrinsic flips performed (IDT only)
  Index boundary_negatives = 0;    // boundary edges with a negative cotan weight (cotan variants)
  double area = 0.0;               // total (intrinsic) area of the dual triangulation, mm^2 (0 for graph)
};

struct DualStencilOptions {
  bool clamp_boundary_negatives = true;  // IDT only: negative boundary-edge weights -> 0 (see above)
};

// The paper's stencil: cotan weights of the intrinsic Delaunay triangulation of the dual mesh.
DualStencil dual_idt_stencil(const MatX3& V, const MatX3i& F, const DualStencilOptions& options = {});

// Cotan weights of the zig-zag fan triangulation of the dual mesh (no flips, no clamping).
DualStencil dual_fan_stencil(const MatX3& V, const MatX3i& F);

// Uniform dual graph: one pair per interior primal edge (its two faces), w = 1.
DualStencil dual_graph_stencil(const MatX3& V, const MatX3i& F);

// sum over pairs of w_ij (f_i - f_j)^2 (= the Dirichlet integral of f for the cotan variants).
// f has num_dual_vertices entries; throws Error(Input) otherwise.
double stencil_energy(const DualStencil& stencil, const VecX& f);

}  // namespace inflatable::geometry
