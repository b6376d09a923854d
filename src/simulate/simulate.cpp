#include "inflatable/simulate/simulate.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <optional>
#include <random>
#include <thread>

#include <omp.h>

#include <Eigen/Geometry>

#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/geometry/triangle_locator.hpp"
#include "inflatable/sheet/mesher.hpp"
#include "inflatable/simulate/inflation_problem.hpp"

namespace inflatable::simulate {

using T = ConfigRule::Type;

const Json& default_config() {
  static const Json d = Json::parse(R"({
    "physics": {
      "youngs_modulus_mpa": 300.0,
      "thickness_mm": 0.075,
      "pressure_mpa": 0.025,
      "tension_field": true,
      "wall_tension_field": false,
      "compression_stiffness": 1e-4,
      "hinge_stabilization": 0.05,
      "film_bending": false,
      "relaxed_stiffness_eps": 1e-9
    },
    "mesh": {
      "max_triangle_area_mm2": 0.0,
      "auto_edges_per_channel": 6,
      "min_angle_deg": 20.0,
      "wall_interior_vertices": false,
      "wall_min_angle": false,
      "spurious_edge_min_rel_length": 0.3
    },
    "boundary": { "mode": "free", "loops": [] },
    "start": { "shape": "dome", "dome_height": 0.05, "perturbation": 1e-3, "seed": 1 },
    "attraction": { "weight": 0.0 },
    "multilevel": { "max_levels": 3, "min_dof": 30000, "min_edges_per_channel": 3.0, "max_edges_per_channel": 10.0, "area_factor": 4.0, "coarse_grad_tol": 1e-6 },
    "newton": { "max_iterations": 1000, "grad_tol": 1e-9, "beta": 1e-4, "shift_carry_min": 1e-6, "krylov_max_iterations": 8, "max_backtracks": 25, "ordering": "metis", "projection": "adaptive", "blas_threads": 0, "split_factorization": true, "factor_precision": "mixed" }
  })");
  return d;
}

