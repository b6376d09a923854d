// Discrete-shells bending hinges: exact derivatives of the dihedral angle, the assembled two-sheet energy
// with bending, rigid-motion invariance and the cylinder closed form.
// GCC 12 reports a false -Warray-bounds inside Eigen for the 1-element Jacobian of check_gradient here.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Warray-bounds"
#endif
#include <catch2/catch.hpp>
#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "inflatable/sheet/bending.hpp"
#include "inflatable/sheet/inflatable_sheet.hpp"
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

using Mat34 = Eigen::Matrix<double, 3, 4>;
Mat34 unpack(const VecX& y) {
  Mat34 X;
  for (int k = 0; k < 4; ++k) X.col(k) = y.segment<3>(3 * k);
  return X;
}
VecX pack(const Mat34& X) {
  VecX y(12);
  for (int k = 0; k < 4; ++k) y.segment<3>(3 * k) = X.col(k);
  return y;
}
// Hinge with edge x0 = (0,0,0) -> x1 = (1,0,0), wings folded by `theta` (x2 at +y, x3 at -y), perturbed.
Mat34 hinge(double theta, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  Mat34 X;
  X.col(0) = Vec3(0, 0, 0);
  X.col(1) = Vec3(1, 0, 0);
  X.col(2) = Vec3(0.4, 0.8, 0);
  X.col(3) = Vec3(0.6, -0.7 * std::cos(theta), 0.7 * std::sin(theta));
  for (int k = 0; k < 4; ++k) X.col(k) += noise * Vec3(U(rng), U(rng), U(rng));
  return X;
}

// Flat rectangle [0, a] x [0, b] on an nx x ny grid, alternating diagonals; boundary vertices fused.
sheet::SheetMesh grid(double a, double b, int nx, int ny) {
  sheet::SheetMesh m;
  m.V.resize(Index(nx + 1) * (ny + 1), 2);
  m.fused.assign(static_cast<std::size_t>((nx + 1) * (ny + 1)), 0);
  auto id = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      m.V.row(id(i, j)) << a * i / nx, b * j / ny;
      m.fused[id(i, j)] = (i == 0 || j == 0 || i == nx || j == ny) ? 1 : 0;
    }
  m.F.resize(2 * nx * ny, 3);
  Index f = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int p = id(i, j), q = id(i + 1, j), r = id(i + 1, j + 1), s = id(i, j + 1);
      if ((i + j) % 2 == 0) {
        m.F.row(f++) << p, q, r;
        m.F.row(f++) << p, r, s;
      } else {
        m.F.row(f++) << p, q, s;
        m.F.row(f++) << q, r, s;
      }
    }
  return m;
}
}  // namespace

TEST_CASE("dihedral angle: value, gradient and Hessian", "[derivatives][bending]") {
  // Value: folding the x3 wing by theta gives a bending angle of +-theta.
  for (double t : {0.0, 0.3, -1.2, 2.5, 3.1}) CHECK(std::abs(sheet::dihedral_angle(hinge(t, 0, 1), nullptr, nullptr)) == Approx(std::abs(t)).margin(1e-12));
  int seed = 1;
  for (double t : {0.0, 1e-4, 0.7, -2.0, 3.0}) {
    const Mat34 X = hinge(t, 0.05, ++seed);
    sheet::Vec12 g;
    sheet::Mat12 H;
    sheet::dihedral_angle(X, &g, &H);
    testing::FdOptions opt;
    opt.label = "theta gradient at " + std::to_string(t);
    opt.steps = {1e-3, 1e-4, 1e-5};
    testing::check_gradient([&](const VecX& y) { return sheet::dihedral_angle(unpack(y), nullptr, nullptr); }, pack(X), g, opt);
    opt.label = "theta Hessian at " + std::to_string(t);
    testing::check_hessian(
        [&](const VecX& y) {
          sheet::Vec12 gy;
          sheet::dihedral_angle(unpack(y), &gy, nullptr);
          return VecX(gy);
        },
        pack(X), Eigen::MatrixXd(H), opt);
    // Translation invariance of the derivative: the four node gradients sum to zero.
    CHECK((g.segment<3>(0) + g.segment<3>(3) + g.segment<3>(6) + g.segment<3>(9)).norm() < 1e-12);
  }
}

