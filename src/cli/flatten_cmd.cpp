// `inflatable flatten TARGET`: map a target surface to the plane within the channels' admissible stretch.
#include <filesystem>
#include <iomanip>
#include <iostream>

#include "inflatable/cli/commands.hpp"
#include "inflatable/core/atomic_file.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/core/version.hpp"
#include "inflatable/flatten/flatten.hpp"
#include "inflatable/flatten/flatten_svg.hpp"
#include "inflatable/mesh/mesh_io.hpp"
#include "inflatable/mesh/mesh_validation.hpp"
#include "inflatable/mesh/ply_writer.hpp"

namespace fs = std::filesystem;

namespace inflatable::cli {

namespace {

struct FlattenArgs {
  std::string target, config, out;
  double size_mm = -1;
  int subdivide = -1;
  bool print_config = false;
};

void write_obj_mesh(std::ostream& o, const MatX3& V, const MatX3i& F, const std::string& header) {
  o << "# " << header << "\n# units: mm\n" << std::setprecision(17);
  for (Index v = 0; v < V.rows(); ++v) o << "v " << V(v, 0) << ' ' << V(v, 1) << ' ' << V(v, 2) << '\n';
  for (Index f = 0; f < F.rows(); ++f) o << "f " << F(f, 0) + 1 << ' ' << F(f, 1) + 1 << ' ' << F(f, 2) + 1 << '\n';
}

Json newton_json(const solve::NewtonReport& r) {
  return {{"status", solve::to_string(r.status)},
          {"iterations", r.iterations},
          {"energy", r.energy},
          {"grad_norm", r.grad_norm},
          {"hessian_positive_definite", r.hessian_pd},
          {"converged_on", r.status == solve::NewtonStatus::Converged ? (r.converged_on_energy ? "energy" : "gradient") : ""},
          {"shifted_iterations", r.shifted_iterations},
          {"factorizations", r.factorizations},
          {"backtracks", r.backtracks},
          {"gradient_descent_steps", r.gd_steps},
          {"factor_nnz", r.factor_nnz},
          {"factor_split_separator", r.split_separator},
          {"factor_single_precision_halves", r.single_precision_halves},
          {"double_precision_retries", r.double_precision_retries},
          {"timings_s",
           {{"energy", r.t_energy},
            {"gradient", r.t_gradient},
            {"hessian_assembly", r.t_hessian},
            {"symbolic_analysis", r.t_analyze},
            {"factorization", r.t_factorize},
            {"back_substitution", r.t_solve},
            {"total", r.t_total}}}};
}

int run(const FlattenArgs& a) {
  Stopwatch total;
  Json user = Json::object();
  if (!a.config.empty()) user = read_json_file(a.config, true);
  if (a.size_mm >= 0) user["target"]["size_mm"] = a.size_mm;
  if (a.subdivide >= 0) user["target"]["subdivide"] = a.subdivide;
  const Json cfg = resolve_config(flatten::default_config(), user, flatten::config_rules(),
                                  a.config.empty() ? std::string("built-in defaults") : a.config);
  flatten::check_config(cfg, a.config.empty() ? std::string("built-in defaults") : a.config);
  if (a.print_config) {
    std::cout << cfg.dump(2) << "\n";
    return 0;
  }
  Stopwatch read_clock;
  const mesh::TriMesh target = mesh::read_mesh(a.target);
  mesh::validate_target_surface(target, a.target);
  const double t_read = read_clock.seconds();
  spdlog::info("{}: {}", a.target, mesh::describe(mesh::surface_report(target)));
  const std::string out_dir = a.out.empty() ? fs::path(a.target).stem().string() + "_flatten" : a.out;
  if (fs::exists(out_dir) && !fs::is_directory(out_dir))
    throw Error(ErrorKind::Output, out_dir + ": exists and is not a directory");

  auto progress = [&](const std::string& phase, int round, const solve::NewtonIteration* it) {
    if (phase == "newton" && it != nullptr) {
      spdlog::debug("round {} newton {:4d}  energy {: .10e}  |g| {:.3e}  tau {:.1e}  step {:.3e}", round + 1,
                    it->iteration, it->energy, it->grad_norm, it->tau, it->step_length);
      if (it->iteration > 0 && it->iteration % 100 == 0)
        spdlog::info("round {}: Newton iteration {}, |g| = {:.2e}", round + 1, it->iteration, it->grad_norm);
    } else if (phase == "round") {
      spdlog::info("round {}: Newton on the regularized energy", round + 1);
    } else {
      spdlog::info("{}", phase == "curvature"      ? "shape operator (quadric fits)"
                         : phase == "stencil"      ? "dual-mesh stencil"
                         : phase == "lscm"         ? "initial map: LSCM"
                         : phase == "local_global" ? "initial map: local-global iterations"
                         : phase == "subdivide"    ? "Loop subdivision of the target"
                                                   : phase);
    }
  };
  flatten::FlattenResult r = flatten::run_flatten(target.V, target.F, a.target, cfg, progress);
  const flatten::Feasibility& fe = r.feasibility;

  fs::create_directories(out_dir);
  OutputTransaction tx;
  auto path = [&](const char* name) { return (fs::path(out_dir) / name).string(); };
  MatX3 flat = MatX3::Zero(r.uv.rows(), 3);
  flat.leftCols<2>() = r.uv;
  write_obj_mesh(tx.open(path("flat.obj")), flat, r.F, "inflatable flat map (u, v, 0); same vertices and faces as target.obj");
  write_obj_mesh(tx.open(path("target.obj")), r.V, r.F, "inflatable target, scaled");
  {
    const Index m = r.F.rows();
    mesh::PlyField s0{"sigma0", std::vector<float>(m)}, s1{"sigma1", std::vector<float>(m)},
        ang{"channel_angle_deg", std::vector<float>(m)}, inr{"in_range", std::vector<float>(m), true};
    const double margin = cfg["report"]["range_margin"].get<double>();
    for (Index f = 0; f < m; ++f) {
      s0.values[f] = static_cast<float>(r.sigma0[f]);
      s1.values[f] = static_cast<float>(r.sigma1[f]);
      ang.values[f] = static_cast<float>(r.angle[f] * 180.0 / M_PI);
      inr.values[f] = r.sigma0[f] >= r.range.sigma_min - margin && r.sigma0[f] <= r.range.sigma_max + margin ? 1.f : 0.f;
    }
    mesh::write_ply_binary(tx.open(path("fields.ply"), true), flat, r.F, {}, {s0, s1, ang, inr},
                           "inflatable flatten fields on the flat map: sigma0, sigma1, channel direction; units: mm");
  }
  flatten::write_flatten_svg(tx.open(path("flatten.svg")), r.uv, r.F, r.sigma0, r.angle, r.range, r.channels.spacing_mm);

  Json j;
  j["schema_version"] = 1;
  j["stage"] = "flatten";
  j["tool"] = "inflatable";
  j["tool_version"] = kVersion;
  j["units"] = "mm";
  j["target"] = {{"vertices", r.V.rows()},
                 {"faces", r.F.rows()},
                 {"scale", r.scale},
                 {"surface_area_mm2", r.surface_area_mm2},
                 {"boundary_loops", r.boundary_loops},
                 {"bbox_mm", {r.V.col(0).maxCoeff() - r.V.col(0).minCoeff(), r.V.col(1).maxCoeff() - r.V.col(1).minCoeff(),
                              r.V.col(2).maxCoeff() - r.V.col(2).minCoeff()}}};
  j["channels"] = {{"spacing_mm", r.channels.spacing_mm},
                   {"min_seam_mm", r.channels.min_seam_mm},
                   {"wall_fraction_min", r.range.wall_fraction_min},
                   {"wall_fraction_max", r.range.wall_fraction_max},
                   {"seam_limited", r.range.seam_limited},
                   {"wall_width_min_mm", r.range.wall_fraction_min * r.channels.spacing_mm},
                   {"wall_width_max_mm", r.range.wall_fraction_max * r.channels.spacing_mm}};
  j["stretch_range"] = {{"sigma_min", r.range.sigma_min}, {"sigma_max", r.range.sigma_max}};
  j["stencil"] = {{"type", r.stencil}, {"pairs", r.stencil_pairs}};
  j["local_global"] = {{"iterations", r.local_global.iterations},
                       {"energy", r.local_global.energy},
                       {"relative_change", r.local_global.relative_change},
                       {"seconds", r.local_global.seconds}};
  Json rounds = Json::array();
  for (const auto& rr : r.rounds)
    rounds.push_back({{"level", rr.level},
                      {"weights", {{"stretch", rr.weights.stretch}, {"direction", rr.weights.direction}, {"bending", rr.weights.bending}}},
                      {"energy", {{"fit", rr.terms.fit}, {"stretch", rr.terms.stretch}, {"direction", rr.terms.direction},
                                  {"bending", rr.terms.bending}, {"total", rr.terms.total()}}},
                      {"newton", newton_json(rr.newton)}});
  j["rounds"] = rounds;
  j["feasibility"] = {{"in_range_fraction", fe.in_range_fraction},
                      {"strict_in_range_fraction", fe.strict_in_range_fraction},
                      {"above_range_fraction", fe.above_range_fraction},
                      {"below_range_fraction", fe.below_range_fraction},
                      {"range_margin", cfg["report"]["range_margin"]},
                      {"sigma1_ok_fraction", fe.sigma1_ok_fraction},
                      {"sigma1_tolerance", cfg["report"]["sigma1_tolerance"]},
                      {"mean_abs_sigma1_deviation", fe.mean_abs_sigma1_dev},
                      {"max_abs_sigma1_deviation", fe.max_abs_sigma1_dev},
                      {"sigma0_min", fe.s0_min},
                      {"sigma0_mean", fe.s0_mean},
                      {"sigma0_max", fe.s0_max},
                      {"mean_direction_change_deg", fe.mean_direction_change_deg},
                      {"interior_singularities", fe.interior_singularities},
                      {"inverted_faces", fe.inverted_faces}};
  int newton_total = 0;
  for (const auto& rr : r.rounds) newton_total += rr.newton.iterations;
  j["threads"] = num_threads();
  j["timings_s"] = {{"read_and_check", t_read},
                    {"setup_curvature_stencil", r.setup_seconds},
                    {"lscm", r.lscm_seconds},
                    {"local_global", r.local_global.seconds},
                    {"newton", r.newton_seconds},
                    {"total", total.seconds()}};
  j["newton_iterations_total"] = newton_total;
  j["config"] = cfg;
  j["inputs"] = {{"target", a.target}, {"config", a.config}};
  j["outputs"] = {{"flat", "flat.obj"}, {"target", "target.obj"}, {"fields", "fields.ply"}, {"svg", "flatten.svg"}};
  tx.open(path("flatten.json")) << j.dump(2) << "\n";
  tx.commit_all();

  spdlog::info("stretch range [{:.5f}, {:.5f}] (walls {:.1f}-{:.1f} % of the {:.4g} mm spacing)", r.range.sigma_min,
               r.range.sigma_max, 100 * r.range.wall_fraction_min, 100 * r.range.wall_fraction_max, r.channels.spacing_mm);
  spdlog::info("feasibility: sigma_0 in range (+-{}) on {:.2f} % of the area ({:.2f} % strictly), above {:.2f} %, below {:.2f} %",
               cfg["report"]["range_margin"].get<double>(), 100 * fe.in_range_fraction, 100 * fe.strict_in_range_fraction,
               100 * fe.above_range_fraction, 100 * fe.below_range_fraction);
  spdlog::info("feasibility: mean |sigma_1 - 1| = {:.5f} (max {:.4f}), mean direction change {:.2f} deg, {} interior singularities",
               fe.mean_abs_sigma1_dev, fe.max_abs_sigma1_dev, fe.mean_direction_change_deg, fe.interior_singularities);
  if (fe.above_range_fraction > 0.01)
    spdlog::warn("{}: {:.1f} % of the area needs more stretch than channels can realise (sigma_0 up to {:.4f} > {:.4f}): "
                 "the target exceeds the bound there (paper Fig. 12)",
                 a.target, 100 * fe.above_range_fraction, fe.s0_max, r.range.sigma_max);
  if (fe.below_range_fraction > 0.01)
    spdlog::warn("{}: {:.1f} % of the area has less stretch than the widest walls allow (sigma_0 down to {:.4f} < {:.4f})",
                 a.target, 100 * fe.below_range_fraction, fe.s0_min, r.range.sigma_min);
  for (std::size_t k = 0; k < r.rounds.size(); ++k)
    if (r.rounds[k].newton.status != solve::NewtonStatus::Converged)
      spdlog::warn("round {}: Newton stopped with {} after {} iterations (|g| = {:.2e})", k + 1,
                   solve::to_string(r.rounds[k].newton.status), r.rounds[k].newton.iterations, r.rounds[k].newton.grad_norm);
  spdlog::info("{}: flattened in {:.2f} s ({} Newton iterations over {} rounds); wrote {}", a.target, total.seconds(),
               newton_total, r.rounds.size(), out_dir);
  return 0;
}

}  // namespace

Action register_flatten(CLI::App& app) {
  auto args = std::make_shared<FlattenArgs>();
  CLI::App* sub = app.add_subcommand("flatten", "map a target surface to the plane within the stretch channels can realise");
  sub->add_option("TARGET", args->target, "target surface: triangle mesh (.obj .off .ply .stl .msh)");
  sub->add_option("--config", args->config, "config JSON (see README: flatten config)");
  sub->add_option("--size-mm", args->size_mm, "scale the target so its largest bounding-box side is this many mm")
      ->check(CLI::PositiveNumber);
  sub->add_option("--subdivide", args->subdivide, "Loop-subdivide the target this many times first (0-4)")
      ->check(CLI::Range(0, 4));
  sub->add_option("--out", args->out, "output directory (default: <TARGET stem>_flatten)");
  sub->add_flag("--print-config", args->print_config, "print the fully resolved config (defaults + --config) and exit");
  return [args]() {
    if (args->target.empty() && !args->print_config)
      throw Error(ErrorKind::Usage, "flatten: TARGET is required (see inflatable flatten --help)");
    return run(*args);
  };
}

}  // namespace inflatable::cli