const std::vector<ConfigRule>& config_rules() {
  static const std::vector<ConfigRule> r = {
      {"/physics/youngs_modulus_mpa", T::Number, 0, 1e7, true, {}, "Young's modulus E of the film (MPa)"},
      {"/physics/thickness_mm", T::Number, 0, 100, true, {}, "film thickness h (mm); membrane stiffness k = E h / 6"},
      {"/physics/pressure_mpa", T::Number, 0, 100, true, {}, "inflation pressure p (MPa; 0.025 MPa = 0.25 bar)"},
      {"/physics/tension_field", T::Boolean, 0, 0, false, {}, "tension-field relaxation (film wrinkles instead of resisting compression)"},
      {"/physics/wall_tension_field", T::Boolean, 0, 0, false, {}, "tension-field relaxation in the fused walls too (false: walls resist compression)"},
      {"/physics/hinge_stabilization", T::Number, 0, 1e3, false, {}, "bending stiffness that removes the membrane's zero-energy fold modes, as D = value x p r^3 (r = typical channel width / pi); 0 = pure membrane"},
      {"/physics/film_bending", T::Boolean, 0, 0, false, {}, "add the film's own bending stiffness E h^3 / 9"},
      {"/physics/compression_stiffness", T::Number, 0, 1, false, {}, "real stiffness against compression of the tension-field film, relative to k (keeps wrinkled regions determinate and triangles from collapsing); 0 = pure tension field"},
      {"/physics/relaxed_stiffness_eps", T::Number, 0, 1, false, {}, "Hessian-only stiffness of slack/wrinkled directions, relative to k"},
      {"/mesh/max_triangle_area_mm2", T::Number, 0, 1e12, false, {}, "largest tube triangle (mm^2); 0 = sheet bounding-box area / 5000"},
      {"/mesh/auto_edges_per_channel", T::Integer, 1, 1000, false, {}, "automatic triangle size: about this many edges across a typical channel (estimated as 2 x sheet area / curve length)"},
      {"/mesh/min_angle_deg", T::Number, 0, 33, false, {}, "minimum triangle angle in the tubes (degrees)"},
      {"/mesh/wall_interior_vertices", T::Boolean, 0, 0, false, {}, "allow vertices inside walls (default: walls are meshed from their outline only)"},
      {"/mesh/wall_min_angle", T::Boolean, 0, 0, false, {}, "refine walls for the angle bound too (interior wall vertices only where thin walls need them)"},
      {"/mesh/spurious_edge_min_rel_length", T::Number, 0, 10, false, {}, "tube edges joining two wall vertices longer than this x mean edge length are split"},
      {"/boundary/mode", T::String, 0, 0, false, {"free", "fixed_boundary", "fixed_outer", "fixed_loops"}, "boundary conditions"},
      {"/boundary/loops", T::IntegerArray, 0, 1e9, false, {}, "for fixed_loops: boundary loop indices (0 = outer, others by decreasing length)"},
      {"/start/shape", T::String, 0, 0, false, {"dome", "flat"}, "start shape: a low dome (breaks the up/down symmetry of the whole sheet at once) or flat"},
      {"/start/dome_height", T::Number, 0, 1, false, {}, "dome height relative to the sheet's bounding-box diagonal (shape dome)"},
      {"/start/perturbation", T::Number, 0, 1, false, {}, "amplitude of the seeded start perturbation, relative to the sheet's bounding-box diagonal"},
      {"/start/seed", T::Integer, 0, 4294967295.0, false, {}, "seed of the start perturbation"},
      {"/attraction/weight", T::Number, 0, 1e12, false, {}, "target attraction weight (nondimensional, ALGORITHMS.md 1.6); needs --attraction-targets"},
      {"/multilevel/max_levels", T::Integer, 0, 10, false, {}, "coarse levels solved first, coarsest first, each starting the next finer one (0 = off)"},
      {"/multilevel/min_dof", T::Integer, 0, 1e12, false, {}, "use coarse levels only when the sheet has at least this many simulation DoF"},
      {"/multilevel/min_edges_per_channel", T::Number, 1, 1000, false, {}, "coarse levels keep at least about this many triangle edges across a typical channel"},
      {"/multilevel/max_edges_per_channel", T::Number, 1, 1000, false, {}, "coarse levels with more than about this many triangle edges across a typical channel are skipped (such a start does not shorten the fine level)"},
      {"/multilevel/area_factor", T::Number, 1.5, 100, false, {}, "largest-triangle area ratio between consecutive levels"},
      {"/multilevel/coarse_grad_tol", T::Number, 0, 1, true, {}, "convergence tolerance of the coarse levels (nondimensional gradient norm)"},
      {"/newton/max_iterations", T::Integer, 1, 1e9, false, {}, "Newton iteration limit"},
      {"/newton/grad_tol", T::Number, 0, 1, true, {}, "convergence tolerance on the nondimensional gradient norm"},
      {"/newton/beta", T::Number, 0, 1, true, {}, "initial relative Hessian shift"},
      {"/newton/shift_carry_min", T::Number, 0, 1, false, {}, "in the projected phase, after a shifted iteration the next shift search starts at half that shift while it lies between this and 1e-3 (relative); 0 = always unshifted first"},
      {"/newton/krylov_max_iterations", T::Integer, 0, 1000, false, {}, "near the end of a solve, directions by conjugate gradients preconditioned with the previous factorization, at most this many iterations (0 = every iteration factorizes)"},
      {"/newton/projection", T::String, 0, 0, false, {"adaptive", "always", "off"}, "per-element PSD projection of the membrane and bending Hessians: adaptive = projected until 15 positive-definite iterations in a row, then exact (back on after 5 indefinite ones)"},
      {"/newton/ordering", T::String, 0, 0, false, {"metis", "nesdis", "amd", "auto"}, "fill-reducing ordering of the CHOLMOD factorization"},
      {"/newton/blas_threads", T::Integer, 0, 256, false, {}, "threads of the CHOLMOD factorization and its BLAS (and of a split factorization's dense part), at most one per core; 0 = automatic (the OpenMP threads, see --threads, when a factorization needs at least 1e10 flops, about 150 000 DoF, else 1; a split factorization's dense part always on the OpenMP threads)"},
      {"/newton/split_factorization", T::Boolean, 0, 0, false, {}, "split the factorization in two halves of the elimination tree, factorized at the same time on two threads or one after the other on one; its factor has the same bits on any thread count (from 4000 unknowns, when it pays on two cores; needs blas_threads != 1)"},
      {"/newton/factor_precision", T::String, 0, 0, false, {"mixed", "double"}, "precision of the split factorization's two halves: mixed computes and stores them in single precision (twice as fast, half the memory; each Newton direction exact to about 1e-7 times the Hessian's condition number, the gradient and the convergence test always exact), double as CHOLMOD does; an unsplit factorization and the dense separator part are always in double precision"},
      {"/newton/max_backtracks", T::Integer, 1, 200, false, {}, "line-search halvings before the gradient-descent fallback"},
  };
  return r;
}

