// TriMesh: an indexed triangle mesh, the exchange type of the mesh module. Positions in mm for our own
// files (whatever the file holds for imported targets). Faces are counter-clockwise seen from the side the
// normal points to; indices are 0-based rows of V.
#pragma once
#include "inflatable/core/types.hpp"

namespace inflatable::mesh {

struct TriMesh {
  MatX3 V;   // n x 3 vertex positions
  MatX3i F;  // m x 3 vertex indices per triangle

  Index num_vertices() const { return V.rows(); }
  Index num_faces() const { return F.rows(); }
};

}  // namespace inflatable::mesh
