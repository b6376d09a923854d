// Conforming adaptive refinement of a planar triangle mesh by longest-edge bisection (Rivara style), with
// per-vertex attributes carried along (a new vertex gets the mean of its edge's endpoints).
//
// Each pass: every face whose longest edge exceeds its bound marks that edge; then, to a fixed point, every
// face with a marked edge also marks its own longest edge. Each face is split by its marked edges (its
// longest edge is always among them): longest only -> 2 children (midpoint m of the longest edge joined to
// the opposite corner); longest + one other -> 3 (then the half holding the other edge is split from m to
// that edge's midpoint); all three -> 4 (both halves split from m). Every marked edge gets one midpoint
// vertex shared by both of its faces, so the result has no hanging nodes. Passes repeat until no face
// violates. Longest-edge ties are broken by the sorted vertex pair (smaller pair wins), so the result is
// deterministic. Face adjacency is built once and carried through the splits, so each pass is O(faces).
//
// Output: the input vertices first (same indices, same attributes), then the midpoints in creation order.
// A child keeps its parent's orientation (CCW stays CCW) and its parent's bound; parent_face names the
// input face it lies in. Unreferenced input vertices are kept. Boundary edges (one face) are fine.
//
// Errors: Error(Input) for faces with out-of-range or repeated vertex indices, non-finite coordinates, an
// edge with more than two faces, or attributes whose row count differs from V (an empty 0 x 0 matrix means
// "no attributes"); Error(Config) for a bound that is NaN or <= 0 (+inf leaves a face alone), a bound vector
// whose size differs from F.rows(), or max_passes < 0; Error(Internal) if faces still violate after
// max_passes passes.
#pragma once
#include <vector>

#include <Eigen/Core>

#include "inflatable/core/types.hpp"

namespace inflatable::mesh {

struct RefineResult {
  MatX2 V;                         // old vertices first (same indices), then new midpoints
  MatX3i F;                        // same orientation as the input faces
  Eigen::MatrixXd attributes;      // rows = vertices, same columns as the input
  std::vector<Index> parent_face;  // F: index of the input face each output face lies in
  int passes = 0;                  // refinement passes that split something
};

// max_edge[f] bounds the longest edge of input face f and of all its descendants.
RefineResult refine_longest_edge(const MatX2& V, const MatX3i& F, const Eigen::MatrixXd& attributes,
                                 const std::vector<double>& max_edge, int max_passes = 30);

// Uniform bound for every face.
RefineResult refine_longest_edge(const MatX2& V, const MatX3i& F, const Eigen::MatrixXd& attributes,
                                 double max_edge, int max_passes = 30);

}  // namespace inflatable::mesh
