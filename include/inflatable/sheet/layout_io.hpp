// Reading and writing layouts (layout.hpp) and sheet meshes (sheet_mesh.hpp). Units: mm.
// Every function throws Error(ErrorKind::Input) with a one-line message naming the file, the element and
// the rule broken; a missing file gives "PATH: cannot open file".
#pragma once
#include <iosfwd>
#include <string>

#include "inflatable/sheet/layout.hpp"
#include "inflatable/sheet/sheet_mesh.hpp"

namespace inflatable::sheet {

// A hand-drawn curve file: OBJ `v` (z must be 0) + `l` records (any number of indices each; faces are an
// error). Segments are chained into polylines; vertices with identical coordinates are merged. The outer
// face of the drawing must be bounded by one simple closed curve that encloses every other curve: it
// becomes boundary[0] (made counter-clockwise); the remaining segments are chained (breaking at vertices
// of degree != 2) into walls, open or closed. Hole regions are given by the hole seeds.
// fused_points / hole_points: optional point files ("" = none), one "x y" per line, blank lines and `#`
// comments allowed. Throws for an open boundary ("no closed curve encloses the drawing").
Layout read_curve_drawing(const std::string& obj, const std::string& fused_points = "",
                          const std::string& hole_points = "");

// A point file as described above.
std::vector<Vec2> read_point_file(const std::string& path);

// The project's layout format:
//   {"format": "inflatable-layout", "version": 1, "units": "mm",
//    "boundary": [[[x,y],...], ...], "walls": [{"points": [[x,y],...], "closed": bool}, ...],
//    "seeds": {"fused": [[x,y],...], "hole": [...], "tube": [...]}, "spacing_mm": s}
// Required keys: format, version, units, boundary, walls, seeds; optional: seeds.fused/hole/tube (default
// empty), spacing_mm (default 0). Messages carry a JSON path, e.g.
// "layout.json: walls[3].points[7]: not a finite number".
Layout read_layout_json(const std::string& path);
void write_layout_json(const Layout& layout, std::ostream& out);

// A sheet mesh OBJ: triangles (z = 0) in groups `wall` and `tube` (any other group is an error), optional
// `l` records marking zero-width fusing lines. Fused vertices = vertices of wall faces, vertices on the
// mesh boundary, vertices of `l` records. Faces must all be CCW, or all CW (then all are flipped); mixed
// orientation, a zero-area face, a non-triangle and a vertex used by no face are errors.
SheetMesh read_sheet_obj(const std::string& path);

// Writes `v x y 0` (shortest exact decimals), `g wall` (faces with 3 fused corners), `g tube` (the others), and
// `l a b` for every edge between two tube faces with both ends fused (zero-width fusing lines; a fused vertex
// covered by none of these is written as `l i i`), so that read_sheet_obj restores the fused flags of every
// fused vertex. (An unfused vertex on the mesh boundary comes back fused.)
void write_sheet_obj(const SheetMesh& mesh, std::ostream& out);

// 3D positions of the sheet's vertices (e.g. deployed or lifted) as an OBJ with the same vertices and faces
// as write_sheet_obj (groups wall / tube, faces in the same order); `header` becomes a comment line.
void write_sheet_positions_obj(const MatX3& P, const SheetMesh& mesh, const std::string& header, std::ostream& out);

}  // namespace inflatable::sheet
