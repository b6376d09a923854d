#include "inflatable/flatten/flatten.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/geometry/dual_laplacian.hpp"
#include "inflatable/geometry/shape_operator.hpp"
#include "inflatable/geometry/svd2.hpp"
#include "inflatable/mesh/mesh_topology.hpp"
#include "inflatable/mesh/subdivision.hpp"

namespace inflatable::flatten {

using T = ConfigRule::Type;

const Json& default_config() {
  // Weight schedule: the authors' Lilium schedule (w_alpha, w_phi, w_bend) = (100, 10, 500), (10, 1, 250),
  // (1, 0.1, 125), (0.1, 0.01, 62.5), (0.1, 0.01, 31.25), run on Lilium scaled to 750 mm (area A = 6.74e5
  // mm^2) with a non-normalized fit and the uniform dual graph, converted to the paper's scale-invariant
  // energy: w_kappa = w_bend / A; w_sigma = 0.60 w_alpha / A and w_phi = 0.60 w_phi(authors) / A, where 0.60 is
  // the ratio of the uniform-graph to the IDT Dirichlet energy of a linear field on that mesh (measured:
  // 0.59-0.61 for x and y, shipped and subdivided). README, "flatten config".
  static const Json d = Json::parse(R"({
    "target": { "size_mm": 0.0, "subdivide": 0 },
    "channels": { "spacing_mm": 20.0, "min_seam_mm": 1.0, "wall_fraction_min": 0.1, "wall_fraction_max": 0.2,
                  "min_spacings_across": 5.0 },
    "local_global": { "iterations": 1000, "tolerance": 1e-9, "sigma_min": 1.4, "sigma_max": 1.5707963267948966 },
    "regularization": { "stencil": "idt", "curvature_radius": 5.0 },
    "schedule": {
      "stretch":   [8.9e-5, 8.9e-6, 8.9e-7, 8.9e-8, 8.9e-8],
      "direction": [8.9e-6, 8.9e-7, 8.9e-8, 8.9e-9, 8.9e-9],
      "bending":   [7.42e-4, 3.71e-4, 1.85e-4, 9.27e-5, 4.64e-5]
    },
    "newton": { "max_iterations": 2000, "grad_tol": 1e-9, "projection": "adaptive", "beta": 1e-4, "blas_threads": 0, "split_factorization": true, "factor_precision": "double", "ordering": "metis",
                "energy_rtol": 1e-3, "energy_window": 10 },
    "report": { "range_margin": 0.01, "sigma1_tolerance": 0.01 }
  })");
  return d;
}