std::vector<Index> boundary_fixed_vars(const sheet::InflatableSheet& sheet, const std::string& mode,
                                       const std::vector<int>& loops, std::vector<int>& pins) {
  std::vector<Index> fixed;
  pins.clear();
  const auto& bl = sheet.boundary_loops();
  auto fix_loop = [&](std::size_t li) {
    for (Index v : bl[li])
      for (int c = 0; c < 3; ++c) fixed.push_back(3 * Index(sheet.node(0, v)) + c);
  };
  if (mode == "free") {
    const MatX2& V = sheet.mesh().V;
    const Vec2 centroid = V.colwise().mean().transpose();
    Index c = 0, p = 0, q = 0;
    (V.rowwise() - centroid.transpose()).rowwise().squaredNorm().minCoeff(&c);
    (V.rowwise() - V.row(c)).rowwise().squaredNorm().maxCoeff(&p);
    const Vec2 dir = (V.row(p) - V.row(c)).normalized().transpose();
    double best = -1;
    for (Index v = 0; v < V.rows(); ++v) {
      const Vec2 r = (V.row(v) - V.row(c)).transpose();
      const double dist = std::abs(dir.x() * r.y() - dir.y() * r.x());
      if (dist > best) {
        best = dist;
        q = v;
      }
    }
    pins = {static_cast<int>(c), static_cast<int>(p), static_cast<int>(q)};
    const Index nc = sheet.node(0, c), np = sheet.node(0, p), nq = sheet.node(0, q);
    fixed = {3 * nc, 3 * nc + 1, 3 * nc + 2, 3 * np + 1, 3 * np + 2, 3 * nq + 2};
  } else if (mode == "fixed_boundary") {
    for (std::size_t li = 0; li < bl.size(); ++li) fix_loop(li);
  } else if (mode == "fixed_outer") {
    if (!bl.empty()) fix_loop(0);
  } else if (mode == "fixed_loops") {
    if (loops.empty()) throw_config("/boundary/loops: fixed_loops needs at least one loop index");
    for (int li : loops) {
      if (li < 0 || static_cast<std::size_t>(li) >= bl.size())
        throw_config("/boundary/loops: loop " + std::to_string(li) + " does not exist (the sheet has " +
                     std::to_string(bl.size()) + " boundary loops)");
      fix_loop(static_cast<std::size_t>(li));
    }
  } else {
    throw_config("/boundary/mode: unknown mode '" + mode + "'");
  }
  std::sort(fixed.begin(), fixed.end());
  fixed.erase(std::unique(fixed.begin(), fixed.end()), fixed.end());
  return fixed;
}

double auto_triangle_area(const sheet::Layout& layout, int edges_per_channel) {
  // Typical channel width from the layout: parallel channels of width w bounded by curves on both sides
  // have (sheet area) / (curve length) = w / 2 when walls are thin.
  auto polygon_area = [](const std::vector<Vec2>& p) {
    double a = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Vec2& u = p[i];
      const Vec2& v = p[(i + 1) % p.size()];
      a += u.x() * v.y() - u.y() * v.x();
    }
    return 0.5 * std::abs(a);
  };
  auto length = [](const sheet::Polyline& l) {
    double s = 0;
    const std::size_t n = l.points.size();
    for (std::size_t i = 0; i + 1 < n + (l.closed ? 1 : 0); ++i) s += (l.points[(i + 1) % n] - l.points[i]).norm();
    return s;
  };
  double area = 0, curves = 0;
  for (std::size_t i = 0; i < layout.boundary.size(); ++i) {
    area += (i == 0 ? 1 : -1) * polygon_area(layout.boundary[i].points);
    curves += length(layout.boundary[i]);
  }
  for (const auto& w : layout.walls) curves += length(w);
  if (!(area > 0) || !(curves > 0)) return 0.0;  // let the mesher pick its own default
  const double w = 2.0 * area / curves;
  const double h = w / edges_per_channel;
  return std::sqrt(3.0) / 4.0 * h * h;
}

