// Flattening: the 2x2 SVD and its derivatives (random and nearly degenerate matrices), every term of the
// flattening energy (FD gradient and Hessian, alone and together), scale and rigid invariance, and the
// PSD projection.
#include <Eigen/Eigenvalues>
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "../support/finite_difference.hpp"
#include "inflatable/flatten/flatten_energy.hpp"
#include "inflatable/flatten/stretch_range.hpp"
#include "inflatable/geometry/svd2.hpp"
#include "inflatable/solve/sparse.hpp"

using namespace inflatable;
using namespace inflatable::flatten;
using inflatable::geometry::Scalar4;
using inflatable::geometry::svd2;
using inflatable::geometry::svd2_derivatives;
using inflatable::testing::check_gradient;
using inflatable::testing::check_hessian;
using inflatable::testing::FdOptions;

namespace {

Mat2 from_vec(const VecX& x) {
  Mat2 J;
  J << x[0], x[1], x[2], x[3];
  return J;
}
VecX to_vec(const Mat2& J) {
  VecX x(4);
  x << J(0, 0), J(0, 1), J(1, 0), J(1, 1);
  return x;
}
Mat2 rot(double a) {
  Mat2 R;
  R << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  return R;
}

// Selects one of the six derived scalars.
const Scalar4& pick(const geometry::Svd2Derivatives& d, int which) {
  switch (which) {
    case 0: return d.s0;
    case 1: return d.s1;
    case 2: return d.dir_u[0];
    case 3: return d.dir_u[1];
    case 4: return d.dir_v[0];
    default: return d.dir_v[1];
  }
}

void check_svd_derivatives(const Mat2& J, double rel_tol, double scale,
                           std::vector<double> steps = {1e-2, 1e-3, 1e-4, 1e-5}) {
  const VecX x = to_vec(J);
  const auto d = svd2_derivatives(J, true);
  REQUIRE_FALSE(d.degenerate);
  for (int which = 0; which < 6; ++which) {
    FdOptions o;
    o.rel_tol = rel_tol;
    o.scale = scale;
    o.steps = steps;
    o.label = "svd2 quantity " + std::to_string(which);
    check_gradient([&](const VecX& y) { return pick(svd2_derivatives(from_vec(y), false), which).v; }, x,
                   pick(d, which).g, o);
    check_hessian([&](const VecX& y) { return VecX(pick(svd2_derivatives(from_vec(y), true), which).g); }, x,
                  pick(d, which).h, o);
  }
}

// A small curved patch: an (n+1) x (n+1) grid on a saddle-paraboloid, diagonals alternating.
void curved_patch(int n, MatX3& V, MatX3i& F) {
  V.resize((n + 1) * (n + 1), 3);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const double x = i - 0.5 * n + 0.13 * std::sin(3.0 * j), y = j - 0.5 * n + 0.11 * std::cos(2.0 * i);
      V.row(j * (n + 1) + i) << x, y, 0.08 * (x * x - 0.5 * y * y) + 0.05 * x * y;
    }
  F.resize(2 * n * n, 3);
  int f = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      if ((i + j) % 2 == 0) {
        F.row(f++) << a, b, d;
        F.row(f++) << a, d, c;
      } else {
        F.row(f++) << a, b, c;
        F.row(f++) << b, d, c;
      }
    }
}

// Edge-adjacent face pairs with varied weights.
std::vector<StencilPair> adjacent_pairs(const MatX3i& F) {
  std::vector<StencilPair> s;
  for (Index f = 0; f < F.rows(); ++f)
    for (Index g = f + 1; g < F.rows(); ++g) {
      int shared = 0;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) shared += F(f, a) == F(g, b);
      if (shared == 2) s.push_back({static_cast<int>(f), static_cast<int>(g), 0.3 + 0.1 * double((f + g) % 7)});
    }
  return s;
}

std::vector<Mat2> random_shape_operators(Index m, std::mt19937& rng) {
  std::normal_distribution<double> n(0, 0.2);
  std::vector<Mat2> S(static_cast<std::size_t>(m));
  for (auto& s : S) {
    const double a = n(rng), b = n(rng), c = n(rng);
    s << a, b, b, c;
  }
  return S;
}

// A planar map stretched by ~1.45 across a slowly rotating direction, plus noise: every regime of the
// fit (inside, below and above the range) occurs.
VecX stretched_uv(const MatX3& V, std::mt19937& rng, double noise) {
  std::normal_distribution<double> n(0, noise);
  VecX x(2 * V.rows());
  for (Index v = 0; v < V.rows(); ++v) {
    const Vec2 p(V(v, 0), V(v, 1));
    const double ang = 0.3 + 0.1 * p.x();
    const Vec2 d(std::cos(ang), std::sin(ang));
    const Vec2 q = p + 0.45 * d * d.dot(p) + Vec2(n(rng), n(rng));
    x.segment<2>(2 * v) = q;
  }
  return x;
}

