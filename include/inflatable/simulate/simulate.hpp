// The `simulate` stage: a layout (or sheet mesh) in, its inflation equilibrium out.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "inflatable/core/config.hpp"
#include "inflatable/sheet/inflatable_sheet.hpp"
#include "inflatable/sheet/layout.hpp"
#include "inflatable/solve/newton.hpp"

namespace inflatable::simulate {

// Built-in defaults and the rules every simulate config is checked against (README: "simulate config").
const Json& default_config();
const std::vector<ConfigRule>& config_rules();

// One coarse level of a multilevel solve (README: simulate, "multilevel").
struct LevelSummary {
  Index sim_dof = 0;
  double max_triangle_area_mm2 = 0;
  double edges_per_channel = 0;  // about this many triangle edges across a typical channel (0: unknown)
  solve::NewtonStatus status = solve::NewtonStatus::MaxIterations;
  int iterations = 0, factorizations = 0;
  double t_total = 0;  // seconds: meshing and solving this level
};

struct SimulateResult {
  sheet::SheetMesh mesh;  // the rest sheet that was simulated
  VecX x;                 // equilibrium variables (mm), see InflatableSheet for the layout
  solve::NewtonReport report;
  sheet::EnergyTerms terms;  // N mm
  double volume_mm3 = 0;
  Index sim_dof = 0, fixed_vars = 0;
  double t_mesh = 0, t_setup = 0, t_solve = 0;
  std::vector<int> pinned_vertices;  // rigid-motion pins (free boundary)
  sheet::SheetPhysics physics;  // as simulated (bending_stiffness resolved)
  std::shared_ptr<const sheet::InflatableSheet> sheet;  // the sheet of mesh and physics, for evaluating x
  double channel_width_mm = 0;   // typical channel width (channel_width_estimate)
  double length_scale_mm = 1;    // L of the nondimensional Newton variables (x / L): flat sheet's diagonal
  std::vector<LevelSummary> levels;  // coarse levels solved before this one, coarsest first (may be empty)
  bool prepared_ahead = false;  // set-up and symbolic analysis ran on their own thread during the coarse levels
  double t_prepared_ahead = 0, t_prepare_wait = 0;  // seconds of that thread, and spent waiting for it afterwards
};

// How the stage gets its sheet.
struct SimulateInput {
  std::string layout_path;                  // for messages
  sheet::Layout layout;                     // used when has_mesh is false
  bool has_mesh = false;
  sheet::SheetMesh mesh;                    // a ready sheet mesh
  bool has_initial = false;
  MatX3 initial_positions;                  // per vertex, both sheets start there (mesh input only)
  bool has_initial_state = false;
  VecX initial_state;                       // full variables of both sheets (mesh input only), e.g. r.x
  bool has_targets = false;
  MatX3 attraction_targets;                 // per vertex
};

// Progress callback: called once per Newton iteration.
using SimulateProgress = std::function<void(const solve::NewtonIteration&)>;

// Mesh (if needed), build the sheet, apply the boundary conditions of `config` (resolved), solve.
// Throws Error(Input/Config) for bad input; solver trouble is reported in result.report.status.
SimulateResult run_simulate(const SimulateInput& input, const Json& config, const SimulateProgress& progress = {});

// Multilevel transfer: both sheets' positions (per vertex of `coarse`) carried to the vertices of `fine`, a
// finer mesh of the same layout. Each fine vertex takes the barycentric combination of the coarse triangle
// containing its rest position (the nearest one just outside), top and bottom sheets separately; a fused
// fine vertex takes their mean (exact on coarse walls and curves, where both coincide). Affine
// deformations are reproduced exactly.
void transfer_positions(const sheet::SheetMesh& coarse, const MatX3& top, const MatX3& bottom,
                        const sheet::SheetMesh& fine, MatX3& fine_top, MatX3& fine_bottom);

// Automatic largest triangle area (mm^2) for a layout: about `edges_per_channel` edges across a typical
// channel, whose width is estimated as 2 x (sheet area) / (total curve length). 0 if it cannot be estimated.
double auto_triangle_area(const sheet::Layout& layout, int edges_per_channel);

// Fixed variables for a boundary mode ("free" = 6 rigid-motion pins, "fixed_boundary", "fixed_outer",
// "fixed_loops" with loop indices). For "free" the pinned vertices are returned in `pins`, and the start
// state must be rigidly placed (see place_for_pins).
std::vector<Index> boundary_fixed_vars(const sheet::InflatableSheet& sheet, const std::string& mode,
                                       const std::vector<int>& loops, std::vector<int>& pins);

}  // namespace inflatable::simulate
