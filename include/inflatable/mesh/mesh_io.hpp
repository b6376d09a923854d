// Reading and writing triangle meshes in OBJ, OFF, PLY, STL and Gmsh MSH 2.2.
//
// read_mesh picks the reader from the extension (case-insensitive: .obj .off .ply .stl .msh):
//   .obj  read_obj (obj_io.hpp); polygons are fan-triangulated (v0 v1 v2, v0 v2 v3, ...); `l` records ignored.
//   .off  OFF / COFF / NOFF / CNOFF / STOFF headers (or none), `#` comments, counts on the header line or
//         the next; one vertex per line (x y z, then ignored extras), one face per line (n i0 .. in-1).
//   .ply  ascii, binary_little_endian, binary_big_endian; any scalar type for every property; x y z taken
//         from element `vertex`; list `vertex_indices` (or `vertex_index`) of element `face` with any count
//         and index types; other properties and elements are skipped.
//   .stl  binary iff the size is 84 + 50 n (n = the count at byte 80), else ascii; corners with equal (-0 == +0)
//         positions are welded into one vertex (first occurrence order), faces keep the facet order.
//   .msh  Gmsh 2.2 ascii or binary (either byte order, detected from the int 1 after the header). V is in
//         $Nodes order (node tags may be any distinct positive numbers); only triangles (type 2) are kept,
//         points (15) and lines (1, 8, 26-28) are skipped, any other element type is an error; other
//         sections are skipped.
// Polygons of OFF and PLY are fan-triangulated like OBJ. A file without faces is an error.
// Every read error is Error(ErrorKind::Input) with a one-line message "PATH: <where>: <rule>", e.g.
// "x.ply: face 12: vertex index 99 out of range (file has 40 vertices)"; a missing or unreadable file gives
// "PATH: cannot open file". Non-finite coordinates are rejected, naming the vertex (or STL facet).
#pragma once
#include <iosfwd>
#include <string>

#include "inflatable/mesh/tri_mesh.hpp"

namespace inflatable::mesh {

enum class MeshFormat { Obj, Off, PlyAscii, PlyBinary, StlAscii, StlBinary, MshAscii, MshBinary };

// "obj", "off", "ply-ascii", "ply-binary", "stl-ascii", "stl-binary", "msh-ascii", "msh-binary".
const char* format_name(MeshFormat fmt);

// The format of a path's extension (case-insensitive); `binary` chooses the variant of .ply/.stl/.msh.
// Throws Error(Input) "PATH: unknown mesh extension '.xyz' (expected .obj, .off, .ply, .stl or .msh)".
MeshFormat format_from_path(const std::string& path, bool binary = true);

// Reads a triangle mesh; see above for what is accepted and what throws.
TriMesh read_mesh(const std::string& path);

// Writes `mesh` in `fmt`. Text formats print coordinates in their shortest exact decimal form (std::to_chars,
// an exact round trip). Binary PLY and MSH store doubles (little endian); binary STL stores float32 (the format
// has no other choice), with facet normals computed from the corners. PLY faces are
// `list uchar int vertex_indices`; MSH node tags are 1..n and each triangle carries the tags (physical 1,
// elementary 1).
// Throws Error(Internal) if a face index is out of range, Error(Output) if the stream fails.
void write_mesh(const TriMesh& mesh, std::ostream& out, MeshFormat fmt);

// Same, written atomically (AtomicFile: temporary name, then rename). Throws Error(Output) on failure.
void write_mesh(const TriMesh& mesh, const std::string& path, MeshFormat fmt);

}  // namespace inflatable::mesh
