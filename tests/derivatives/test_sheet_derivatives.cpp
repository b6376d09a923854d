// Finite-difference tests of the assembled two-sheet energy (membrane + pressure + attraction + bending) and of the
// nondimensional inflation problem the Newton solver sees.
#include <catch2/catch.hpp>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <random>

#include "inflatable/simulate/inflation_problem.hpp"
#include "../support/finite_difference.hpp"
#include "../support/structured_sheets.hpp"

using namespace inflatable;

namespace {
Eigen::MatrixXd dense(const solve::SparsityPattern& p, const std::vector<double>& v) {
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(p.n, p.n);
  for (Index j = 0; j < p.n; ++j)
    for (Index k = p.col_ptr[j]; k < p.col_ptr[j + 1]; ++k) {
      H(p.row_idx[k], j) += v[k];
      if (p.row_idx[k] != j) H(j, p.row_idx[k]) += v[k];
    }
  return H;
}

// A stretched, randomly perturbed state: mostly biaxially tense so no element sits on a state boundary.
VecX random_state(const sheet::InflatableSheet& s, unsigned seed, double stretch) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  VecX x = s.flat_state();
  for (Index n = 0; n < s.num_nodes(); ++n) {
    x[3 * n] = stretch * x[3 * n] + 0.05 * U(rng);
    x[3 * n + 1] = stretch * x[3 * n + 1] + 0.05 * U(rng);
    x[3 * n + 2] = 0.3 * U(rng);
  }
  return x;
}
}  // namespace

TEST_CASE("two-sheet energy: gradient and Hessian match finite differences", "[derivatives][sheet]") {
  sheet::SheetMesh m = testing::straight_channels(2, 2.0, 0.6, 3.0, 0.75, 2);
  sheet::SheetPhysics ph;
  ph.relax_eps = 0;
  ph.pressure = 0.3;
  ph.bending_stiffness = GENERATE(0.0, 0.5);  // with and without the hinge bending term
  ph.wall_tension_field = GENERATE(true, false);
  sheet::InflatableSheet s(m, ph);
  REQUIRE(s.num_wall_faces() > 0);
  REQUIRE(s.num_wall_faces() < s.num_faces());
  // attraction on the fused vertices towards random targets
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  MatX3 targets(m.num_vertices(), 3);
  std::vector<double> w(static_cast<std::size_t>(m.num_vertices()), 0.0);
  for (Index v = 0; v < m.num_vertices(); ++v) {
    targets.row(v) << m.V(v, 0) + 0.1 * U(rng), m.V(v, 1), 0.5 * U(rng);
    if (m.fused[v]) w[v] = 0.2;
  }
  s.set_attraction(targets, w);

  for (double stretch : {1.15, 0.9}) {  // mostly biaxial, then mixed (slack and wrinkled elements)
    const VecX x = random_state(s, 3, stretch);
    VecX g;
    s.gradient(x, g);
    testing::FdOptions opt;
    opt.label = "sheet gradient";
    opt.rel_tol = 1e-6;
    opt.steps = {1e-4, 1e-5, 1e-6};
    testing::check_gradient([&](const VecX& y) { return s.energy(y).total(); }, x, g, opt);

    std::vector<double> hv(static_cast<std::size_t>(s.hessian_pattern().nnz()), 0.0);
    s.hessian(x, hv);
    const Eigen::MatrixXd H = dense(s.hessian_pattern(), hv);
    opt.label = "sheet Hessian";
    opt.rel_tol = stretch > 1 ? 1e-6 : 1e-4;  // mixed states: a few elements near a switch
    testing::check_hessian(
        [&](const VecX& y) {
          VecX gy;
          s.gradient(y, gy);
          return gy;
        },
        x, H, opt);
  }
}

