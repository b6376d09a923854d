// Tracing against what the method must give: a rectangle with a constant direction and stretch traces
// straight parallel walls at the configured spacing and the wall width sigma_0 asks for; a radial field
// on a disk (a forced singularity) traces concentric rings whose sealed channels are all opened to the
// boundary; Lilium flattened at 300 mm traces into fed channels on a quality sheet, and at 290 and 310 mm
// the clean-up drops the walls that hug the boundary so no wall corner is sharp.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <Eigen/Geometry>

#include "../support/disk_mesh.hpp"
#include "../support/sample_paths.hpp"
#include "../support/sheet_angles.hpp"
#include "../support/test_meshes.hpp"
#include "inflatable/core/config.hpp"
#include "inflatable/flatten/flatten.hpp"
#include "inflatable/mesh/mesh_io.hpp"
#include "inflatable/geometry/triangle_locator.hpp"
#include "inflatable/trace/stripes.hpp"
#include "inflatable/trace/trace.hpp"

using namespace inflatable;

namespace {

Json trace_config(const Json& user = Json::object()) {
  return resolve_config(trace::default_config(), user, trace::config_rules(), "test");
}

// Lilium flattened at `size_mm` with the default flatten config, then traced with the default trace config.
struct LiliumTrace {
  flatten::FlattenResult flat;
  trace::TraceResult trace;
};
LiliumTrace trace_lilium(double size_mm) {
  const mesh::TriMesh lilium = mesh::read_mesh(testing::shared_data("lilium.obj"));
  Json fuser;
  fuser["target"]["size_mm"] = size_mm;
  const Json fcfg = resolve_config(flatten::default_config(), fuser, flatten::config_rules(), "test");
  LiliumTrace out;
  out.flat = flatten::run_flatten(lilium.V, lilium.F, "lilium.obj", fcfg);
  const flatten::FlattenResult& f = out.flat;
  trace::TraceInput in;
  in.target_V = f.V;
  in.F = f.F;
  in.uv = f.uv;
  in.spacing_mm = f.channels.spacing_mm;
  in.sigma_min = f.range.sigma_min;
  in.sigma_max = f.range.sigma_max;
  in.source = "lilium";
  out.trace = trace::run_trace(in, trace_config());
  return out;
}

}  // namespace

TEST_CASE("trace: constant direction and stretch give straight parallel walls", "[validation][trace]") {
  const double W = 300, H = 200, sigma = 1.45, spacing = 20;
  // Flat grid with ~6 mm edges; the target is the flat sheet contracted by 1/sigma across the channels (x).
  const auto g = testing::grid(51, 35);
  trace::TraceInput in;
  in.F = g.F;
  in.uv.resize(g.V.rows(), 2);
  in.target_V.resize(g.V.rows(), 3);
  for (Index v = 0; v < g.V.rows(); ++v) {
    const double x = g.V(v, 0) * W / 50, y = g.V(v, 1) * H / 34;
    in.uv.row(v) << x, y;
    in.target_V.row(v) << x / sigma, y, 0.0;
  }
  in.spacing_mm = spacing;
  in.source = "rectangle";
  const trace::TraceResult r = trace::run_trace(in, trace_config());
  const auto& t = r.report;
  CHECK(t.field_singularities == 0);
  CHECK(t.stripe_forks == 0);
  CHECK(t.loops_broken == 0);
  // Walls spanning the height: x positions of the contour lines along y = H/2.
  std::vector<double> xs;
  double bow = 0;
  for (const auto& w : r.layout.walls) {
    if (w.closed) continue;
    double lo = 1e9, hi = -1e9, xmin = 1e9, xmax = -1e9;
    for (const Vec2& p : w.points) {
      lo = std::min(lo, p.y());
      hi = std::max(hi, p.y());
      xmin = std::min(xmin, p.x());
      xmax = std::max(xmax, p.x());
    }
    if (lo > 1e-6 || hi < H - 1e-6) continue;  // not spanning
    // Straight and parallel to y, to the clean-up's tolerance (the output curves are claimed to within
    // 0.1 mm of the traced zero set; the width equalization may leave corrections below its 3 % deadband).
    bow = std::max(bow, xmax - xmin);
    CHECK(xmax - xmin < 0.1);
    xs.push_back(0.5 * (xmin + xmax));
  }
  std::sort(xs.begin(), xs.end());
  REQUIRE(xs.size() >= 20);
  // Which gaps between consecutive lines are walls: look the midpoint up in the sheet mesh.
  geometry::TriangleLocator loc(r.sheet.V, r.sheet.F);
  std::vector<double> centres, widths;
  for (std::size_t i = 0; i + 1 < xs.size(); ++i) {
    const geometry::Location L = loc.locate(Vec2(0.5 * (xs[i] + xs[i + 1]), 0.5 * H));
    if (!r.sheet.is_wall_face(L.face)) continue;
    centres.push_back(0.5 * (xs[i] + xs[i + 1]));
    widths.push_back(xs[i + 1] - xs[i]);
  }
  REQUIRE(centres.size() >= 10);
  const double want_width = trace::canonical_wall_width(sigma) / (2 * M_PI) * spacing;
  double max_sp = 0, max_w = 0;
  for (std::size_t i = 0; i + 1 < centres.size(); ++i) max_sp = std::max(max_sp, std::abs(centres[i + 1] - centres[i] - spacing) / spacing);
  for (double w : widths) max_w = std::max(max_w, std::abs(w - want_width) / want_width);
  std::printf("[trace rectangle] %zu walls, spacing max rel dev %.4f, width %.3f mm (want %.3f), max rel dev %.4f, "
              "largest bow %.3f mm, sheet %lld faces, min tube angle %.1f deg, wall fraction %.4f (asked %.4f)\n",
              centres.size(), max_sp, widths.empty() ? 0.0 : widths[0], want_width, max_w, bow,
              static_cast<long long>(t.sheet_faces), t.min_angle_tube_deg, t.wall_area_fraction, t.wall_fraction_asked);
  CHECK(max_sp <= 0.02);
  CHECK(max_w <= 0.05);
  CHECK(t.sheet_channels == t.sheet_channels_fed);
  CHECK(t.min_angle_tube_deg >= 20.0 - 1e-6);
}