Eigen::MatrixXd dense_hessian(FlattenEnergy& e, bool project) {
  std::vector<double> vals;
  e.hessian(vals, project);
  const auto& p = e.hessian_pattern();
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(p.n, p.n);
  for (Index c = 0; c < p.n; ++c)
    for (Index k = p.col_ptr[c]; k < p.col_ptr[c + 1]; ++k) {
      H(p.row_idx[k], c) += vals[k];
      if (p.row_idx[k] != c) H(c, p.row_idx[k]) += vals[k];
    }
  return H;
}

}  // namespace

TEST_CASE("stretch range from the wall geometry matches the reference bounds", "[flatten][unit]") {
  CHECK(stretch_from_wall_fraction(0.2) == Approx(1.40985).epsilon(1e-5));
  CHECK(stretch_from_wall_fraction(0.1) == Approx(1.48598).epsilon(1e-5));
  CHECK(stretch_from_wall_fraction(0.0) == Approx(M_PI / 2));
  CHECK(stretch_from_wall_fraction(1.0) == Approx(1.0));
  for (double f : {0.0, 0.05, 0.146, 0.3, 0.9}) CHECK(wall_fraction_from_stretch(stretch_from_wall_fraction(f)) == Approx(f).margin(1e-12));
  ChannelGeometry g;
  g.spacing_mm = 20;
  g.min_seam_mm = 3;  // 15 % of the spacing: raises the lower wall fraction
  const StretchRange r = stretch_range(g, "test");
  CHECK(r.seam_limited);
  CHECK(r.wall_fraction_min == Approx(0.15));
  CHECK(r.sigma_max == Approx(stretch_from_wall_fraction(0.15)));
  g.min_seam_mm = 5;  // 25 % > wall_fraction_max
  CHECK_THROWS_WITH(stretch_range(g, "cfg.json"), Catch::Contains("exceeds wall_fraction_max"));
}

TEST_CASE("svd2 reconstructs J with rotations and a signed second singular value", "[flatten][unit]") {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, 1);
  for (int t = 0; t < 200; ++t) {
    Mat2 J;
    J << n(rng), n(rng), n(rng), n(rng);
    const auto s = svd2(J);
    Mat2 U, W;
    U << s.u0, s.u1;
    W << s.v0, s.v1;
    CHECK((U * Eigen::Vector2d(s.s0, s.s1).asDiagonal() * W.transpose() - J).norm() < 1e-12 * (1 + J.norm()));
    CHECK(U.determinant() == Approx(1.0));
    CHECK(W.determinant() == Approx(1.0));
    CHECK(s.s0 >= std::abs(s.s1) - 1e-14);
    CHECK((s.s1 < 0) == (J.determinant() < 0));
    const auto d = svd2_derivatives(J, false);
    CHECK(d.s0.v == Approx(s.s0));
    CHECK(d.dir_u[0].v == Approx(std::cos(2 * std::atan2(s.u0.y(), s.u0.x()))).margin(1e-12));
    CHECK(d.dir_v[1].v == Approx(std::sin(2 * std::atan2(s.v0.y(), s.v0.x()))).margin(1e-12));
  }
}

TEST_CASE("svd2 first and second derivatives match finite differences", "[flatten][derivatives]") {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 1);
  SECTION("random matrices") {
    for (int t = 0; t < 20; ++t) {
      Mat2 J;
      J << n(rng), n(rng), n(rng), n(rng);
      check_svd_derivatives(J, 1e-6, 1e-2);
    }
  }
  SECTION("nearly equal singular values") {
    for (double gap : {1e-2, 1e-3}) {
      const Mat2 J = rot(0.7) * Eigen::Vector2d(1.0 + gap, 1.0).asDiagonal() * rot(-0.3).transpose();
      // Derivatives grow like 1/gap^k: steps relative to the gap, where the quantities are still smooth.
      check_svd_derivatives(J, 1e-5, gap, {1e-1, 1e-2, 1e-3});
    }
  }
  SECTION("nearly singular and inverted") {
    check_svd_derivatives(rot(0.2) * Eigen::Vector2d(1.4, 1e-3).asDiagonal() * rot(1.1).transpose(), 1e-6, 1e-2, {1e-1, 1e-2, 1e-3});
    check_svd_derivatives(rot(-0.4) * Eigen::Vector2d(1.4, -0.6).asDiagonal() * rot(0.5).transpose(), 1e-6, 1e-2, {1e-1, 1e-2, 1e-3});
  }
  SECTION("isotropic J is reported degenerate, without NaN") {
    const auto d = svd2_derivatives(1.3 * rot(0.4), true);
    CHECK(d.degenerate);
    CHECK(d.s0.v == Approx(1.3));
    CHECK(d.s1.v == Approx(1.3));
    CHECK(d.dir_u[0].g.allFinite());
  }
}