namespace {
// Rigid frame that puts pin c at the origin, pin p on +x and pin q in the xy-plane.
struct RigidFrame {
  Mat3 R = Mat3::Identity();
  Vec3 origin = Vec3::Zero();
  Vec3 to_local(const Vec3& x) const { return R * (x - origin); }
  Vec3 to_global(const Vec3& x) const { return R.transpose() * x + origin; }
};

RigidFrame pin_frame(const Vec3& c, const Vec3& p, const Vec3& q) {
  RigidFrame f;
  f.origin = c;
  const Vec3 e1 = (p - c).normalized();
  Vec3 e3 = e1.cross(q - c);
  if (e3.norm() < 1e-300) e3 = Vec3::UnitZ();
  e3.normalize();
  const Vec3 e2 = e3.cross(e1);
  f.R.row(0) = e1.transpose();
  f.R.row(1) = e2.transpose();
  f.R.row(2) = e3.transpose();
  return f;
}

void apply_frame(const sheet::InflatableSheet& sheet, VecX& x, const RigidFrame& f, bool to_local) {
  for (Index n = 0; n < sheet.num_nodes(); ++n) {
    const Vec3 v = x.segment<3>(3 * n);
    x.segment<3>(3 * n) = to_local ? f.to_local(v) : f.to_global(v);
  }
}
}  // namespace