TEST_CASE("two-sheet energy with bending: gradient and Hessian match finite differences", "[derivatives][bending]") {
  sheet::SheetMesh m = testing::straight_channels(2, 2.0, 0.6, 3.0, 0.75, 2);
  sheet::SheetPhysics ph;
  ph.relax_eps = 0;
  ph.pressure = 0.3;
  ph.bending = true;
  ph.thickness = 0.3;  // thicker film: the bending term is a visible part of the derivative
  ph.wall_bending_factor = 8.0;
  sheet::InflatableSheet s(m, ph);
  REQUIRE(s.num_hinges() > 0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-1, 1);
  VecX x = s.flat_state();
  for (Index n = 0; n < s.num_nodes(); ++n) {
    x[3 * n] = 1.15 * x[3 * n] + 0.05 * U(rng);
    x[3 * n + 1] = 1.15 * x[3 * n + 1] + 0.05 * U(rng);
    x[3 * n + 2] = 0.3 * U(rng);
  }
  CHECK(s.energy(x).bending > 0);
  VecX g;
  s.gradient(x, g);
  testing::FdOptions opt;
  opt.label = "sheet+bending gradient";
  opt.steps = {1e-4, 1e-5, 1e-6};
  testing::check_gradient([&](const VecX& y) { return s.energy(y).total(); }, x, g, opt);
  std::vector<double> hv(static_cast<std::size_t>(s.hessian_pattern().nnz()), 0.0);
  s.hessian(x, hv);
  opt.label = "sheet+bending Hessian";
  testing::check_hessian(
      [&](const VecX& y) {
        VecX gy;
        s.gradient(y, gy);
        return gy;
      },
      x, dense(s.hessian_pattern(), hv), opt);

  // Bending alone (membrane and pressure off by comparison with a bending-free sheet).
  sheet::SheetPhysics p0 = ph;
  p0.bending = false;
  sheet::InflatableSheet s0(m, p0);
  const double eb = s.energy(x).total() - s0.energy(x).total();
  CHECK(eb == Approx(s.energy(x).bending).epsilon(1e-10));

  // Rigid motion leaves the bending energy unchanged; the flat sheet has none.
  Eigen::AngleAxisd R(0.7, Vec3(1, 2, 3).normalized());
  VecX y = x;
  for (Index n = 0; n < s.num_nodes(); ++n) y.segment<3>(3 * n) = R * x.segment<3>(3 * n) + Vec3(1, -2, 3);
  CHECK(s.energy(y).bending == Approx(s.energy(x).bending).epsilon(1e-10));
  CHECK(s.energy(s.flat_state()).bending == Approx(0).margin(1e-14));
}

TEST_CASE("bending: a strip rolled into a cylinder has energy D/2 A / R^2", "[bending][validation]") {
  // Both sheets rolled onto the same cylinder of radius R (axis along x): every edge carries 2 D (two films,
  // wall factor 2), so the bending energy should approach 2 * D/2 * A / R^2.
  const double a = 4.0, b = 3.0, R = 2.0;
  sheet::SheetPhysics ph;
  ph.bending = true;
  ph.wall_bending_factor = 2.0;
  const double D = sheet::plate_bending_stiffness(ph.youngs_modulus, ph.thickness, ph.bending_poisson);
  CHECK(D == Approx(300.0 * 0.075 * 0.075 * 0.075 / 9.0));
  const double expected = D * a * b / (R * R);
  double prev_err = 1e300;
  for (int n : {4, 8, 16, 32}) {
    sheet::SheetMesh m = grid(a, b, n, n);
    sheet::InflatableSheet s(m, ph);
    MatX3 P(m.num_vertices(), 3);
    for (Index v = 0; v < m.num_vertices(); ++v) {
      const double phi = m.V(v, 1) / R;
      P.row(v) << m.V(v, 0), R * std::sin(phi), R * (1 - std::cos(phi));
    }
    const double E = s.energy(s.state_from_positions(P)).bending;
    const double err = std::abs(E / expected - 1.0);
    INFO("n = " << n << ": E / (D A / R^2) = " << E / expected);
    if (testing::fd_verbose()) std::printf("[cyl] n=%d ratio=%.6f\n", n, E / expected);
    CHECK(err < std::max(0.05, 1.1 * prev_err));  // converges (or stays within 5 %)
    prev_err = err;
  }
  CHECK(prev_err < 0.02);
}