TEST_CASE("two-sheet energy: terms and volume", "[sheet]") {
  sheet::SheetMesh m = testing::straight_channels(2, 2.0, 0.6, 3.0, 0.75, 2);
  sheet::SheetPhysics ph;
  sheet::InflatableSheet s(m, ph);
  const VecX flat = s.flat_state();
  const auto t = s.energy(flat);
  CHECK(t.membrane == Approx(0).margin(1e-12));
  CHECK(t.pressure == Approx(0).margin(1e-12));
  CHECK(s.volume(flat) == Approx(0).margin(1e-12));
  // Lift every top tube node by h and lower every bottom one by h: the volume grows like
  // 2 h (tube area) away from the walls, and the pressure energy is -p V.
  VecX x = flat;
  for (Index v = 0; v < m.num_vertices(); ++v)
    if (!m.fused[v]) {
      x[3 * s.node(0, v) + 2] += 0.01;
      x[3 * s.node(1, v) + 2] -= 0.01;
    }
  const double V = s.volume(x);
  CHECK(V > 0);
  CHECK(s.energy(x).pressure == Approx(-ph.pressure * V).epsilon(1e-12));
  // Rigid motion leaves membrane energy and volume unchanged.
  Eigen::AngleAxisd R(0.7, Vec3(1, 2, 3).normalized());
  VecX y = x;
  for (Index n = 0; n < s.num_nodes(); ++n) y.segment<3>(3 * n) = R * x.segment<3>(3 * n) + Vec3(1, -2, 3);
  CHECK(s.energy(y).membrane == Approx(s.energy(x).membrane).epsilon(1e-7));
  CHECK(s.volume(y) == Approx(V).epsilon(1e-10));
}

TEST_CASE("inflation problem: scaled gradient and Hessian are consistent", "[derivatives][sheet]") {
  sheet::SheetMesh m = testing::straight_channels(2, 2.0, 0.6, 3.0, 0.75, 2);
  sheet::SheetPhysics ph;
  ph.relax_eps = 0;
  ph.pressure = 0.2;
  sheet::InflatableSheet s(m, ph);
  simulate::InflationProblem prob(s, {});
  const VecX xs = prob.to_scaled(random_state(s, 5, 1.12));
  prob.set_vars(xs);
  VecX g;
  prob.gradient(g);
  testing::FdOptions opt;
  opt.label = "problem gradient";
  opt.steps = {1e-5, 1e-6, 1e-7};
  testing::check_gradient(
      [&](const VecX& y) {
        prob.set_vars(y);
        return prob.energy();
      },
      xs, g, opt);
  prob.set_vars(xs);
  std::vector<double> hv(static_cast<std::size_t>(prob.hessian_pattern().nnz()), 0.0);
  prob.hessian(hv);
  opt.label = "problem Hessian";
  testing::check_hessian(
      [&](const VecX& y) {
        prob.set_vars(y);
        VecX gy;
        prob.gradient(gy);
        return gy;
      },
      xs, dense(prob.hessian_pattern(), hv), opt);
}

TEST_CASE("projected sheet Hessian is positive semi-definite without pressure", "[sheet]") {
  sheet::SheetMesh m = testing::straight_channels(2, 2.0, 0.6, 3.0, 0.75, 2);
  sheet::SheetPhysics ph;
  ph.pressure = 0.0;
  ph.bending_stiffness = 0.5;
  ph.compression_eps = 1e-3;
  sheet::InflatableSheet s(m, ph);
  const VecX x = random_state(s, 5, 0.95);  // partly compressed: the exact Hessian is indefinite
  std::vector<double> exact(static_cast<std::size_t>(s.hessian_pattern().nnz()), 0.0), proj = exact;
  s.hessian(x, exact, 1.0, false);
  s.hessian(x, proj, 1.0, true);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ee(dense(s.hessian_pattern(), exact)), ep(dense(s.hessian_pattern(), proj));
  const double scale = ee.eigenvalues().cwiseAbs().maxCoeff();
  INFO("exact min eigenvalue " << ee.eigenvalues().minCoeff() << ", projected " << ep.eigenvalues().minCoeff());
  CHECK(ee.eigenvalues().minCoeff() < -1e-6 * scale);
  CHECK(ep.eigenvalues().minCoeff() > -1e-10 * scale);
}

TEST_CASE("channel width estimate is exact for parallel channels", "[sheet]") {
  for (double w : {2.0, 5.0}) {
    sheet::SheetMesh m = testing::straight_channels(3, w, 1.0, 20.0, 0.5, 3);
    // tube strips of width w and length 20 bordered by fused rows; the sealed ends add their short edges
    const double expected = 2 * (3 * w * 20.0) / (3 * (2 * 20.0 + 2 * w));
    CHECK(sheet::channel_width_estimate(m) == Approx(expected).epsilon(1e-9));
  }
}