const std::vector<ConfigRule>& config_rules() {
  static const std::vector<ConfigRule> r = {
      {"/target/size_mm", T::Number, 0, 1e9, false, {}, "scale the target so its largest bounding-box side is this (mm); 0 = the file's units are mm"},
      {"/target/subdivide", T::Integer, 0, 4, false, {}, "Loop-subdivide the target this many times before flattening (each level has 4x the faces; the outputs refer to the subdivided target)"},
      {"/channels/spacing_mm", T::Number, 0, 1e6, true, {}, "channel spacing, wall centre to wall centre (mm)"},
      {"/channels/min_seam_mm", T::Number, 0, 1e6, false, {}, "narrowest fused seam the fabrication can make (mm); bounds the smallest wall fraction"},
      {"/channels/wall_fraction_min", T::Number, 0, 1, false, {}, "smallest wall width as a fraction of the spacing (sets sigma_max)"},
      {"/channels/wall_fraction_max", T::Number, 0, 1, false, {}, "largest wall width as a fraction of the spacing (sets sigma_min)"},
      {"/channels/min_spacings_across", T::Number, 0, 1e6, false, {}, "refuse targets whose largest side is fewer than this many channel spacings"},
      {"/local_global/iterations", T::Integer, 0, 1e7, false, {}, "local-global (Aharoni et al.) iterations at most"},
      {"/local_global/tolerance", T::Number, 0, 1, false, {}, "stop the local-global iterations when the relative energy change is below this (0 = run all)"},
      {"/local_global/sigma_min", T::Number, 1, 1.5707963267948966, false, {}, "stretch range of the local-global initialization, lower bound"},
      {"/local_global/sigma_max", T::Number, 1, 1.5707963267948966, false, {}, "stretch range of the local-global initialization, upper bound"},
      {"/regularization/stencil", T::String, 0, 0, false, {"idt", "dual_fan", "dual_graph"}, "stencil of the stretch and direction regularizers: idt = cotan weights of the intrinsic Delaunay triangulation of the barycentric dual (paper), dual_fan = its fan triangulation without flips, dual_graph = edge-adjacent faces with weight 1 (the authors' code default)"},
      {"/regularization/curvature_radius", T::Number, 0, 1e3, true, {}, "shape-operator fit radius as a multiple of the mean edge length"},
      {"/schedule/stretch", T::NumberArray, 0, 1e12, false, {}, "w_sigma per round (stretch regularizer)"},
      {"/schedule/direction", T::NumberArray, 0, 1e12, false, {}, "w_phi per round (direction regularizer)"},
      {"/schedule/bending", T::NumberArray, 0, 1e12, false, {}, "w_kappa per round (bending regularizer)"},
      {"/newton/max_iterations", T::Integer, 1, 1e9, false, {}, "Newton iterations per round at most"},
      {"/newton/grad_tol", T::Number, 0, 1, true, {}, "convergence tolerance on the gradient norm (target scaled to unit area)"},
      {"/newton/projection", T::String, 0, 0, false, {"adaptive", "always", "off"}, "per-element PSD projection of the local Hessians"},
      {"/newton/beta", T::Number, 0, 1, true, {}, "initial relative Hessian shift"},
      {"/newton/energy_rtol", T::Number, 0, 1, false, {}, "a round also converges (with a positive-definite Hessian) when the energy fell by less than this x E per iteration over the last energy_window iterations; 0 = gradient test only"},
      {"/newton/energy_window", T::Integer, 1, 1e6, false, {}, "iterations over which energy_rtol is measured"},
      {"/newton/ordering", T::String, 0, 0, false, {"metis", "nesdis", "amd", "auto"}, "fill-reducing ordering of the CHOLMOD factorization"},
      {"/newton/blas_threads", T::Integer, 0, 256, false, {}, "threads of the CHOLMOD factorization and its BLAS (and of a split factorization's dense part), at most one per core; 0 = automatic (the OpenMP threads, see --threads, when a factorization needs at least 1e10 flops, about 150 000 DoF, else 1; a split factorization's dense part always on the OpenMP threads)"},
      {"/newton/split_factorization", T::Boolean, 0, 0, false, {}, "split the factorization in two halves of the elimination tree, factorized at the same time on two threads or one after the other on one; its factor has the same bits on any thread count (from 4000 unknowns, when it pays on two cores; needs blas_threads != 1)"},
      {"/newton/factor_precision", T::String, 0, 0, false, {"mixed", "double"}, "precision of the split factorization's two halves: mixed computes and stores them in single precision (twice as fast, half the memory; each Newton direction exact to about 1e-7 times the Hessian's condition number, the gradient and the convergence test always exact), double as CHOLMOD does; an unsplit factorization and the dense separator part are always in double precision; double by default here: mixed is about 8 % faster, but its slightly different map moves the traced walls"},
      {"/report/range_margin", T::Number, 0, 1, false, {}, "feasibility: sigma_0 counts as in range within this margin"},
      {"/report/sigma1_tolerance", T::Number, 0, 1, false, {}, "feasibility: abs(sigma_1 - 1) counts as fitted below this"},
  };
  return r;
}

void check_config(const Json& cfg, const std::string& source) {
  const auto n = [&](const char* key) { return cfg["schedule"][key].size(); };
  if (n("stretch") != n("direction") || n("stretch") != n("bending") || n("stretch") == 0)
    throw_config(source + ": /schedule: stretch, direction and bending need the same, non-zero number of rounds (" +
                 std::to_string(n("stretch")) + ", " + std::to_string(n("direction")) + ", " +
                 std::to_string(n("bending")) + ")");
  ChannelGeometry g;
  g.spacing_mm = cfg["channels"]["spacing_mm"].get<double>();
  g.min_seam_mm = cfg["channels"]["min_seam_mm"].get<double>();
  g.wall_fraction_min = cfg["channels"]["wall_fraction_min"].get<double>();
  g.wall_fraction_max = cfg["channels"]["wall_fraction_max"].get<double>();
  stretch_range(g, source);
}

