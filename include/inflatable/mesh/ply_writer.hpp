// Binary little-endian PLY output with named per-vertex and per-face scalar properties (float32), so
// fields open in ParaView, MeshLab and Blender. Positions in mm.
#pragma once
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::mesh {

struct PlyField {
  std::string name;
  std::vector<float> values;  // one per vertex (or per face)
  bool as_uchar = false;      // write as uchar (labels, flags)
};

void write_ply_binary(std::ostream& out, const MatX3& V, const MatX3i& F, const std::vector<PlyField>& vertex_fields,
                      const std::vector<PlyField>& face_fields, const std::string& comment = "units: mm");

}  // namespace inflatable::mesh