TEST_CASE("flattening energy terms: finite-difference gradient and Hessian", "[flatten][derivatives]") {
  MatX3 V;
  MatX3i F;
  curved_patch(3, V, F);
  std::mt19937 rng(5);
  FlattenEnergy e(V, F, adjacent_pairs(F), random_shape_operators(F.rows(), rng), 1.40985, 1.48598);
  const VecX x = stretched_uv(V, rng, 0.08);
  struct Case {
    const char* name;
    FlattenWeights w;
  };
  const Case cases[] = {{"fit only", {0, 0, 0}},
                        {"stretch regularizer", {3.0, 0, 0}},
                        {"direction regularizer", {0, 2.0, 0}},
                        {"bending regularizer", {0, 0, 5.0}},
                        {"all terms", {1.0, 0.5, 2.0}}};
  for (const Case& c : cases) {
    DYNAMIC_SECTION(c.name) {
      e.set_weights(c.w);
      e.set_vars(x);
      const FlattenTerms t = e.terms();
      if (c.w.stretch > 0) CHECK(t.stretch > 0);
      if (c.w.direction > 0) CHECK(t.direction > 0);
      if (c.w.bending > 0) CHECK(t.bending > 0);
      CHECK(t.fit > 0);
      VecX g;
      e.gradient(g);
      const Eigen::MatrixXd H = dense_hessian(e, false);
      auto f = [&](const VecX& y) {
        e.set_vars(y);
        return e.energy();
      };
      auto gf = [&](const VecX& y) {
        e.set_vars(y);
        VecX gy;
        e.gradient(gy);
        return gy;
      };
      FdOptions o;
      o.rel_tol = 1e-6;
      // The fit is piecewise quadratic in s0 (inside / outside the range): steps small enough that no
      // face crosses a range bound during the differences.
      o.steps = {1e-4, 1e-5, 1e-6};
      o.label = std::string("flatten ") + c.name;
      check_gradient(f, x, g, o);
      check_hessian(gf, x, H, o);
    }
  }
}

TEST_CASE("flattening energy is invariant under scaling of the target and rigid motions of the plane",
          "[flatten][unit]") {
  MatX3 V;
  MatX3i F;
  curved_patch(3, V, F);
  std::mt19937 rng(9);
  const auto S = random_shape_operators(F.rows(), rng);
  const auto pairs = adjacent_pairs(F);
  const FlattenWeights w{1.0, 0.5, 2.0};
  FlattenEnergy e(V, F, pairs, S, 1.40985, 1.48598);
  e.set_weights(w);
  const VecX x = stretched_uv(V, rng, 0.05);
  e.set_vars(x);
  const double E0 = e.energy();
  // Target and map scaled by 7 (the shape operator by 1/7): the same energy.
  std::vector<Mat2> S7 = S;
  for (auto& s : S7) s /= 7.0;
  FlattenEnergy e7(7.0 * V, F, pairs, S7, 1.40985, 1.48598);
  e7.set_weights(w);
  e7.set_vars(7.0 * x);
  CHECK(e7.energy() == Approx(E0).epsilon(1e-12));
  // Rotating and translating the plane.
  VecX xr = x;
  const Mat2 R = rot(0.9);
  for (Index v = 0; v < V.rows(); ++v) xr.segment<2>(2 * v) = R * x.segment<2>(2 * v) + Vec2(3.0, -2.0);
  e.set_vars(xr);
  CHECK(e.energy() == Approx(E0).epsilon(1e-12));
}

TEST_CASE("projected flattening Hessian is positive semi-definite", "[flatten][unit]") {
  MatX3 V;
  MatX3i F;
  curved_patch(3, V, F);
  std::mt19937 rng(3);
  FlattenEnergy e(V, F, adjacent_pairs(F), random_shape_operators(F.rows(), rng), 1.40985, 1.48598);
  e.set_weights({1.0, 0.5, 2.0});
  e.set_vars(stretched_uv(V, rng, 0.25));
  const Eigen::MatrixXd H = dense_hessian(e, false), Hp = dense_hessian(e, true);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(H), esp(Hp);
  CHECK(es.eigenvalues().minCoeff() < -1e-8 * es.eigenvalues().maxCoeff());  // the exact one is indefinite here
  CHECK(esp.eigenvalues().minCoeff() > -1e-10 * esp.eigenvalues().maxCoeff());
}