void face_fields(const MatX3& V, const MatX3i& F, const MatX2& uv, VecX& sigma0, VecX& sigma1, VecX& angle) {
  const Index m = F.rows();
  sigma0.resize(m);
  sigma1.resize(m);
  angle.resize(m);
  for (Index f = 0; f < m; ++f) {
    const Mat32 G = barycentric_gradients(V, F, f);
    Mat2 J = Mat2::Zero();
    for (int k = 0; k < 3; ++k) J += uv.row(F(f, k)).transpose() * G.row(k);
    const geometry::Svd2 s = geometry::svd2(J);
    sigma0[f] = s.s0;
    sigma1[f] = s.s1;
    double a = std::atan2(s.u1.y(), s.u1.x());  // channel direction: the unstretched one
    if (a < 0) a += M_PI;
    if (a >= M_PI) a -= M_PI;
    angle[f] = a;
  }
}

Feasibility assess(const MatX3& V, const MatX3i& F, const MatX2& uv, const StretchRange& range, double margin,
                   double sigma1_tolerance) {
  VecX s0, s1, ang;
  face_fields(V, F, uv, s0, s1, ang);
  const Index m = F.rows();
  Feasibility r;
  double total = 0;
  r.s0_min = 1e300;
  r.s0_max = -1e300;
  for (Index f = 0; f < m; ++f) {
    const Vec3 x0 = V.row(F(f, 0)), x1 = V.row(F(f, 1)), x2 = V.row(F(f, 2));
    const double A = 0.5 * (x1 - x0).cross(x2 - x0).norm();
    total += A;
    if (s0[f] >= range.sigma_min - margin && s0[f] <= range.sigma_max + margin) r.in_range_fraction += A;
    if (s0[f] >= range.sigma_min && s0[f] <= range.sigma_max) r.strict_in_range_fraction += A;
    if (s0[f] > range.sigma_max + margin) r.above_range_fraction += A;
    if (s0[f] < range.sigma_min - margin) r.below_range_fraction += A;
    const double d1 = std::abs(s1[f] - 1.0);
    if (d1 <= sigma1_tolerance) r.sigma1_ok_fraction += A;
    r.mean_abs_sigma1_dev += A * d1;
    r.max_abs_sigma1_dev = std::max(r.max_abs_sigma1_dev, d1);
    r.s0_mean += A * s0[f];
    r.s0_min = std::min(r.s0_min, s0[f]);
    r.s0_max = std::max(r.s0_max, s0[f]);
    r.inverted_faces += s1[f] < 0;
  }
  r.in_range_fraction /= total;
  r.strict_in_range_fraction /= total;
  r.above_range_fraction /= total;
  r.below_range_fraction /= total;
  r.sigma1_ok_fraction /= total;
  r.mean_abs_sigma1_dev /= total;
  r.s0_mean /= total;
  // Direction field smoothness (edge-adjacent faces) and singularities: around every interior vertex the
  // doubled channel angle, unwrapped face to face, turns by 2 pi k; k != 0 marks a singularity (index k/2).
  const mesh::MeshEdges edges = mesh::mesh_edges(F);
  double sum_change = 0;
  Index pairs = 0;
  auto wrap = [](double a) { return std::remainder(a, 2 * M_PI); };
  for (std::size_t e = 0; e < edges.faces.size(); ++e) {
    const auto& fe = edges.faces[e];
    if (fe.size() != 2) continue;
    sum_change += std::abs(wrap(2 * (ang[fe[0]] - ang[fe[1]]))) / 2;
    ++pairs;
  }
  r.mean_direction_change_deg = pairs > 0 ? sum_change / double(pairs) * 180.0 / M_PI : 0.0;
  // Faces around each vertex in order: walk the fan via the edge-face table.
  std::vector<std::vector<int>> vf(static_cast<std::size_t>(V.rows()));
  for (Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) vf[F(f, k)].push_back(static_cast<int>(f));
  std::vector<char> on_boundary(static_cast<std::size_t>(V.rows()), 0);
  for (std::size_t e = 0; e < edges.faces.size(); ++e)
    if (edges.faces[e].size() == 1) on_boundary[edges.vertices[e][0]] = on_boundary[edges.vertices[e][1]] = 1;
  for (Index v = 0; v < V.rows(); ++v) {
    if (on_boundary[v] || vf[v].size() < 3) continue;
    // Order the fan: next face shares the edge (v, w) where w follows v in the current face.
    std::vector<int> fan;
    int f = vf[v][0];
    for (std::size_t it = 0; it < vf[v].size(); ++it) {
      fan.push_back(f);
      int k = 0;
      while (F(f, k) != v) ++k;
      const int w = F(f, (k + 2) % 3);  // the edge (w, v) of f, traversed w -> v; its twin is v -> w
      int next = -1;
      for (int g : vf[v]) {
        if (g == f) continue;
        for (int j = 0; j < 3; ++j)
          if (F(g, j) == v && F(g, (j + 1) % 3) == w) next = g;
      }
      if (next < 0) break;
      f = next;
    }
    if (fan.size() != vf[v].size()) continue;
    double turn = 0;
    for (std::size_t i = 0; i < fan.size(); ++i)
      turn += wrap(2 * (ang[fan[(i + 1) % fan.size()]] - ang[fan[i]]));
    if (std::abs(turn) > M_PI) ++r.interior_singularities;
  }
  return r;
}