namespace {
// Start of one level of a multilevel solve: both sheets' positions at every vertex of this level's mesh.
struct WarmStart {
  MatX3 top, bottom;
};

// One mesh's model: everything of its equilibrium solve that does not depend on the start state (physics,
// sheet, attraction, boundary conditions, the Newton solver and, after analyze(), its symbolic work).
struct LevelModel {
  SimulateResult res;  // mesh, physics, channel width, DoF, pins, fixed variables; the solve fills the rest
  std::shared_ptr<sheet::InflatableSheet> sheet;
  std::unique_ptr<InflationProblem> problem;
  std::unique_ptr<solve::NewtonSolver> newton;
  std::string mode;  // boundary mode
  double t_setup = 0;
};

std::unique_ptr<LevelModel> build_level(sheet::SheetMesh mesh, const SimulateInput& input, const Json& cfg,
                                        double grad_tol) {
  auto lv = std::make_unique<LevelModel>();
  SimulateResult& res = lv->res;
  res.mesh = std::move(mesh);
  Stopwatch ts;
  sheet::SheetPhysics ph;
  ph.youngs_modulus = cfg["physics"]["youngs_modulus_mpa"].get<double>();
  ph.thickness = cfg["physics"]["thickness_mm"].get<double>();
  ph.pressure = cfg["physics"]["pressure_mpa"].get<double>();
  ph.tension_field = cfg["physics"]["tension_field"].get<bool>();
  ph.relax_eps = cfg["physics"]["relaxed_stiffness_eps"].get<double>();
  ph.wall_tension_field = cfg["physics"]["wall_tension_field"].get<bool>();
  ph.compression_eps = cfg["physics"]["compression_stiffness"].get<double>();
  res.channel_width_mm = sheet::channel_width_estimate(res.mesh);
  {
    const double r = res.channel_width_mm / M_PI;
    ph.bending_stiffness = cfg["physics"]["hinge_stabilization"].get<double>() * ph.pressure * r * r * r;
    if (cfg["physics"]["film_bending"].get<bool>()) ph.bending_stiffness += ph.film_bending_stiffness();
  }
  res.physics = ph;
  lv->sheet = std::make_shared<sheet::InflatableSheet>(res.mesh, ph);
  sheet::InflatableSheet& sheet = *lv->sheet;
  res.sim_dof = sheet.num_vars();

  // Attraction.
  const MatX2& V = res.mesh.V;
  const double L = (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
  const double w_att = cfg["attraction"]["weight"].get<double>();
  if (w_att > 0) {
    if (!input.has_targets) throw_config("/attraction/weight: a positive weight needs attraction targets (--attraction-targets)");
    // Nondimensional weight (ALGORITHMS.md 1.6): E_att = w k A_sheet / (A_wall l^2) * 1/2 sum A_v |x - t|^2
    // with l the mean wall edge length, so that w = 1 balances the membrane at a deviation of about l.
    std::vector<double> area(static_cast<std::size_t>(res.mesh.num_vertices()), 0.0);
    double lsum = 0;
    Index lcount = 0;
    for (Index f = 0; f < res.mesh.num_faces(); ++f) {
      const Vec2 a = V.row(res.mesh.F(f, 0)), b = V.row(res.mesh.F(f, 1)), c = V.row(res.mesh.F(f, 2));
      const double A = 0.5 * std::abs((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
      for (int k = 0; k < 3; ++k) area[res.mesh.F(f, k)] += A / 3;
      if (sheet.is_wall_face(f)) {
        lsum += (b - a).norm() + (c - b).norm() + (a - c).norm();
        lcount += 3;
      }
    }
    const double l = lcount ? lsum / lcount : L / 100;
    const double wall_area = std::max(sheet.wall_rest_area(), 1e-300);
    const double scale = w_att * ph.stiffness() * sheet.rest_area() / (wall_area * l * l);
    std::vector<double> w(area.size(), 0.0);
    for (std::size_t v = 0; v < area.size(); ++v)
      if (res.mesh.fused[v]) w[v] = scale * area[v];
    sheet.set_attraction(input.attraction_targets, w);
  }

  // Boundary conditions.
  std::vector<int> loops = cfg["boundary"]["loops"].get<std::vector<int>>();
  lv->mode = cfg["boundary"]["mode"].get<std::string>();
  std::vector<Index> fixed = boundary_fixed_vars(sheet, lv->mode, loops, res.pinned_vertices);
  if (lv->mode == "free" && sheet.has_attraction()) fixed.clear();  // attraction anchors the sheet itself
  res.fixed_vars = static_cast<Index>(fixed.size());
  lv->problem = std::make_unique<InflationProblem>(sheet, std::move(fixed));
  solve::NewtonOptions no;
  no.max_iterations = cfg["newton"]["max_iterations"].get<int>();
  no.grad_tol = grad_tol;
  no.beta = cfg["newton"]["beta"].get<double>();
  no.shift_carry_min = cfg["newton"]["shift_carry_min"].get<double>();
  no.max_backtracks = cfg["newton"]["max_backtracks"].get<int>();
  no.blas_threads = cfg["newton"]["blas_threads"].get<int>();
  no.split_factorization = cfg["newton"]["split_factorization"].get<bool>();
  no.precision = cfg["newton"]["factor_precision"].get<std::string>() == "double" ? solve::CholmodSolver::Precision::Double
                                                                                  : solve::CholmodSolver::Precision::Mixed;
  no.krylov_max_iterations = cfg["newton"]["krylov_max_iterations"].get<int>();
  {
    const std::string pr = cfg["newton"]["projection"].get<std::string>();
    no.adaptive_projection = pr == "adaptive";
    if (pr == "always") {
      no.adaptive_projection = true;
      no.project_off_after = std::numeric_limits<int>::max();
    }
  }
  {
    const std::string o = cfg["newton"]["ordering"].get<std::string>();
    no.ordering = o == "amd"      ? solve::CholmodSolver::Ordering::Amd
                  : o == "nesdis" ? solve::CholmodSolver::Ordering::Nesdis
                  : o == "auto"   ? solve::CholmodSolver::Ordering::Auto
                                  : solve::CholmodSolver::Ordering::Metis;
  }
  lv->newton = std::make_unique<solve::NewtonSolver>(*lv->problem, no);
  lv->t_setup = ts.seconds();
  return lv;
}

// The equilibrium on one mesh from its start state (a coarser level's equilibrium, or the configured start).
SimulateResult solve_level(LevelModel& lv, const SimulateInput& input, const Json& cfg,
                           const SimulateProgress& progress, const WarmStart* warm) {
  SimulateResult res = std::move(lv.res);
  sheet::InflatableSheet& sheet = *lv.sheet;
  InflationProblem& problem = *lv.problem;
  Stopwatch ts;
  spdlog::info("sheet: {} vertices, {} triangles ({} wall), {} simulation DoF", res.mesh.num_vertices(),
               res.mesh.num_faces(), sheet.num_wall_faces(), res.sim_dof);
  // Start state: flat (or the given positions), both sheets separated by a small seeded perturbation.
  VecX x = input.has_initial ? sheet.state_from_positions(input.initial_positions) : sheet.flat_state();
  if (warm) {
    if (warm->top.rows() != res.mesh.num_vertices() || warm->bottom.rows() != res.mesh.num_vertices())
      throw_internal("run_simulate: warm start has the wrong size for this level");
    for (Index v = 0; v < res.mesh.num_vertices(); ++v) {
      x.segment<3>(3 * sheet.node(0, v)) = warm->top.row(v).transpose();
      if (!res.mesh.fused[v]) x.segment<3>(3 * sheet.node(1, v)) = warm->bottom.row(v).transpose();
    }
  }
  const MatX2& V = res.mesh.V;
  const double L = (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
  const double amp = cfg["start"]["perturbation"].get<double>() * L;
  std::mt19937_64 rng(cfg["start"]["seed"].get<std::uint64_t>());
  if (!warm && !input.has_initial && !input.has_initial_state && cfg["start"]["shape"].get<std::string>() == "dome") {
    // Paraboloid cap over the sheet's bounding circle: z = h (1 - r^2 / R^2), h = dome_height * L.
    const Vec2 centre = 0.5 * (V.colwise().maxCoeff() + V.colwise().minCoeff()).transpose();
    const double R2 = (V.rowwise() - centre.transpose()).rowwise().squaredNorm().maxCoeff();
    const double h = cfg["start"]["dome_height"].get<double>() * L;
    for (Index v = 0; v < res.mesh.num_vertices(); ++v) {
      const double z = h * (1.0 - (V.row(v) - centre.transpose()).squaredNorm() / std::max(R2, 1e-300));
      x[3 * sheet.node(0, v) + 2] += z;
      if (!res.mesh.fused[v]) x[3 * sheet.node(1, v) + 2] += z;
    }
  }
  std::uniform_real_distribution<double> U(0.0, 1.0);
  if (input.has_initial_state) {
    // Warm start from a full state of this sheet (e.g. an earlier equilibrium): no perturbation.
    if (input.initial_state.size() != sheet.num_vars())
      throw_internal("run_simulate: initial state has the wrong size for this sheet");
    x = input.initial_state;
  } else if (!warm)
  for (Index v = 0; v < res.mesh.num_vertices(); ++v) {
    // A common random offset breaks the up/down symmetry of the whole sheet; tube vertices also get a
    // separation of the two sheets so that pressure has a volume to act on from the first step.
    const double common = amp * (U(rng) - 0.5) * 0.1;
    const double sep = res.mesh.fused[v] ? 0.0 : amp * (0.5 + 0.5 * U(rng));
    x[3 * sheet.node(0, v) + 2] += common + sep;
    if (!res.mesh.fused[v]) x[3 * sheet.node(1, v) + 2] += common - sep;
  }

  RigidFrame frame;
  const bool use_frame = lv.mode == "free" && res.fixed_vars > 0;
  if (use_frame) {
    const auto& pv = res.pinned_vertices;
    frame = pin_frame(x.segment<3>(3 * sheet.node(0, pv[0])), x.segment<3>(3 * sheet.node(0, pv[1])),
                      x.segment<3>(3 * sheet.node(0, pv[2])));
    apply_frame(sheet, x, frame, true);
  }
  res.t_setup = lv.t_setup + ts.seconds();

  Stopwatch tsol;
  VecX xs = problem.to_scaled(x);
  res.report = lv.newton->solve(xs, progress);
  res.length_scale_mm = problem.length_scale();
  res.t_solve = tsol.seconds();
  x = problem.from_scaled(xs);
  if (use_frame) apply_frame(sheet, x, frame, false);
  res.terms = sheet.energy(x);
  res.volume_mm3 = sheet.volume(x);
  res.x = std::move(x);
  res.sheet = lv.sheet;
  return res;
}


WarmStart prolongate(const SimulateResult& coarse, const sheet::SheetMesh& fine) {
  const sheet::InflatableSheet& cs = *coarse.sheet;
  WarmStart w;
  transfer_positions(coarse.mesh, cs.positions(coarse.x, 0), cs.positions(coarse.x, 1), fine, w.top, w.bottom);
  return w;
}

sheet::MeshingOptions meshing_options(const SimulateInput& input, const Json& cfg) {
  sheet::MeshingOptions mo;
  mo.max_area_mm2 = cfg["mesh"]["max_triangle_area_mm2"].get<double>();
  if (mo.max_area_mm2 == 0)
    mo.max_area_mm2 = auto_triangle_area(input.layout, cfg["mesh"]["auto_edges_per_channel"].get<int>());
  mo.min_angle_deg = cfg["mesh"]["min_angle_deg"].get<double>();
  mo.wall_interior_vertices = cfg["mesh"]["wall_interior_vertices"].get<bool>();
  mo.wall_min_angle = cfg["mesh"]["wall_min_angle"].get<bool>();
  mo.spurious_edge_min_rel_length = cfg["mesh"]["spurious_edge_min_rel_length"].get<double>();
  return mo;
}
}  // namespace

void transfer_positions(const sheet::SheetMesh& coarse, const MatX3& top, const MatX3& bottom,
                        const sheet::SheetMesh& fine, MatX3& fine_top, MatX3& fine_bottom) {
  if (top.rows() != coarse.num_vertices() || bottom.rows() != coarse.num_vertices())
    throw_internal("transfer_positions: positions do not match the coarse mesh");
  const geometry::TriangleLocator loc(coarse.V, coarse.F);
  fine_top.resize(fine.num_vertices(), 3);
  fine_bottom.resize(fine.num_vertices(), 3);
  for (Index v = 0; v < fine.num_vertices(); ++v) {
    const geometry::Location l = loc.locate(fine.V.row(v).transpose());
    if (l.face < 0) throw_internal("transfer_positions: a fine vertex has no coarse triangle");
    Vec3 t = Vec3::Zero(), b = Vec3::Zero();
    for (int k = 0; k < 3; ++k) {
      const Index c = coarse.F(l.face, k);
      t += l.bary[k] * top.row(c).transpose();
      b += l.bary[k] * bottom.row(c).transpose();
    }
    if (fine.fused[v]) t = b = 0.5 * (t + b);
    fine_top.row(v) = t.transpose();
    fine_bottom.row(v) = b.transpose();
  }
}

SimulateResult run_simulate(const SimulateInput& input, const Json& cfg, const SimulateProgress& progress) {
  Stopwatch tm;
  sheet::SheetMesh mesh;
  const sheet::MeshingOptions mo = input.has_mesh ? sheet::MeshingOptions{} : meshing_options(input, cfg);
  if (input.has_mesh)
    mesh = input.mesh;
  else
    mesh = sheet::mesh_layout(input.layout, mo);
  const double t_mesh = tm.seconds();

  // Multilevel start (layouts only, started from the flat sheet): solve on coarser meshes of the same layout
  // first, coarsest first, each level starting from the previous one's equilibrium. The slow part of an
  // inflation is the large, soft motion of the whole sheet (popping, curling); a coarse mesh makes it for a
  // fraction of the cost, and the fine level then mostly rounds the channels' cross-sections.
  const Json& ml = cfg["multilevel"];
  std::vector<double> areas;  // coarse levels, finest first
  const double w_one = auto_triangle_area(input.layout, 1);  // area for one edge across a typical channel (0: unknown)
  const auto edges_across = [w_one](double area) { return w_one > 0 ? std::sqrt(w_one / area) : 0.0; };
  if (!input.has_mesh && !input.has_initial && !input.has_initial_state && !input.has_targets &&
      cfg["attraction"]["weight"].get<double>() == 0 && mo.max_area_mm2 > 0) {
    const Index fine_dof = 3 * (mesh.num_vertices() +
                                static_cast<Index>(std::count(mesh.fused.begin(), mesh.fused.end(), char(0))));
    const double f = ml["area_factor"].get<double>();
    const double e_min = ml["min_edges_per_channel"].get<double>();
    const double e_max = ml["max_edges_per_channel"].get<double>();
    const double a_max = w_one > 0 ? w_one / (e_min * e_min) : 0;  // coarsest area that keeps e_min edges
    // Levels finer than e_max edges across a channel are skipped: the fine level's iteration count does not
    // improve on a start better than that (docs/simulate-performance.md, "(s22)"), so they would only cost.
    const double a_min = w_one / (e_max * e_max);
    if (fine_dof >= ml["min_dof"].get<Index>() && a_max > 0)
      for (double a = mo.max_area_mm2 * f;
           static_cast<int>(areas.size()) < ml["max_levels"].get<int>() && a <= a_max * (1 + 1e-9); a *= f)
        if (a >= a_min * (1 - 1e-9)) areas.push_back(a);
  }
  std::vector<LevelSummary> levels;
  std::optional<SimulateResult> prev;
  const int nlev = static_cast<int>(areas.size()) + 1;
  const double fine_tol = cfg["newton"]["grad_tol"].get<double>();

  // The fine level's model and symbolic work (its sheet, METIS, CHOLMOD's analyses and the split plan: about
  // 3.5 s at 400 000 DoF, nearly all of it serial) need only its mesh. With coarse levels to solve first they
  // run on a thread of their own meanwhile, and the coarse levels take the other threads (one on two cores;
  // their results have the same bits on any thread count) until that work is done.
  const int threads = omp_get_max_threads();
  const bool overlap = !areas.empty() && threads >= 2 && omp_get_num_procs() >= 2 && !omp_in_parallel();
  std::unique_ptr<LevelModel> fine;
  std::exception_ptr fine_error;
  std::atomic<bool> fine_ready{false};
  double t_ahead = 0;  // seconds of the set-up thread
  std::thread fine_thread;
  struct Finish {  // joins the fine level's thread and restores the thread count on every way out
    std::thread& t;
    int threads;
    bool overlap;
    void operator()() {
      if (t.joinable()) t.join();
      if (overlap) omp_set_num_threads(threads);
    }
    ~Finish() { (*this)(); }
  } finish{fine_thread, threads, overlap};
  if (overlap) {
    // One core for the set-up thread, the others (at most the caller's threads) for the coarse levels.
    omp_set_num_threads(std::max(1, std::min(threads, omp_get_num_procs()) - 1));
    fine_thread = std::thread([&, fine_mesh = std::move(mesh)]() mutable {
      Stopwatch ta;
      try {
        omp_set_num_threads(1);
        fine = build_level(std::move(fine_mesh), input, cfg, fine_tol);
        fine->newton->analyze();
      } catch (...) {
        fine_error = std::current_exception();
      }
      t_ahead = ta.seconds();
      fine_ready.store(true, std::memory_order_release);
    });
  }
  bool all_threads = !overlap;
  const SimulateProgress coarse_progress = [&](const solve::NewtonIteration& it) {
    if (!all_threads && fine_ready.load(std::memory_order_acquire)) {
      omp_set_num_threads(threads);  // the fine level's set-up is done: the coarse level takes every thread again
      all_threads = true;
    }
    if (progress) progress(it);
  };

  for (std::size_t k = areas.size(); k-- > 0;) {
    Stopwatch tl;
    sheet::MeshingOptions mk = mo;
    mk.max_area_mm2 = areas[k];
    sheet::SheetMesh cm = sheet::mesh_layout(input.layout, mk);
    const int l = nlev - 1 - static_cast<int>(k);
    const double edges = edges_across(areas[k]);
    spdlog::info("level {} of {}: {} vertices (largest triangle {:.4g} mm^2, about {:.1f} edges across a channel)", l,
                 nlev, cm.num_vertices(), areas[k], edges);
    std::optional<WarmStart> w;
    if (prev) w = prolongate(*prev, cm);
    std::unique_ptr<LevelModel> lm = build_level(std::move(cm), input, cfg, ml["coarse_grad_tol"].get<double>());
    SimulateResult rc = solve_level(*lm, input, cfg, coarse_progress, w ? &*w : nullptr);
    LevelSummary ls;
    ls.sim_dof = rc.sim_dof;
    ls.max_triangle_area_mm2 = areas[k];
    ls.edges_per_channel = edges;
    ls.status = rc.report.status;
    ls.iterations = rc.report.iterations;
    ls.factorizations = rc.report.factorizations;
    ls.t_total = tl.seconds();
    levels.push_back(ls);
    spdlog::info("level {} of {}: {} DoF, {} after {} Newton iterations, {:.2f} s", l, nlev, rc.sim_dof,
                 solve::to_string(rc.report.status), rc.report.iterations, ls.t_total);
    if (!rc.x.allFinite()) {
      // A coarse level that blew up gives no start: the sheet itself starts from the configured start.
      spdlog::warn("level {} of {}: non-finite state; the fine level starts from the configured start", l, nlev);
      prev.reset();
      break;
    }
    prev = std::move(rc);
  }
  Stopwatch twait;
  finish();
  const double t_wait = twait.seconds();
  if (fine_error) std::rethrow_exception(fine_error);
  if (overlap)
    spdlog::info("level {} of {}: set up and analysed during the coarse levels in {:.2f} s (then waited for: {:.2f} s)",
                 nlev, nlev, t_ahead, t_wait);
  if (!fine) fine = build_level(std::move(mesh), input, cfg, fine_tol);
  std::optional<WarmStart> w;
  if (prev) {
    w = prolongate(*prev, fine->res.mesh);
    prev.reset();
    spdlog::info("level {} of {}: {} vertices (largest triangle {:.4g} mm^2)", nlev, nlev, fine->res.mesh.num_vertices(),
                 mo.max_area_mm2);
  }
  SimulateResult res = solve_level(*fine, input, cfg, progress, w ? &*w : nullptr);
  res.t_mesh = t_mesh;
  res.levels = std::move(levels);
  res.prepared_ahead = overlap;
  res.t_prepared_ahead = overlap ? t_ahead : 0.0;
  res.t_prepare_wait = overlap ? t_wait : 0.0;
  return res;
}

}  // namespace inflatable::simulate
