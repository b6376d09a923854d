// Meshing a layout into a planar sheet (ALGORITHMS.md 3.5): CGAL constrained Delaunay triangulation of all
// layout polylines, regions classified from seeds, Delaunay refinement (min angle + max area) of the air
// channels only, walls without interior vertices, and removal of "spuriously fused" tube triangles.
//
// Output (SheetMesh): n x 2 vertex positions in mm, m x 3 CCW triangles, fused flags. A vertex is fused
// iff it lies in a wall region, on the sheet boundary or on any layout curve (a curve between two channel
// regions is a zero-width fusing line). Guarantee: every tube triangle has at least one unfused vertex, so
// SheetMesh::is_wall_face is true exactly for the wall-region triangles.
#pragma once
#include "inflatable/sheet/layout.hpp"
#include "inflatable/sheet/sheet_mesh.hpp"

namespace inflatable::sheet {

struct MeshingOptions {
  double max_area_mm2 = 0;              // max tube triangle area (mm^2); 0: auto = bbox area / 5000
  double min_angle_deg = 20.0;          // min tube triangle angle, in [0, 30] (not enforced near smaller
                                        // input angles)
  bool wall_interior_vertices = false;  // true: refine walls like tubes (interior wall vertices)
  double spurious_edge_min_rel_length = 0.3;  // split tube edges joining two fused vertices that are
                                              // longer than this x mean tube edge length
  bool wall_min_angle = false;          // true: refine walls for the angle bound only (no area bound), so
                                        // interior wall vertices appear only where thin walls need them
};

// Checks a layout before meshing. Throws Error(Input) "SOURCE: ..." (SOURCE = layout.source or "LAYOUT")
// for: no / open / too short boundary[0], non-finite points, curves that cross or overlap (or a curve
// that crosses itself) other than touching at points, naming both curves and the approximate crossing
// point; seeds outside the sheet outline (or a fused/tube seed inside a boundary hole loop).
void validate_layout(const Layout& layout);

// Meshes the layout. Throws Error(Input) for an invalid layout (validate_layout), a seed lying on a curve,
// a region holding two conflicting seeds, and an unseeded channel region too thin to get an unfused vertex
// ("LAYOUT: region near (x, y) has no seed and is too thin to be an air channel (add a fused seed or widen
// it)"); Error(Config) for options out of range; Error(Internal) if a tube triangle keeps 3 fused corners.
SheetMesh mesh_layout(const Layout& layout, const MeshingOptions& options = MeshingOptions{});

// The regions of a layout before any refinement: the constrained Delaunay triangulation of its curves,
// flooded across unconstrained edges. Seeds are ignored; regions outside the outline are dropped and
// regions inside a boundary hole loop are flagged. Used by `trace` to classify regions by its own field
// and to find channels sealed off from the sheet boundary. Runs validate_layout first.
struct LayoutRegion {
  bool hole = false;               // inside a boundary hole loop
  Vec2 seed{0, 0};                 // centroid of the region's largest triangle (strictly inside)
  double area = 0;                 // mm^2
  double perimeter = 0;            // mm (curves and boundary around it)
  std::vector<Vec2> centroids;     // of the region's triangles
  std::vector<double> areas;       // of the region's triangles
  bool touches_boundary = false;   // shares an edge with a boundary loop
};
struct LayoutInterface {           // one constrained triangulation edge between two regions
  int a = -1, b = -1;              // region ids (-1: outside the sheet)
  Vec2 p{0, 0}, q{0, 0};           // the edge's endpoints (input coordinates, exactly)
  bool boundary = false;           // the edge lies on a boundary loop
};
struct LayoutSegmentation {
  std::vector<LayoutRegion> regions;
  std::vector<LayoutInterface> interfaces;
};
LayoutSegmentation segment_layout(const Layout& layout);

}  // namespace inflatable::sheet