namespace {

std::vector<double> schedule_list(const Json& cfg, const char* key) { return cfg["schedule"][key].get<std::vector<double>>(); }

double surface_area(const MatX3& V, const MatX3i& F) {
  double area = 0;
  for (Index f = 0; f < F.rows(); ++f) {
    const Vec3 a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

// Everything the energy needs on one mesh level (target scaled to unit area).
struct Level {
  MatX3 Vn;
  MatX3i F;
  std::vector<Mat2> shape;
  std::vector<StencilPair> pairs;
};

Level make_level(const MatX3& Vn, const MatX3i& F, const Json& cfg) {
  Level l;
  l.Vn = Vn;
  l.F = F;
  geometry::CurvatureOptions copt;
  copt.radius_factor = cfg["regularization"]["curvature_radius"].get<double>();
  l.shape = geometry::per_face_shape_operator(Vn, F, geometry::principal_curvatures(Vn, F, copt));
  const std::string st = cfg["regularization"]["stencil"].get<std::string>();
  const geometry::DualStencil ds = st == "idt"        ? geometry::dual_idt_stencil(Vn, F)
                                   : st == "dual_fan" ? geometry::dual_fan_stencil(Vn, F)
                                                      : geometry::dual_graph_stencil(Vn, F);
  // Pairs with a non-positive weight carry no smoothing (only the fan stencil has them).
  for (const auto& p : ds.pairs)
    if (p.w > 0) l.pairs.push_back(p);
  return l;
}

solve::NewtonOptions newton_options(const Json& cfg) {
  solve::NewtonOptions no;
  no.max_iterations = cfg["newton"]["max_iterations"].get<int>();
  no.grad_tol = cfg["newton"]["grad_tol"].get<double>();
  no.beta = cfg["newton"]["beta"].get<double>();
  no.blas_threads = cfg["newton"]["blas_threads"].get<int>();
  no.split_factorization = cfg["newton"]["split_factorization"].get<bool>();
  no.precision = cfg["newton"]["factor_precision"].get<std::string>() == "double" ? solve::CholmodSolver::Precision::Double
                                                                                  : solve::CholmodSolver::Precision::Mixed;
  no.energy_rtol = cfg["newton"]["energy_rtol"].get<double>();
  no.energy_window = cfg["newton"]["energy_window"].get<int>();
  const std::string o = cfg["newton"]["ordering"].get<std::string>();
  no.ordering = o == "amd"      ? solve::CholmodSolver::Ordering::Amd
                : o == "nesdis" ? solve::CholmodSolver::Ordering::Nesdis
                : o == "auto"   ? solve::CholmodSolver::Ordering::Auto
                                : solve::CholmodSolver::Ordering::Metis;
  const std::string pr = cfg["newton"]["projection"].get<std::string>();
  no.adaptive_projection = pr != "off";
  if (pr == "always") no.project_off_after = std::numeric_limits<int>::max();
  // The flattening keeps the identity shift in its exact phase: the projected fallback made no difference to
  // its iterations (bench-flatten 137 against 142 and 163 against 162) and its results were validated with it.
  no.projected_fallback = false;
  return no;
}

// Newton on one level for the given rounds of weights, from x (updated).
void run_rounds(Level&& lv, const StretchRange& range, const std::vector<FlattenWeights>& weights,
                const std::vector<Index>& fixed, const Json& cfg, int level, VecX& x, std::vector<RoundReport>& out,
                const FlattenProgress& progress) {
  FlattenEnergy energy(lv.Vn, lv.F, std::move(lv.pairs), std::move(lv.shape), range.sigma_min, range.sigma_max);
  FlattenProblem problem(energy, fixed);
  const solve::NewtonOptions no = newton_options(cfg);
  if (cfg["newton"]["projection"].get<std::string>() == "off") problem.set_hessian_projection(false);
  solve::NewtonSolver newton(problem, no);
  for (const FlattenWeights& w : weights) {
    RoundReport rr;
    rr.level = level;
    rr.weights = w;
    energy.set_weights(w);
    const int r = static_cast<int>(out.size());
    if (progress) progress("round", r, nullptr);
    rr.newton = newton.solve(x, [&](const solve::NewtonIteration& it) {
      if (progress) progress("newton", r, &it);
    });
    energy.set_vars(x);
    rr.terms = energy.terms();
    out.push_back(rr);
  }
}

}  // namespace

FlattenResult run_flatten(const MatX3& V_in, const MatX3i& F_in, const std::string& source, const Json& cfg,
                          const FlattenProgress& progress) {
  Stopwatch setup_clock;
  FlattenResult res;
  // --- scale ------------------------------------------------------------------------------------------
  const Vec3 lo = V_in.colwise().minCoeff().transpose(), hi = V_in.colwise().maxCoeff().transpose();
  const double largest = (hi - lo).maxCoeff();
  const double size_mm = cfg["target"]["size_mm"].get<double>();
  res.scale = size_mm > 0 ? size_mm / largest : 1.0;
  const double largest_mm = res.scale * largest;
  // --- channel geometry ---------------------------------------------------------------------------------
  res.channels.spacing_mm = cfg["channels"]["spacing_mm"].get<double>();
  res.channels.min_seam_mm = cfg["channels"]["min_seam_mm"].get<double>();
  res.channels.wall_fraction_min = cfg["channels"]["wall_fraction_min"].get<double>();
  res.channels.wall_fraction_max = cfg["channels"]["wall_fraction_max"].get<double>();
  check_config(cfg, "flatten config");
  res.range = stretch_range(res.channels, "flatten config");
  const double min_across = cfg["channels"]["min_spacings_across"].get<double>();
  if (largest_mm < min_across * res.channels.spacing_mm) {
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "%s: target is %.4g mm across, fewer than %.3g channel spacings of %.4g mm; give its size with "
                  "--size-mm (e.g. --size-mm %.0f) or a smaller /channels/spacing_mm",
                  source.c_str(), largest_mm, min_across, res.channels.spacing_mm,
                  std::ceil(20.0 * res.channels.spacing_mm / 10.0) * 10.0);
    throw_input(buf);
  }
  const auto w_st = schedule_list(cfg, "stretch"), w_dir = schedule_list(cfg, "direction"),
             w_bend = schedule_list(cfg, "bending");
  std::vector<FlattenWeights> schedule;
  for (std::size_t r = 0; r < w_st.size(); ++r) schedule.push_back({w_st[r], w_dir[r], w_bend[r]});
  // --- mesh levels: the input, then each Loop subdivision --------------------------------------------------
  std::vector<mesh::TriMesh> meshes{{res.scale * V_in, F_in}};
  const int levels = cfg["target"]["subdivide"].get<int>();
  for (int k = 0; k < levels; ++k) {
    if (progress) progress("subdivide", -1, nullptr);
    meshes.push_back(mesh::loop_subdivide(meshes.back(), 1));
  }
  res.V = meshes.back().V;
  res.F = meshes.back().F;
  // --- work on the target scaled to unit area (every term is scale-invariant) ---------------------------
  res.surface_area_mm2 = surface_area(res.V, res.F);
  res.boundary_loops = static_cast<int>(mesh::boundary_loops(res.F).size());
  const double L = std::sqrt(res.surface_area_mm2);
  res.stencil = cfg["regularization"]["stencil"].get<std::string>();
  if (progress) progress("curvature", -1, nullptr);
  Level coarse = make_level(meshes[0].V / L, meshes[0].F, cfg);
  res.stencil_pairs = static_cast<Index>(coarse.pairs.size());
  res.setup_seconds = setup_clock.seconds();
  // --- initial map on the input mesh --------------------------------------------------------------------
  Stopwatch lscm_clock;
  if (progress) progress("lscm", -1, nullptr);
  MatX2 uv = lscm(coarse.Vn, coarse.F);
  // A conformal map is isotropic: its stretch directions are round-off. Give the local-global iterations a
  // deterministic anisotropic start instead: stretch by the middle of the range along the LSCM u axis (the
  // direction from vertex 0 to the vertex farthest from it). For a planar target this is already exact.
  uv.col(0) *= 0.5 * (res.range.sigma_min + res.range.sigma_max);
  res.lscm_seconds = lscm_clock.seconds();
  if (progress) progress("local_global", -1, nullptr);
  res.local_global = local_global(coarse.Vn, coarse.F, uv, cfg["local_global"]["sigma_min"].get<double>(),
                                  cfg["local_global"]["sigma_max"].get<double>(),
                                  cfg["local_global"]["iterations"].get<int>(),
                                  cfg["local_global"]["tolerance"].get<double>());
  // --- rigid pins: the vertex nearest the uv centroid at the origin, the farthest one on the u axis -------
  // (Loop subdivision keeps the old vertices' indices, so the pins hold on every level.)
  const Vec2 centroid = uv.colwise().mean().transpose();
  Index c = 0, far = 0;
  for (Index v = 0; v < uv.rows(); ++v)
    if ((uv.row(v).transpose() - centroid).squaredNorm() < (uv.row(c).transpose() - centroid).squaredNorm()) c = v;
  for (Index v = 0; v < uv.rows(); ++v) {
    const Vec2 o = uv.row(c).transpose();
    if ((uv.row(v).transpose() - o).squaredNorm() > (uv.row(far).transpose() - o).squaredNorm()) far = v;
  }
  {
    const Vec2 o = uv.row(c).transpose();
    const Vec2 d = (uv.row(far).transpose() - o).normalized();
    Mat2 R;
    R << d.x(), d.y(), -d.y(), d.x();
    for (Index v = 0; v < uv.rows(); ++v) uv.row(v) = (R * (uv.row(v).transpose() - o)).transpose();
  }
  const std::vector<Index> fixed{2 * c, 2 * c + 1, 2 * far + 1};
  // --- Newton: the whole schedule on the input mesh, then the last round on each subdivision level ------
  Stopwatch newton_clock;
  VecX x(2 * uv.rows());
  for (Index v = 0; v < uv.rows(); ++v) x.segment<2>(2 * v) = uv.row(v).transpose();
  run_rounds(std::move(coarse), res.range, schedule, fixed, cfg, 0, x, res.rounds, progress);
  for (int k = 1; k <= levels; ++k) {
    // Prolongation by the same Loop masks that made the finer target (Loop subdivision is linear in the
    // vertex data and depends only on the connectivity): the fine map starts as the subdivided coarse map,
    // so its Jacobians match the smoothed fine target (on Lilium, edge midpoints started the fine round at
    // 3.0e-4, this at 1.4e-4).
    mesh::TriMesh uv_mesh;
    uv_mesh.F = meshes[k - 1].F;
    uv_mesh.V = MatX3::Zero(meshes[k - 1].V.rows(), 3);
    for (Index v = 0; v < uv_mesh.V.rows(); ++v) uv_mesh.V.row(v).head<2>() = x.segment<2>(2 * v).transpose();
    const mesh::TriMesh uv_fine = mesh::loop_subdivide(uv_mesh, 1);
    VecX xf(2 * meshes[k].V.rows());
    for (Index v = 0; v < uv_fine.V.rows(); ++v) xf.segment<2>(2 * v) = uv_fine.V.row(v).head<2>().transpose();
    x = std::move(xf);
    if (progress) progress("curvature", -1, nullptr);
    run_rounds(make_level(meshes[k].V / L, meshes[k].F, cfg), res.range, {schedule.back()}, fixed, cfg, k, x,
               res.rounds, progress);
  }
  res.newton_seconds = newton_clock.seconds();
  res.uv.resize(res.V.rows(), 2);
  for (Index v = 0; v < res.V.rows(); ++v) res.uv.row(v) = L * x.segment<2>(2 * v).transpose();
  face_fields(res.V, res.F, res.uv, res.sigma0, res.sigma1, res.angle);
  res.feasibility = assess(res.V, res.F, res.uv, res.range, cfg["report"]["range_margin"].get<double>(),
                           cfg["report"]["sigma1_tolerance"].get<double>());
  return res;
}

}  // namespace inflatable::flatten
