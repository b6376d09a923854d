// `inflatable simulate LAYOUT`: inflate a drawn layout, a layout JSON or a sheet mesh.
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "inflatable/cli/commands.hpp"
#include "inflatable/core/atomic_file.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/core/version.hpp"
#include "inflatable/mesh/obj_io.hpp"
#include "inflatable/mesh/ply_writer.hpp"
#include "inflatable/sheet/layout_io.hpp"
#include "inflatable/simulate/simulate.hpp"

namespace fs = std::filesystem;

namespace inflatable::cli {

namespace {

struct SimulateArgs {
  std::string layout, config, out, fused_points, hole_points, initial, targets;
  bool print_config = false, flat_start = false;
};

bool is_trace_file(const std::string& path) {
  try {
    const Json j = read_json_file(path, false);
    return j.is_object() && j.value("stage", std::string()) == "trace";
  } catch (const Error&) {
    return false;
  }
}

std::string lower_ext(const std::string& p) {
  std::string e = fs::path(p).extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

bool obj_has_faces(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::size_t i = line.find_first_not_of(" \t");
    if (i != std::string::npos && line.compare(i, 2, "f ") == 0) return true;
  }
  return false;
}

MatX3 read_positions(const std::string& path, Index expected, const std::string& what) {
  mesh::ObjData obj = mesh::read_obj(path);
  const Index n = static_cast<Index>(obj.vertices.size());
  if (n != expected)
    throw_input(path + ": " + what + " has " + std::to_string(n) + " vertices but the sheet has " +
                std::to_string(expected) + " (it must list the sheet's vertices in the same order)");
  MatX3 P(n, 3);
  for (Index v = 0; v < n; ++v) P.row(v) = obj.vertices[v].transpose();
  return P;
}

// Area-weighted average of a per-face value at the vertices (the PLY keeps the sheet's own face order).
std::vector<float> vertex_average(const sheet::SheetMesh& m, const Eigen::VectorXd& face_values) {
  std::vector<double> sum(static_cast<std::size_t>(m.num_vertices()), 0.0), w(sum.size(), 0.0);
  for (Index f = 0; f < m.num_faces(); ++f) {
    const Vec2 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const double A = 0.5 * std::abs((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
    for (int k = 0; k < 3; ++k) {
      sum[m.F(f, k)] += A * face_values[f];
      w[m.F(f, k)] += A;
    }
  }
  std::vector<float> out(sum.size());
  for (std::size_t v = 0; v < sum.size(); ++v) out[v] = static_cast<float>(w[v] > 0 ? sum[v] / w[v] : 1.0);
  return out;
}

int run(const SimulateArgs& a) {
  Stopwatch total;
  // --- configuration ---------------------------------------------------------------------------------
  Json user = Json::object();
  if (!a.config.empty()) user = read_json_file(a.config, true);
  const Json cfg = resolve_config(simulate::default_config(), user, simulate::config_rules(),
                                  a.config.empty() ? std::string("built-in defaults") : a.config);
  if (a.print_config) {
    std::cout << cfg.dump(2) << "\n";
    return 0;
  }
  // --- input ------------------------------------------------------------------------------------------
  if (!fs::exists(a.layout)) throw_input(a.layout + ": cannot open file (no such file)");
  simulate::SimulateInput in;
  in.layout_path = a.layout;
  const std::string ext = lower_ext(a.layout);
  if (ext == ".obj") {
    if (obj_has_faces(a.layout)) {
      if (!a.fused_points.empty() || !a.hole_points.empty())
        throw Error(ErrorKind::Usage, a.layout + ": --fused-points/--hole-points apply to curve drawings, not to a sheet mesh");
      in.mesh = sheet::read_sheet_obj(a.layout);
      in.has_mesh = true;
    } else {
      in.layout = sheet::read_curve_drawing(a.layout, a.fused_points, a.hole_points);
    }
  } else if (ext == ".json" && is_trace_file(a.layout)) {
    // A trace stage file: its sheet mesh, started from the sheet lifted onto the target.
    if (!a.fused_points.empty() || !a.hole_points.empty())
      throw Error(ErrorKind::Usage, a.layout + ": a trace file carries its own sheet; drop --fused-points/--hole-points");
    const Json tj = read_json_file(a.layout, false);
    const fs::path dir = fs::path(a.layout).parent_path();
    std::string sheet_name = "sheet.obj", lifted_name = "lifted.obj";
    if (tj.contains("outputs") && tj["outputs"].is_object()) {
      sheet_name = tj["outputs"].value("sheet", sheet_name);
      lifted_name = tj["outputs"].value("lifted", lifted_name);
    }
    in.mesh = sheet::read_sheet_obj((dir / sheet_name).string());
    in.has_mesh = true;
    if (a.initial.empty() && !a.flat_start) {
      in.initial_positions = read_positions((dir / lifted_name).string(), in.mesh.num_vertices(), "lifted sheet");
      in.has_initial = true;
    }
  } else if (ext == ".json") {
    if (!a.fused_points.empty() || !a.hole_points.empty())
      throw Error(ErrorKind::Usage, a.layout + ": a layout JSON carries its own seeds; drop --fused-points/--hole-points");
    in.layout = sheet::read_layout_json(a.layout);
  } else {
    throw_input(a.layout + ": unknown layout format '" + ext +
                "' (expected .obj curve drawing or sheet mesh, or .json layout)");
  }
  if (!a.initial.empty() && !in.has_mesh)
    throw Error(ErrorKind::Usage, "--initial needs a sheet mesh input (sheet.obj), whose vertices it lists");
  if (!a.targets.empty() && !in.has_mesh)
    throw Error(ErrorKind::Usage, "--attraction-targets needs a sheet mesh input (sheet.obj), whose vertices it lists");
  if (a.flat_start && !a.initial.empty()) throw Error(ErrorKind::Usage, "--flat-start and --initial exclude each other");
  if (in.has_mesh && !a.initial.empty()) {
    in.initial_positions = read_positions(a.initial, in.mesh.num_vertices(), "initial positions");
    in.has_initial = true;
  }
  if (in.has_mesh && !a.targets.empty()) {
    in.attraction_targets = read_positions(a.targets, in.mesh.num_vertices(), "attraction targets");
    in.has_targets = true;
  }
  const std::string out_dir = a.out.empty() ? fs::path(a.layout).stem().string() + "_simulate" : a.out;
  if (fs::exists(out_dir) && !fs::is_directory(out_dir))
    throw Error(ErrorKind::Output, out_dir + ": exists and is not a directory");

  // --- solve --------------------------------------------------------------------------------------------
  auto progress = [&](const solve::NewtonIteration& it) {
    spdlog::info("newton {:4d}  energy {: .10e}  |g| {:.3e}  tau {:.1e}  step {:.3e}{}{}{}", it.iteration, it.energy,
                 it.grad_norm, it.tau, it.step_length, it.projected_fallback ? "  (projected fallback)" : "",
                 it.gradient_descent ? "  (gradient descent)" : "", it.krylov ? "  (krylov)" : "");
  };
  simulate::SimulateResult r = simulate::run_simulate(in, cfg, progress);
  const bool converged = r.report.status == solve::NewtonStatus::Converged;

  // --- outputs ----------------------------------------------------------------------------------------
  const sheet::InflatableSheet& sheet = *r.sheet;
  const MatX3 top = sheet.positions(r.x, 0), bot = sheet.positions(r.x, 1);
  MatX2 s_top, s_bot;
  std::vector<int> st_top, st_bot;
  sheet.face_stretches(r.x, 0, s_top, st_top);
  sheet.face_stretches(r.x, 1, s_bot, st_bot);
  double max_stretch = 0;
  Index tense = 0;
  for (Index f = 0; f < r.mesh.num_faces(); ++f) {
    max_stretch = std::max({max_stretch, s_top(f, 0), s_bot(f, 0)});
    tense += (st_top[f] == 2) + (st_bot[f] == 2);
  }

  fs::create_directories(out_dir);
  OutputTransaction tx;
  const std::string p_json = (fs::path(out_dir) / "simulate.json").string();
  const std::string p_sheet = (fs::path(out_dir) / "sheet.obj").string();
  const std::string p_top = (fs::path(out_dir) / "deployed.obj").string();
  const std::string p_bot = (fs::path(out_dir) / "deployed_bottom.obj").string();
  const std::string p_ply = (fs::path(out_dir) / "deployed.ply").string();
  sheet::write_sheet_obj(r.mesh, tx.open(p_sheet));
  sheet::write_sheet_positions_obj(top, r.mesh, "inflatable deployed top sheet (same vertices and faces as sheet.obj)", tx.open(p_top));
  sheet::write_sheet_positions_obj(bot, r.mesh, "inflatable deployed bottom sheet (same vertices and faces as sheet.obj)", tx.open(p_bot));
  {
    const Index n = r.mesh.num_vertices(), m = r.mesh.num_faces();
    MatX3 V(2 * n, 3);
    V.topRows(n) = top;
    V.bottomRows(n) = bot;
    MatX3i F(2 * m, 3);
    for (Index f = 0; f < m; ++f) {
      F.row(f) = r.mesh.F.row(f);
      F(m + f, 0) = static_cast<int>(n) + r.mesh.F(f, 0);  // bottom: reversed orientation (outward normal)
      F(m + f, 1) = static_cast<int>(n) + r.mesh.F(f, 2);
      F(m + f, 2) = static_cast<int>(n) + r.mesh.F(f, 1);
    }
    mesh::PlyField sheet_id{"sheet", std::vector<float>(2 * n, 0.f), true};
    mesh::PlyField fused{"fused", std::vector<float>(2 * n, 0.f), true};
    mesh::PlyField sig0{"sigma0", {}, false}, sig1{"sigma1", {}, false};
    auto s0t = vertex_average(r.mesh, s_top.col(0)), s1t = vertex_average(r.mesh, s_top.col(1));
    auto s0b = vertex_average(r.mesh, s_bot.col(0)), s1b = vertex_average(r.mesh, s_bot.col(1));
    sig0.values = s0t;
    sig0.values.insert(sig0.values.end(), s0b.begin(), s0b.end());
    sig1.values = s1t;
    sig1.values.insert(sig1.values.end(), s1b.begin(), s1b.end());
    for (Index v = 0; v < n; ++v) {
      sheet_id.values[n + v] = 1.f;
      fused.values[v] = fused.values[n + v] = r.mesh.fused[v] ? 1.f : 0.f;
    }
    mesh::PlyField fwall{"wall", std::vector<float>(2 * m, 0.f), true};
    mesh::PlyField fstate{"tension_state", std::vector<float>(2 * m, 0.f), true};
    for (Index f = 0; f < m; ++f) {
      fwall.values[f] = fwall.values[m + f] = sheet.is_wall_face(f) ? 1.f : 0.f;
      fstate.values[f] = static_cast<float>(st_top[f]);
      fstate.values[m + f] = static_cast<float>(st_bot[f]);
    }
    mesh::write_ply_binary(tx.open(p_ply, true), V, F, {sheet_id, fused, sig0, sig1}, {fwall, fstate},
                           "inflatable deployed sheets (top: sheet 0, bottom: sheet 1); units: mm");
  }
  Json j;
  j["schema_version"] = 1;
  j["stage"] = "simulate";
  j["tool"] = "inflatable";
  j["tool_version"] = kVersion;
  j["units"] = "mm";
  j["status"] = solve::to_string(r.report.status);
  j["converged"] = converged;
  j["hessian_positive_definite"] = r.report.hessian_pd;
  j["sim_dof"] = r.sim_dof;
  j["fixed_vars"] = r.fixed_vars;
  j["newton"] = {{"iterations", r.report.iterations},
                 {"grad_norm", r.report.grad_norm},
                 {"energy_nondimensional", r.report.energy},
                 {"shifted_iterations", r.report.shifted_iterations},
                 {"projected_fallback_iterations", r.report.fallback_iterations},
                 {"stall_shifted_iterations", r.report.stall_shifted_iterations},
                 {"factorizations", r.report.factorizations},
                 {"krylov_steps", r.report.krylov_steps},
                 {"krylov_iterations", r.report.krylov_iterations},
                 {"backtracks", r.report.backtracks},
                 {"gradient_descent_steps", r.report.gd_steps},
                 {"last_tau", r.report.last_tau},
                 {"factor_nnz", r.report.factor_nnz},
                 {"factor_split_separator", r.report.split_separator},
                 {"factor_single_precision_halves", r.report.single_precision_halves},
                 {"double_precision_retries", r.report.double_precision_retries}};
  {
    Json h = {{"energy", Json::array()}, {"grad_norm", Json::array()}, {"tau", Json::array()}, {"alpha", Json::array()},
              {"step_max_mm", Json::array()}, {"projected_fallback", Json::array()}, {"krylov", Json::array()}};
    for (const auto& it : r.report.history) {
      h["step_max_mm"].push_back(it.step_max * r.length_scale_mm);
      h["energy"].push_back(it.energy);
      h["grad_norm"].push_back(it.grad_norm);
      h["tau"].push_back(it.tau);
      h["alpha"].push_back(it.alpha);
      h["projected_fallback"].push_back(it.projected_fallback);
      h["krylov"].push_back(it.krylov);
    }
    j["newton"]["history"] = h;
  }
  {
    Json lv = Json::array();
    double t_levels = 0;
    for (const auto& l : r.levels) {
      lv.push_back({{"sim_dof", l.sim_dof},
                    {"max_triangle_area_mm2", l.max_triangle_area_mm2},
                    {"edges_per_channel", l.edges_per_channel},
                    {"status", solve::to_string(l.status)},
                    {"iterations", l.iterations},
                    {"factorizations", l.factorizations},
                    {"seconds", l.t_total}});
      t_levels += l.t_total;
    }
    j["multilevel"] = {{"coarse_levels", lv}, {"coarse_seconds", t_levels}, {"fine_prepared_ahead", r.prepared_ahead},
                       {"fine_prepare_seconds", r.t_prepared_ahead}, {"fine_prepare_wait_seconds", r.t_prepare_wait}};
  }
  j["energy_terms_nmm"] = {{"membrane", r.terms.membrane},
                           {"pressure", r.terms.pressure},
                           {"attraction", r.terms.attraction},
                           {"bending", r.terms.bending},
                           {"total", r.terms.total()}};
  j["enclosed_volume_mm3"] = r.volume_mm3;
  j["max_principal_stretch"] = max_stretch;
  j["fully_tense_fraction"] = double(tense) / double(2 * r.mesh.num_faces());
  j["mesh"] = {{"vertices", r.mesh.num_vertices()},
               {"faces", r.mesh.num_faces()},
               {"wall_faces", sheet.num_wall_faces()},
               {"boundary_loops", sheet.boundary_loops().size()}};
  j["pinned_vertices"] = r.pinned_vertices;
  j["channel_width_mm"] = r.channel_width_mm;
  j["bending_stiffness_nmm"] = r.physics.bending_stiffness;
  j["threads"] = num_threads();
  j["openmp_runtime"] = openmp_runtime();
  j["timings_s"] = {{"mesh", r.t_mesh},
                    {"setup", r.t_setup},
                    {"solve", r.t_solve},
                    {"newton_energy", r.report.t_energy},
                    {"newton_gradient", r.report.t_gradient},
                    {"newton_hessian_assembly", r.report.t_hessian},
                    {"newton_symbolic_analysis", r.report.t_analyze},
                    {"newton_factorization", r.report.t_factorize},
                    {"newton_back_substitution", r.report.t_solve},
                    {"newton_krylov", r.report.t_krylov},
                    {"total", total.seconds()}};
  j["config"] = cfg;
  j["inputs"] = {{"layout", a.layout},       {"config", a.config},        {"fused_points", a.fused_points},
                 {"hole_points", a.hole_points}, {"initial", a.initial}, {"attraction_targets", a.targets}};
  j["outputs"] = {{"sheet", "sheet.obj"},
                  {"deployed", "deployed.obj"},
                  {"deployed_bottom", "deployed_bottom.obj"},
                  {"deployed_ply", "deployed.ply"}};
  tx.open(p_json) << j.dump(2) << "\n";
  tx.commit_all();
  spdlog::info("{}: {} after {} Newton iterations (|g| = {:.2e}), volume {:.6g} mm^3, {:.2f} s; wrote {}",
               a.layout, solve::to_string(r.report.status), r.report.iterations, r.report.grad_norm, r.volume_mm3,
               total.seconds(), out_dir);
  if (!converged) {
    throw Error(ErrorKind::Solver, a.layout + ": equilibrium not reached (" + solve::to_string(r.report.status) +
                                       " after " + std::to_string(r.report.iterations) +
                                       " iterations); the last iterate was written to " + out_dir);
  }
  return 0;
}

}  // namespace

Action register_simulate(CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* sub = app.add_subcommand("simulate", "inflate a layout and write its equilibrium shape");
  sub->add_option("LAYOUT", args->layout,
                  "curve drawing (.obj polylines), layout (.json), sheet mesh (.obj with groups wall/tube) or trace.json "
                  "(its sheet, started on the target)")
      ->required(false);
  sub->add_option("--config", args->config, "config JSON (see README: simulate config)");
  sub->add_option("--out", args->out, "output directory (default: <LAYOUT stem>_simulate)");
  sub->add_option("--fused-points", args->fused_points, "curve drawing: file with one 'x y' point inside each fused region");
  sub->add_option("--hole-points", args->hole_points, "curve drawing: file with one 'x y' point inside each hole");
  sub->add_option("--initial", args->initial, "sheet mesh input: OBJ with the start position of every sheet vertex");
  sub->add_option("--attraction-targets", args->targets,
                  "sheet mesh input: OBJ with the attraction target of every sheet vertex (wall vertices are attracted)");
  sub->add_flag("--flat-start", args->flat_start, "trace.json input: start from the flat sheet instead of the lifted one");
  sub->add_flag("--print-config", args->print_config, "print the fully resolved config (defaults + --config) and exit");
  return [args]() {
    if (args->layout.empty() && !args->print_config)
      throw Error(ErrorKind::Usage, "simulate: LAYOUT is required (see inflatable simulate --help)");
    return run(*args);
  };
}

}  // namespace inflatable::cli
