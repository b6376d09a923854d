// `inflatable trace FLATTEN_DIR/flatten.json`: wall curves and a simulation-ready sheet from a flattening.
#include <filesystem>
#include <iostream>

#include "inflatable/cli/commands.hpp"
#include "inflatable/core/atomic_file.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/core/version.hpp"
#include "inflatable/mesh/mesh_io.hpp"
#include "inflatable/mesh/mesh_validation.hpp"
#include "inflatable/sheet/layout_io.hpp"
#include "inflatable/trace/layout_svg.hpp"
#include "inflatable/trace/trace.hpp"

namespace fs = std::filesystem;

namespace inflatable::cli {

namespace {

struct TraceArgs {
  std::string flatten, config, out;
  bool print_config = false;
};

std::string default_out(const fs::path& flatten_json) {
  std::string dir = fs::absolute(flatten_json).parent_path().filename().string();
  const std::string suffix = "_flatten";
  if (dir.size() > suffix.size() && dir.compare(dir.size() - suffix.size(), suffix.size(), suffix) == 0) {
    return dir.substr(0, dir.size() - suffix.size()) + "_trace";
  }
  return (dir.empty() ? std::string("layout") : dir) + "_trace";
}

int run(const TraceArgs& a) {
  Stopwatch total;
  Json user = Json::object();
  if (!a.config.empty()) user = read_json_file(a.config, true);
  const Json cfg = resolve_config(trace::default_config(), user, trace::config_rules(),
                                  a.config.empty() ? std::string("built-in defaults") : a.config);
  if (a.print_config) {
    std::cout << cfg.dump(2) << "\n";
    return 0;
  }
  fs::path fj = a.flatten;
  if (fs::is_directory(fj)) fj /= "flatten.json";
  if (!fs::exists(fj)) throw_input(fj.string() + ": cannot open file (no such file)");
  const Json fl = read_json_file(fj.string(), false);
  const std::string src = fj.string();
  if (!fl.is_object() || fl.value("stage", std::string()) != "flatten") {
    throw_input(src + ": not a flatten stage file (\"stage\": \"flatten\" expected; run inflatable flatten first)");
  }
  auto need = [&](const Json& j, const char* key, const std::string& path) -> const Json& {
    if (!j.is_object() || !j.contains(key)) throw_input(src + ": " + path + ": missing");
    return j.at(key);
  };
  const Json& outputs = need(fl, "outputs", "outputs");
  const fs::path dir = fj.parent_path();
  trace::TraceInput in;
  in.source = src;
  try {
    const std::string flat_name = need(outputs, "flat", "outputs.flat").get<std::string>();
    const std::string target_name = need(outputs, "target", "outputs.target").get<std::string>();
    in.spacing_mm = need(need(fl, "channels", "channels"), "spacing_mm", "channels.spacing_mm").get<double>();
    in.sigma_min = need(need(fl, "stretch_range", "stretch_range"), "sigma_min", "stretch_range.sigma_min").get<double>();
    in.sigma_max = need(fl["stretch_range"], "sigma_max", "stretch_range.sigma_max").get<double>();
    const mesh::TriMesh flat = mesh::read_mesh((dir / flat_name).string());
    const mesh::TriMesh target = mesh::read_mesh((dir / target_name).string());
    if (flat.F.rows() != target.F.rows() || flat.V.rows() != target.V.rows() || flat.F != target.F) {
      throw_input((dir / flat_name).string() + ": faces differ from " + (dir / target_name).string() +
                  " (the flat map and the target must share vertices and faces)");
    }
    for (Index v = 0; v < flat.V.rows(); ++v) {
      if (std::abs(flat.V(v, 2)) > 1e-9 * (1 + flat.V.row(v).norm())) {
        throw_input((dir / flat_name).string() + ": vertex " + std::to_string(v + 1) + ": z = " + std::to_string(flat.V(v, 2)) +
                    " (a flat map has z = 0)");
      }
    }
    mesh::validate_target_surface(target, (dir / target_name).string());  // zero-area faces etc., by name
    in.F = flat.F;
    in.uv = flat.V.leftCols<2>();
    in.target_V = target.V;
  } catch (const Json::exception& e) {
    throw_input(src + ": " + e.what());
  }
  if (!(in.sigma_min >= 1 && in.sigma_max >= in.sigma_min)) throw_input(src + ": stretch_range: sigma_min <= sigma_max expected, both >= 1");
  const std::string out_dir = a.out.empty() ? default_out(fj) : a.out;
  if (fs::exists(out_dir) && !fs::is_directory(out_dir)) throw Error(ErrorKind::Output, out_dir + ": exists and is not a directory");

  auto progress = [&](const std::string& phase) {
    spdlog::info("{}", phase == "fields"     ? "channel fields at the vertices, refinement for the stripe frequency"
                       : phase == "stripes"  ? "stripe field (inverse iteration)"
                       : phase == "contours" ? "wall contours (zero set of the wall distance)"
                       : phase == "cleanup"  ? "clean-up of the wall curves"
                       : phase == "regions"  ? "regions; opening sealed channels"
                       : phase == "mesh"     ? "meshing the sheet"
                       : phase == "lift"     ? "lifting the sheet onto the target"
                       : phase == "equalize" ? "wall-width equalization (widths corrected from the sheet's wall area, then traced again)"
                       : phase == "checks"   ? "sheet checks"
                                             : phase);
  };
  trace::TraceResult r = trace::run_trace(in, cfg, progress);
  const trace::TraceReport& t = r.report;

  fs::create_directories(out_dir);
  OutputTransaction tx;
  auto path = [&](const char* name) { return (fs::path(out_dir) / name).string(); };
  sheet::write_layout_json(r.layout, tx.open(path("layout.json")));
  sheet::write_sheet_obj(r.sheet, tx.open(path("sheet.obj")));
  sheet::write_sheet_positions_obj(r.lifted, r.sheet, "inflatable sheet lifted onto the target (same vertices and faces as sheet.obj)",
                                   tx.open(path("lifted.obj")));
  trace::write_layout_svg(tx.open(path("layout.svg")), r.layout, r.sheet, t.gaps);
  Json j;
  j["schema_version"] = 1;
  j["stage"] = "trace";
  j["tool"] = "inflatable";
  j["tool_version"] = kVersion;
  j["units"] = "mm";
  j["spacing_mm"] = t.spacing_mm;
  j["stretch_range"] = {{"sigma_min", in.sigma_min}, {"sigma_max", in.sigma_max}};
  j["stripes"] = {{"flat_faces", t.flat_faces},
                  {"vertices", t.stripe_vertices},
                  {"faces", t.stripe_faces},
                  {"iterations", t.stripe_iterations},
                  {"eigenvalue_per_mm2", t.stripe_eigenvalue},
                  {"relative_residual", t.stripe_residual}};
  j["singularities"] = {{"direction_field", t.field_singularities}, {"stripe_forks", t.stripe_forks}};
  j["equalize"] = {{"passes", t.equalize_passes}};
  j["contours"] = {{"subdivisions", t.contour_subdivisions},
                   {"faces_refined", t.contour_faces_refined},
                   {"samples", t.contour_samples},
                   {"traced", t.contours},
                   {"closed", t.contours_closed},
                   {"dropped_short", t.contours_dropped},
                   {"dropped_along_boundary", t.contours_along_boundary},
                   {"ends_trimmed", t.ends_trimmed},
                   {"curves_with_corners_blunted", t.corners_blunted},
                   {"points_traced", t.points_before},
                   {"points_kept", t.points_after},
                   {"points_removed_near_curves", t.points_removed_near_curves},
                   {"crossing_repairs", t.crossing_repairs}};
  Json gaps = Json::array();
  for (const auto& g : t.gaps) gaps.push_back({g[0], g[1]});
  j["layout"] = {{"walls", t.walls},
                 {"wall_regions", t.wall_regions},
                 {"channels", t.channels},
                 {"loops_broken", t.loops_broken},
                 {"gaps_mm", gaps},
                 {"channels_fused", t.channels_fused}};
  j["sheet"] = {{"vertices", t.sheet_vertices},
                {"faces", t.sheet_faces},
                {"wall_faces", t.wall_faces},
                {"channels", t.sheet_channels},
                {"channels_fed", t.sheet_channels_fed},
                {"min_angle_tube_deg", t.min_angle_tube_deg},
                {"min_angle_wall_deg", t.min_angle_wall_deg},
                {"min_angle_wall_at_mm", {t.min_angle_wall_at[0], t.min_angle_wall_at[1]}},
                {"wall_area_fraction", t.wall_area_fraction},
                {"wall_fraction_asked", t.wall_fraction_asked}};
  j["wall_fraction_check"] = {{"cells", t.fraction_cells},
                              {"cells_within_10pct", t.fraction_cells_within_10pct},
                              {"max_relative_deviation", t.fraction_max_rel_dev},
                              {"mean_relative_deviation", t.fraction_mean_rel_dev},
                              {"windows", t.fraction_windows},
                              {"windows_within_10pct", t.fraction_windows_within_10pct},
                              {"window_max_relative_deviation", t.fraction_window_max_rel_dev},
                              {"window_mean_relative_deviation", t.fraction_window_mean_rel_dev}};
  j["threads"] = num_threads();
  j["timings_s"] = {{"fields_and_refinement", t.t_fields}, {"stripes", t.t_stripes}, {"equalize", t.t_equalize},
                    {"contours", t.t_contours},
                    {"cleanup", t.t_cleanup},             {"regions", t.t_regions}, {"mesh", t.t_mesh},
                    {"lift", t.t_lift},                   {"checks", t.t_checks},   {"total", total.seconds()}};
  j["config"] = cfg;
  j["inputs"] = {{"flatten", fs::absolute(fj).lexically_normal().string()}, {"config", a.config}};
  j["target"] = fs::absolute(dir / fl["outputs"]["target"].get<std::string>()).lexically_normal().string();
  j["outputs"] = {{"layout", "layout.json"}, {"sheet", "sheet.obj"}, {"lifted", "lifted.obj"}, {"svg", "layout.svg"}};
  tx.open(path("trace.json")) << j.dump(2) << "\n";
  tx.commit_all();
  spdlog::info("{}: {} walls, {} channels ({} fed), {} loops broken, {} singular points + {} stripe forks; sheet {} vertices, "
               "{} faces; {:.2f} s; wrote {}",
               src, t.walls, t.sheet_channels, t.sheet_channels_fed, t.loops_broken, t.field_singularities, t.stripe_forks,
               t.sheet_vertices, t.sheet_faces, total.seconds(), out_dir);
  const double min_angle = cfg["meshing"]["min_angle_deg"].get<double>();
  if (t.min_angle_wall_deg < min_angle - 1e-6) {
    // The wall mesher meets the bound wherever the wall polygons allow it; a sharper polygon corner (typically a
    // fusing curve that meets the sheet boundary at a glancing angle the clean-up could not trim) bounds it there
    // and in the triangles beside it.
    spdlog::warn("{}: smallest wall triangle angle {:.1f} deg (below meshing.min_angle_deg {:g}) near ({:.1f}, {:.1f}) mm "
                 "in the sheet: a wall corner about that sharp there, e.g. a fusing curve meeting the boundary at a glancing angle",
                 src, t.min_angle_wall_deg, min_angle, t.min_angle_wall_at[0], t.min_angle_wall_at[1]);
  }
  if (t.sheet_channels_fed < t.sheet_channels) {
    spdlog::warn("{}: {} of {} channels do not reach the sheet boundary (no air supply)", src,
                 t.sheet_channels - t.sheet_channels_fed, t.sheet_channels);
  }
  return 0;
}

}  // namespace

Action register_trace(CLI::App& app) {
  auto args = std::make_shared<TraceArgs>();
  CLI::App* sub = app.add_subcommand("trace", "trace wall curves from a flattening and mesh the sheet");
  sub->add_option("FLATTEN", args->flatten, "flatten.json written by inflatable flatten (or its directory)")->required(false);
  sub->add_option("--config", args->config, "config JSON (see README: trace config)");
  sub->add_option("--out", args->out, "output directory (default: the flatten directory's name with _flatten replaced by _trace, in the current directory)");
  sub->add_flag("--print-config", args->print_config, "print the fully resolved config (defaults + --config) and exit");
  return [args]() {
    if (args->flatten.empty() && !args->print_config)
      throw Error(ErrorKind::Usage, "trace: FLATTEN is required (see inflatable trace --help)");
    return run(*args);
  };
}

}  // namespace inflatable::cli
