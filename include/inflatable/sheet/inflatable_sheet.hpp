// InflatableSheet: the two-sheet model of an inflatable (ALGORITHMS.md 1.1-1.4) and its energies.
//
// Only the top sheet's flat rest mesh is stored. Deformation variables ("nodes", 3 scalars each, mm):
// every vertex has a top node; a tube (unfused) vertex also has a separate bottom node, a fused vertex
// shares its node between the sheets. Nodes are numbered walking the vertices in order: top node of v,
// then its bottom node if v is unfused, so the two copies of a tube vertex are adjacent. The scalar
// variable of node n, component c is 3 n + c.
//
// Sheet triangles: element f (0 <= f < m) is the top copy of face f, element m + f the bottom copy
// (opposite orientation). Wall faces have both copies on the same nodes, so a wall is a double layer of
// film (its membrane energy counts twice). Energies (N mm):
//   membrane  sum_e A_e psi(F_e)                      (tension-field neo-Hookean, k = E h / 6)
//   pressure  -p V,  V = 1/6 sum_{tube faces} det(X_top) - det(X_bottom)
//   attraction 1/2 sum_{v with target} w_v ||x_v - t_v||^2
// Rest data is recomputed by set_rest_positions() (the design optimization moves rest vertices).
#pragma once
#include <array>
#include <vector>

#include "inflatable/core/parallel.hpp"
#include "inflatable/sheet/bending.hpp"
#include "inflatable/sheet/membrane.hpp"
#include "inflatable/sheet/sheet_mesh.hpp"
#include "inflatable/solve/sparse.hpp"

namespace inflatable::sheet {

struct SheetPhysics {
  double youngs_modulus = 300.0;  // MPa
  double thickness = 0.075;       // mm
  double pressure = 0.025;        // MPa
  double relax_eps = 1e-9;        // Hessian-only stiffness of slack / wrinkled directions (relative to k)
  bool tension_field = true;
  bool wall_tension_field = false;  // true: tension field in the fused walls too (false: full neo-Hookean)
  double compression_eps = 0.0;     // MembraneParams::compression_eps of the tube (tension-field) film
  double bending_stiffness = 0.0;  // D (N mm) of the hinge bending term (bending.hpp); 0 = pure membrane
  double stiffness() const { return youngs_modulus * thickness / 6.0; }  // N/mm
  // The film's own bending stiffness E h^3 / (12 (1 - nu^2)) with nu = 1/2 (incompressible), N mm.
  double film_bending_stiffness() const { return youngs_modulus * thickness * thickness * thickness / 9.0; }
};

struct EnergyTerms {
  double membrane = 0, pressure = 0, attraction = 0, bending = 0;
  double total() const { return membrane + pressure + attraction + bending; }
};

// Typical channel width of a sheet (mm): 2 x tube area / length of the channels' outline (the edges of tube
// faces with both corners fused); exact for long parallel channels.
double channel_width_estimate(const SheetMesh& mesh);

class InflatableSheet {
 public:
  // Throws Error(Input) when the mesh is unusable (no tube face, degenerate triangles, wrong sizes).
  InflatableSheet(SheetMesh mesh, SheetPhysics physics);

  const SheetMesh& mesh() const { return mesh_; }
  const SheetPhysics& physics() const { return physics_; }
  void set_physics(const SheetPhysics& p);
  Index num_nodes() const { return num_nodes_; }
  Index num_vars() const { return 3 * num_nodes_; }
  Index num_faces() const { return mesh_.num_faces(); }
  // Node of vertex v on sheet s (0 top, 1 bottom).
  int node(int s, Index v) const { return s == 0 ? top_[v] : bottom_[v]; }
  bool is_wall_face(Index f) const { return wall_face_[f] != 0; }
  Index num_wall_faces() const;
  double rest_area() const;       // total area of the flat sheet, mm^2
  double wall_rest_area() const;  // area of the wall (fused) faces, mm^2

  // Change the rest (flat) vertex positions; topology and labels stay.
  void set_rest_positions(const MatX2& V);

  // Variables of the flat, uninflated sheet (both sheets at z = 0).
  VecX flat_state() const;
  // Variables with both sheets at the given per-vertex 3D positions.
  VecX state_from_positions(const MatX3& P) const;
  // Per-vertex positions of sheet s from a variable vector.
  MatX3 positions(const VecX& x, int s) const;

  // Attraction: per-vertex target (used where weight > 0); weights w_v in N/mm (caller includes areas).
  void set_attraction(MatX3 targets, std::vector<double> weights);
  void clear_attraction();
  bool has_attraction() const { return !att_nodes_.empty(); }

  // Energies, gradient (length num_vars) and Hessian (values in hessian_pattern() order, added to `values`,
  // multiplied by `scale`). Parallel over elements with a fixed element colouring (nodes numbered in a spatial
  // order, see build_topology), and the energy by compensated sums over fixed chunks of elements: all three
  // are bit-identical for any thread count.
  EnergyTerms energy(const VecX& x) const;
  void gradient(const VecX& x, VecX& g) const;
  const solve::SparsityPattern& hessian_pattern() const { return scatter_.pattern(); }
  // project: every membrane and bending element Hessian is made positive semi-definite (membranes in the
  // density's coordinates, see membrane_element; crease pairs by their Gauss-Newton part, see
  // crease_pair_element); the pressure and attraction terms stay exact.
  void hessian(const VecX& x, std::vector<double>& values, double scale = 1.0, bool project = false) const;

  // Enclosed tube volume V (mm^3) and the per-face principal stretches / tension states of sheet s.
  double volume(const VecX& x) const;
  void face_stretches(const VecX& x, int s, MatX2& sigma, std::vector<int>& state) const;

  // Sheet-boundary loops of the rest mesh (vertex indices in order), outer loop first, the others by
  // decreasing length.
  const std::vector<std::vector<Index>>& boundary_loops() const { return loops_; }

 private:
  void build_topology();
  void build_rest();
  void build_hinges();
  void update_hinge_stiffness();
  static constexpr int kHingeNodes = 6;  // crease pair (bending.hpp): edge, top and bottom opposite corners
  Mat36 hinge_corners(const VecX& x, Index h) const;
  Mat3 corners(const VecX& x, Index e) const;

  SheetMesh mesh_;
  SheetPhysics physics_;
  MembraneParams membrane_;
  MembraneParams wall_membrane_;
  const MembraneParams& params(Index f) const { return wall_face_[f] ? wall_membrane_ : membrane_; }
  Index num_nodes_ = 0;
  std::vector<int> top_, bottom_;
  std::vector<char> wall_face_;
  std::vector<int> elem_nodes_;          // 2m x 3
  std::vector<RestTriangle> rest_;       // m (shared by both copies)
  TaskPhases schedule_;                  // race-free parallel order of the element loops (solve::block_schedule)
  // Crease pairs (only when physics.bending_stiffness > 0): per interior edge with both corners fused, 6
  // nodes (edge x0 x1, top opposite corners, bottom opposite corners; bending.hpp) and the stiffness kappa.
  std::vector<int> hinge_nodes_;
  std::vector<double> hinge_kappa_;
  TaskPhases hinge_schedule_;
  std::vector<int> att_nodes_;           // attraction: node per attracted vertex
  std::vector<Vec3> att_targets_;
  std::vector<double> att_weights_;
  solve::BlockScatter scatter_;
  std::vector<std::vector<Index>> loops_;
};

}  // namespace inflatable::sheet