TEST_CASE("trace: a radial field on a disk (forced singularity) traces and opens every ring", "[validation][trace]") {
  // Flat disk of radius 150 mm; target radius r = 150 (R/150)^(2/3): the flat map R ~ r^1.5 stretches
  // radially more than tangentially, so u0 is radial and the walls are concentric circles.
  const auto d = testing::ring_disk(150.0, 30);
  trace::TraceInput in;
  in.F = d.F;
  in.uv = d.V.leftCols(2);
  in.target_V.resize(d.V.rows(), 3);
  for (Index v = 0; v < d.V.rows(); ++v) {
    const Vec2 p = in.uv.row(v);
    const double R = p.norm();
    const double r = R > 0 ? 150.0 * std::pow(R / 150.0, 2.0 / 3.0) : 0.0;
    const Vec2 q = R > 0 ? Vec2(p * (r / R)) : Vec2::Zero();
    in.target_V.row(v) << q.x(), q.y(), 0.0;
  }
  in.spacing_mm = 20;
  in.source = "radial disk";
  const trace::TraceResult r = trace::run_trace(in, trace_config());
  const auto& t = r.report;
  std::printf("[trace radial] singular points %d, stripe forks %d, contours %d (%d closed), loops broken %d, "
              "channels %d (fed %d), fused %d, sheet %lld faces\n",
              t.field_singularities, t.stripe_forks, t.contours, t.contours_closed, t.loops_broken, t.sheet_channels,
              t.sheet_channels_fed, t.channels_fused, static_cast<long long>(t.sheet_faces));
  CHECK(t.field_singularities + t.stripe_forks >= 1);
  CHECK(t.contours_closed >= 4);
  CHECK(t.loops_broken >= 3);
  CHECK(t.sheet_channels >= 1);
  CHECK(t.sheet_channels == t.sheet_channels_fed);
}

