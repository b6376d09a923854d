// The `trace` stage (paper sec. 5.1, ALGORITHMS.md 3): from a flattening to wall curves and a
// simulation-ready sheet.
//
//   1. Channel direction u0 and stretch sigma_0 move from faces to vertices (area-weighted circular mean
//      of the doubled angle; area-weighted mean), and the flat mesh is refined by longest-edge bisection
//      until every edge is below spacing / samples_per_period (the stripe frequency needs it).
//   2. Stripe field of Knoeppel et al. (trace/stripes.hpp).
//   3. Signed distance to the walls |pi - theta| - c(sigma_0)/2 and its zero set (trace/contours.hpp),
//      sampled finely only in the triangles it may cross.
//   4. Clean-up: drop short contours, trim walls meeting the boundary at a glancing angle, simplify to a
//      tolerance and an edge length without creating crossings, remove points crowding another curve,
//      blunt sharp corners (wall tips at forks).
//   5. Regions classified by the field; channels sealed off from the sheet boundary are opened by a
//      short gap through the wall to a fed channel or to the boundary (repeated until every channel is
//      fed); channels too small to inflate are fused.
//   6. The sheet is meshed with the simulate mesher; each sheet vertex is lifted onto the target through
//      the flattening.
#pragma once
#include <array>
#include <functional>
#include <string>
#include <vector>

#include "inflatable/core/config.hpp"
#include "inflatable/sheet/layout.hpp"
#include "inflatable/sheet/sheet_mesh.hpp"

namespace inflatable::trace {

const Json& default_config();
const std::vector<ConfigRule>& config_rules();

struct TraceInput {
  MatX3 target_V;  // the (scaled) target, mm
  MatX3i F;        // shared by the target and the flat map
  MatX2 uv;        // flat map, mm
  double spacing_mm = 20;            // from the flattening (overridden by /stripes/spacing_mm > 0)
  double sigma_min = 1.40985, sigma_max = 1.48598;  // admissible stretch range of the flattening
  std::string source;                // for messages
};

struct TraceReport {
  double spacing_mm = 0;
  Index flat_faces = 0, stripe_vertices = 0, stripe_faces = 0;
  int stripe_iterations = 0;
  double stripe_eigenvalue = 0, stripe_residual = 0;
  int field_singularities = 0;       // clusters of faces around which the direction field turns
  int stripe_forks = 0;              // clusters of faces holding a zero of the stripe field
  int equalize_passes = 0;           // times the walls were traced (1 + sheet rounds of the equalization)
  int contour_subdivisions = 0;
  Index contour_faces_refined = 0, contour_samples = 0;
  int contours = 0, contours_closed = 0, contours_dropped = 0, ends_trimmed = 0, corners_blunted = 0;
  int contours_along_boundary = 0;  // open walls dropped for staying within the trim distance of the boundary
  Index points_before = 0, points_after = 0, points_removed_near_curves = 0;
  int crossing_repairs = 0;
  int walls = 0;                     // wall polylines in the layout (incl. gap connectors)
  int wall_regions = 0, channels = 0;
  int loops_broken = 0, channels_fused = 0;
  std::vector<std::array<double, 2>> gaps;  // centre of every gap cut through a wall (mm)
  // Sheet mesh checks.
  Index sheet_vertices = 0, sheet_faces = 0, wall_faces = 0;
  int sheet_channels = 0, sheet_channels_fed = 0;  // connected components of tube faces; touching the boundary
  double min_angle_tube_deg = 0, min_angle_wall_deg = 0;
  std::array<double, 2> min_angle_wall_at{0, 0};  // centroid of the wall face with the smallest angle (mm)
  double wall_area_fraction = 0, wall_fraction_asked = 0;
  int fraction_cells = 0, fraction_cells_within_10pct = 0;
  double fraction_max_rel_dev = 0, fraction_mean_rel_dev = 0;
  int fraction_windows = 0, fraction_windows_within_10pct = 0;  // Gaussian windows (check.window_spacings)
  double fraction_window_max_rel_dev = 0, fraction_window_mean_rel_dev = 0;
  // Timings (s).
  double t_fields = 0, t_stripes = 0, t_equalize = 0, t_contours = 0, t_cleanup = 0, t_regions = 0, t_mesh = 0, t_lift = 0,
         t_checks = 0;
};

struct TraceResult {
  sheet::Layout layout;
  sheet::SheetMesh sheet;
  MatX3 lifted;    // per sheet vertex: its position on the target (mm)
  TraceReport report;
};

using TraceProgress = std::function<void(const std::string& phase)>;

// Throws Error(Input) for unusable input (sizes, non-finite values), Error(Config) for inconsistent
// options, Error(Internal) when an invariant breaks (e.g. the cleaned curves cross).
TraceResult run_trace(const TraceInput& in, const Json& config, const TraceProgress& progress = {});

}  // namespace inflatable::trace
