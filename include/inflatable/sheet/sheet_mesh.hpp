// SheetMesh: the flat rest mesh of the top sheet (z = 0), in millimetres, with fused (wall) labels.
//
// Conventions (ALGORITHMS.md 1.1): a vertex is fused when it lies in a wall region, on a fusing curve or on
// the sheet boundary; a triangle is a wall triangle iff all three of its vertices are fused, otherwise it
// is a tube (air channel) triangle. Triangles are counter-clockwise in the plane.
#pragma once
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::sheet {

struct SheetMesh {
  MatX2 V;                  // n x 2 rest positions (mm)
  MatX3i F;                 // m x 3 vertex indices, CCW
  std::vector<char> fused;  // n: 1 = fused (wall) vertex, 0 = tube vertex

  Index num_vertices() const { return V.rows(); }
  Index num_faces() const { return F.rows(); }
  bool is_wall_face(Index f) const {
    return fused[F(f, 0)] && fused[F(f, 1)] && fused[F(f, 2)];
  }
};

}  // namespace inflatable::sheet