TEST_CASE("trace: Lilium (flattened at 300 mm) gives fed channels, a quality sheet and the asked wall fraction",
          "[validation][trace][lilium]") {
  const LiliumTrace lt = trace_lilium(300.0);
  const flatten::FlattenResult& f = lt.flat;
  const trace::TraceResult& r = lt.trace;
  const auto& t = r.report;
  std::printf("[trace lilium] %d walls, %d channels (%d fed), %d loops broken, singular points %d, forks %d, "
              "min angle tube %.2f wall %.2f deg, wall fraction %.4f (asked %.4f), cells within 10 %%: %d of %d "
              "(max dev %.3f), Gaussian windows within 10 %%: %d of %d (max dev %.3f), stripes %.2f s, total %.2f s\n",
              t.walls, t.sheet_channels, t.sheet_channels_fed, t.loops_broken, t.field_singularities, t.stripe_forks,
              t.min_angle_tube_deg, t.min_angle_wall_deg, t.wall_area_fraction, t.wall_fraction_asked,
              t.fraction_cells_within_10pct, t.fraction_cells, t.fraction_max_rel_dev, t.fraction_windows_within_10pct,
              t.fraction_windows, t.fraction_window_max_rel_dev, t.t_stripes,
              t.t_fields + t.t_stripes + t.t_equalize + t.t_contours + t.t_cleanup + t.t_regions + t.t_mesh + t.t_lift + t.t_checks);
  CHECK(t.sheet_channels >= 10);
  CHECK(t.sheet_channels == t.sheet_channels_fed);
  CHECK(t.min_angle_tube_deg >= 20.0 - 1e-6);
  CHECK(t.min_angle_wall_deg >= 20.0 - 1e-6);
  // The reported position of the worst wall triangle is the centroid of a wall face with that smallest angle.
  bool found = false;
  for (Index face = 0; face < r.sheet.num_faces() && !found; ++face) {
    if (!r.sheet.is_wall_face(face)) continue;
    Vec2 p[3];
    for (int k = 0; k < 3; ++k) p[k] = r.sheet.V.row(r.sheet.F(face, k)).transpose();
    const Vec2 c = (p[0] + p[1] + p[2]) / 3.0;
    if (std::hypot(c.x() - t.min_angle_wall_at[0], c.y() - t.min_angle_wall_at[1]) > 1e-9) continue;
    found = std::abs(testing::min_angle_deg(r.sheet, face) - t.min_angle_wall_deg) < 1e-9;
  }
  CHECK(found);
  CHECK(std::abs(t.wall_area_fraction - t.wall_fraction_asked) <= 0.03 * t.wall_fraction_asked);
  CHECK(t.fraction_cells >= 20);
  // Every region within 10 % of what sigma_0 asks for (issue #4), measured in Gaussian windows of 1.5
  // spacings on a grid of one spacing. Hard square cells of 3 spacings are also reported; they carry an
  // alignment error of their own (a cell holding a non-integer number of periods of parallel walls counts
  // one wall more or less by where the walls fall: up to -25 % at 2.86 periods), so most, not all, of them.
  CHECK(t.fraction_cells_within_10pct >= 0.9 * t.fraction_cells);
  CHECK(t.fraction_max_rel_dev <= 0.15);
  CHECK(t.fraction_windows >= 100);
  CHECK(t.fraction_windows_within_10pct == t.fraction_windows);
  CHECK(t.fraction_window_max_rel_dev <= 0.05);
  // The lifted sheet covers the target: equal bounding boxes to within a few mm.
  Eigen::AlignedBox3d bt, bl;
  for (Index v = 0; v < f.V.rows(); ++v) bt.extend(Vec3(f.V.row(v)));
  for (Index v = 0; v < r.lifted.rows(); ++v) bl.extend(Vec3(r.lifted.row(v)));
  CHECK((bt.min() - bl.min()).norm() < 5.0);
  CHECK((bt.max() - bl.max()).norm() < 5.0);
}

TEST_CASE("trace: Lilium at 290 and 310 mm drops the walls that hug the boundary (no sliver wall corners)",
          "[validation][trace][lilium]") {
  // At these sizes a few traced walls are chords across bends of the boundary, a millimetre or two inside
  // it, meeting it at 6-12 degrees at both ends; kept, they forced wall triangles of 6.1 (290 mm) and
  // 12.2 degrees (310 mm).
  for (const double size : {290.0, 310.0}) {
    const LiliumTrace lt = trace_lilium(size);
    const auto& t = lt.trace.report;
    std::printf("[trace lilium %.0f mm] %d walls, %d dropped along the boundary, %d ends trimmed, min angle tube %.2f "
                "wall %.2f deg, %d channels (%d fed), wall fraction %.4f (asked %.4f)\n",
                size, t.walls, t.contours_along_boundary, t.ends_trimmed, t.min_angle_tube_deg, t.min_angle_wall_deg,
                t.sheet_channels, t.sheet_channels_fed, t.wall_area_fraction, t.wall_fraction_asked);
    CHECK(t.contours_along_boundary >= 1);
    CHECK(t.min_angle_wall_deg >= 20.0 - 1e-6);
    CHECK(t.min_angle_tube_deg >= 20.0 - 1e-6);
    CHECK(t.sheet_channels == t.sheet_channels_fed);
    CHECK(std::abs(t.wall_area_fraction - t.wall_fraction_asked) <= 0.03 * t.wall_fraction_asked);
  }
}
