// Strict Wavefront OBJ reading and writing (ASCII). Units: whatever the file holds (mm for sheets).
//
// read_obj accepts: `v x y z [w...]` (exactly the first three are used; fewer than 3 coordinates, a
// non-number, NaN or inf is an error), `f` with v, v/vt, v/vt/vn, v//vn tokens and negative (relative)
// indices, `l` with 2+ indices, `g`/`o` (the group name of the faces that follow; default ""), and it
// ignores vt/vn/vp/s/usemtl/mtllib/p records and `#` comments. Any other record is an error. Every error
// is Error(ErrorKind::Input) with a one-line message "PATH: line N: ...". A missing or unreadable file
// gives "PATH: cannot open file".
#pragma once
#include <iosfwd>
#include <string>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::mesh {

struct ObjData {
  std::vector<Vec3> vertices;                // all `v` records, in file order
  std::vector<int> vertex_lines;             // 1-based source line of each vertex
  std::vector<std::vector<int>> faces;       // 0-based vertex indices (3+ per face), file order
  std::vector<std::string> face_groups;      // group (`g`/`o` name) of each face; "" if none
  std::vector<int> face_lines;               // 1-based source line of each face
  std::vector<std::vector<int>> lines;       // `l` records: 0-based vertex indices (2+ per record)
  std::vector<int> line_lines;               // 1-based source line of each `l` record
};

// Reads and validates an OBJ file. Throws Error(Input) as described above.
ObjData read_obj(const std::string& path);

// Writes `v` (shortest exact decimals, std::to_chars), then faces grouped by consecutive group name
// (`g NAME` whenever it changes; no `g` record for leading faces of group ""), then `l` records. Indices are
// written 1-based. face_groups may be empty (all faces ungrouped). Throws Error(Output) if the stream fails.
void write_obj(const ObjData& data, std::ostream& out);

}  // namespace inflatable::mesh
