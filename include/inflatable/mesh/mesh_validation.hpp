// Checks that a target surface can be flattened into one sheet, and a summary report for the logs.
#pragma once
#include <string>

#include "inflatable/mesh/tri_mesh.hpp"

namespace inflatable::mesh {

// Throws Error(ErrorKind::Input) "PATH: <problem>" for the FIRST problem found, checked in this order:
//   no faces; non-finite coordinate (vertex i); face vertex index out of range; face repeating a vertex;
//   zero-area face (area <= 1e-12 x squared bbox diagonal of the referenced vertices); duplicate faces
//   (same vertex set, both named); non-manifold edge (shared by > 2 faces, its vertices named);
//   non-manifold vertex (its faces form more than one fan); inconsistently oriented neighbours (both
//   traverse their shared edge in the same direction); more than one connected component (faces joined
//   through vertices); closed surface (no boundary); genus > 0.
// Unreferenced vertices are allowed (they are ignored by the checks; surface_report counts them). Several
// boundary loops (an annulus, a disk with holes) are allowed.
void validate_target_surface(const TriMesh& mesh, const std::string& path);

struct SurfaceReport {
  Index num_vertices = 0;           // rows of V, including unreferenced ones
  Index num_faces = 0;
  Index unreferenced_vertices = 0;  // vertices in no face
  Index num_edges = 0;
  Index boundary_edges = 0;         // edges with exactly one face
  int boundary_loops = 0;
  int components = 0;               // connected through shared vertices
  int euler = 0;                    // referenced V - E + F
  int genus = 0;                    // (2 components - boundary_loops - euler) / 2: valid for orientable manifolds
  double area = 0;                  // total triangle area (mm^2 for our files)
  Vec3 bbox_min = Vec3::Zero();     // bounding box of the referenced vertices (zero if there are none)
  Vec3 bbox_max = Vec3::Zero();
};

// Requires face indices in range (throws Error(Internal) otherwise); works on any such mesh.
SurfaceReport surface_report(const TriMesh& mesh);

// One line for the log, e.g. "3389 vertices, 6590 faces, 9978 edges, 1 boundary loop (186 edges),
// 1 component, euler 1, genus 0, area 3.1, bbox 1.99 x 1.98 x 0.55".
std::string describe(const SurfaceReport& report);

}  // namespace inflatable::mesh
