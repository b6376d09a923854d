// Membrane element: closed-form values, FD gradient/Hessian in each tension-field state, eps terms,
// C^1 continuity across the state transitions, invariances.
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <utility>

#include "../support/finite_difference.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/sheet/membrane.hpp"

using namespace inflatable;
using namespace inflatable::sheet;
using inflatable::testing::check_gradient;
using inflatable::testing::check_hessian;
using inflatable::testing::FdOptions;

namespace {

struct Tri {
  Vec2 p[3];
  RestTriangle r;
};

double uniform(std::mt19937& rng, double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }

// A well-shaped random rest triangle of size ~1 mm (quality 4 sqrt(3) A / sum l^2 >= 0.5).
Tri random_rest(std::mt19937& rng) {
  for (;;) {
    Tri t;
    for (auto& q : t.p) q = Vec2(uniform(rng, -1, 1), uniform(rng, -1, 1));
    Mat2 M;
    M << t.p[1] - t.p[0], t.p[2] - t.p[0];
    double a = 0.5 * M.determinant();
    if (a < 0) {
      std::swap(t.p[1], t.p[2]);
      a = -a;
    }
    const double l2 = (t.p[1] - t.p[0]).squaredNorm() + (t.p[2] - t.p[1]).squaredNorm() + (t.p[0] - t.p[2]).squaredNorm();
    if (a < 0.2 || 4.0 * std::sqrt(3.0) * a / l2 < 0.5) continue;
    t.r = make_rest_triangle(t.p[0], t.p[1], t.p[2]);
    return t;
  }
}

Mat3 random_rotation(std::mt19937& rng) {
  Eigen::Vector4d q;
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 4; ++i) q[i] = n(rng);
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
}

// 3x2 F with singular values (s0, s1): in-plane rotation by theta, embedded by the rotation R.
Mat32 make_F(double s0, double s1, double theta, const Mat3& R) {
  Mat2 V;
  V << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  return R.leftCols<2>() * Eigen::Vector2d(s0, s1).asDiagonal() * V.transpose();
}

// Deformed corners realising F exactly: x_a = F p_a + t.
Mat3 corners(const Mat32& F, const Tri& t, const Vec3& shift) {
  Mat3 X;
  for (int a = 0; a < 3; ++a) X.col(a) = F * t.p[a] + shift;
  return X;
}

Mat3 unflat(const Eigen::VectorXd& x) { return Eigen::Map<const Mat3>(x.data()); }
Eigen::VectorXd flat(const Mat3& X) { return Eigen::Map<const Vec9>(X.data()); }

// dC = F^T dF + dF^T F for a corner perturbation dX.
Mat2 delta_C(const Mat3& X, const RestTriangle& r, const Vec9& dx) {
  const Mat32 F = X * r.D.transpose();
  const Mat32 dF = Eigen::Map<const Mat3>(dx.data()) * r.D.transpose();
  return F.transpose() * dF + dF.transpose() * F;
}

void fd_check_element(const Mat3& X, const Tri& t, const MembraneParams& p, const std::string& label) {
  auto f = [&](const Eigen::VectorXd& x) { return membrane_element(unflat(x), t.r, p, nullptr, nullptr); };
  auto g = [&](const Eigen::VectorXd& x) {
    Vec9 gr;
    membrane_element(unflat(x), t.r, p, &gr, nullptr);
    return Eigen::VectorXd(gr);
  };
  Vec9 grad;
  Mat9 hess;
  membrane_element(X, t.r, p, &grad, &hess);
  FdOptions opt;
  opt.require_h2 = true;
  opt.label = label + " gradient";
  check_gradient(f, flat(X), grad, opt);
  opt.label = label + " Hessian";
  check_hessian(g, flat(X), hess, opt);
}

struct StateCase {
  const char* name;
  TensionState state;
  bool tension_field;
};

// Random singular values robustly inside a state.
Vec2 random_stretches(std::mt19937& rng, TensionState s, bool tension_field) {
  if (!tension_field) {
    const double a = uniform(rng, 0.6, 1.5), b = uniform(rng, 0.6, 1.5);
    return Vec2(std::max(a, b), std::min(a, b));
  }
  switch (s) {
    case TensionState::Slack: {
      const double s0 = uniform(rng, 0.5, 0.9);
      return Vec2(s0, uniform(rng, 0.3, s0));
    }
    case TensionState::Uniaxial: {
      const double s0 = uniform(rng, 1.1, 1.6);
      return Vec2(s0, uniform(rng, 0.3, 0.85 / std::sqrt(s0)));
    }
    case TensionState::Biaxial:
    default: {
      const double s0 = uniform(rng, 1.2, 1.6);
      return Vec2(s0, uniform(rng, 1.1 / std::sqrt(s0), s0));
    }
  }
}

}  // namespace

TEST_CASE("make_rest_triangle: barycentric gradients and orientation check", "[membrane]") {
  std::mt19937 rng(1);
  const Tri t = random_rest(rng);
  // Columns of D sum to zero; sum_a p_a D_a^T = I (F = I for the undeformed flat sheet).
  CHECK((t.r.D.rowwise().sum()).norm() < 1e-14);
  Mat2 PD = Mat2::Zero();
  for (int a = 0; a < 3; ++a) PD += t.p[a] * t.r.D.col(a).transpose();
  CHECK((PD - Mat2::Identity()).norm() < 1e-13);
  const RestTriangle unit = make_rest_triangle(Vec2(0, 0), Vec2(2, 0), Vec2(0, 1));
  CHECK(unit.area == Approx(1.0));
  CHECK_THROWS_AS(make_rest_triangle(Vec2(0, 0), Vec2(0, 1), Vec2(2, 0)), Error);  // clockwise
  CHECK_THROWS_AS(make_rest_triangle(Vec2(0, 0), Vec2(1, 1), Vec2(2, 2)), Error);  // degenerate
  try {
    make_rest_triangle(Vec2(0, 0), Vec2(0, 1), Vec2(2, 0));
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Internal);
  }
}

TEST_CASE("sym_eig2 matches Eigen's solver", "[membrane]") {
  std::mt19937 rng(2);
  for (int trial = 0; trial < 200; ++trial) {
    Mat2 C;
    const double b = trial % 10 == 0 ? 0.0 : uniform(rng, -1, 1);
    C << uniform(rng, 0.1, 3), b, b, uniform(rng, 0.1, 3);
    if (trial % 50 == 0) C << 1.3, 0, 0, 1.3;  // isotropic
    const SymEig2 e = sym_eig2(C);
    Eigen::SelfAdjointEigenSolver<Mat2> ref(C);
    CHECK(e.lambda[0] == Approx(ref.eigenvalues()[1]).epsilon(1e-13));
    CHECK(e.lambda[1] == Approx(ref.eigenvalues()[0]).epsilon(1e-12));
    CHECK((C * e.q1 - e.lambda[0] * e.q1).norm() < 1e-13);
    CHECK((C * e.q2 - e.lambda[1] * e.q2).norm() < 1e-13);
    CHECK(std::abs(e.q1.dot(e.q2)) < 1e-15);
    CHECK(e.gap == Approx(e.lambda[0] - e.lambda[1]).margin(1e-13));
  }
}

TEST_CASE("membrane density in closed form for known F", "[membrane]") {
  const MembraneParams p{3.75, 1e-6, true};
  const double k = p.stiffness;
  std::mt19937 rng(3);
  const Tri t = random_rest(rng);
  const Mat3 R = random_rotation(rng);
  const Vec3 shift(0.3, -2.0, 5.0);
  auto energy = [&](double s0, double s1, const MembraneParams& pp, TensionState* st) {
    return membrane_element(corners(make_F(s0, s1, 0.7, R), t, shift), t.r, pp, nullptr, nullptr, st);
  };
  TensionState st;
  SECTION("uniaxial boundary F = diag(s, 1/sqrt(s))") {
    for (double s : {1.1, 1.5, 2.0}) {
      const double expected = t.r.area * k * (s * s + 2.0 / s - 3.0);
      CHECK(energy(s, 1.0 / std::sqrt(s), p, &st) == Approx(expected).epsilon(1e-12));
      // Same value from the full neo-Hookean formula on the boundary.
      MembraneParams nh = p;
      nh.tension_field = false;
      CHECK(energy(s, 1.0 / std::sqrt(s), nh, &st) == Approx(expected).epsilon(1e-12));
    }
  }
  SECTION("uniaxial: independent of the transverse stretch") {
    const double expected = t.r.area * k * (1.96 + 2.0 / 1.4 - 3.0);
    CHECK(energy(1.4, 0.5, p, &st) == Approx(expected).epsilon(1e-12));
    CHECK(st == TensionState::Uniaxial);
    CHECK(energy(1.4, 0.2, p, &st) == Approx(expected).epsilon(1e-12));
  }
  SECTION("biaxial") {
    const double expected = t.r.area * k * (1.44 + 1.21 + 1.0 / (1.44 * 1.21) - 3.0);
    CHECK(energy(1.2, 1.1, p, &st) == Approx(expected).epsilon(1e-12));
    CHECK(st == TensionState::Biaxial);
  }
  SECTION("slack, and the full neo-Hookean in compression") {
    CHECK(energy(0.9, 0.8, p, &st) == 0.0);
    CHECK(st == TensionState::Slack);
    MembraneParams nh = p;
    nh.tension_field = false;
    const double expected = t.r.area * k * (0.81 + 0.64 + 1.0 / (0.81 * 0.64) - 3.0);
    CHECK(expected > 0.1);
    CHECK(energy(0.9, 0.8, nh, &st) == Approx(expected).epsilon(1e-12));
    CHECK(st == TensionState::Biaxial);
  }
  SECTION("rest state has zero energy in both models") {
    CHECK(std::abs(energy(1.0, 1.0, p, &st)) < 1e-14);
    MembraneParams nh = p;
    nh.tension_field = false;
    CHECK(std::abs(energy(1.0, 1.0, nh, &st)) < 1e-13);
  }
  SECTION("principal stretches and tension state helpers") {
    const Mat3 X = corners(make_F(1.4, 0.5, 0.3, R), t, shift);
    const Vec2 s = principal_stretches(X, t.r);
    CHECK(s[0] == Approx(1.4).epsilon(1e-13));
    CHECK(s[1] == Approx(0.5).epsilon(1e-12));
    CHECK(tension_state(X, t.r) == TensionState::Uniaxial);
    CHECK(tension_state(corners(make_F(0.9, 0.8, 0.3, R), t, shift), t.r) == TensionState::Slack);
    CHECK(tension_state(corners(make_F(1.3, 1.2, 0.3, R), t, shift), t.r) == TensionState::Biaxial);
  }
}

TEST_CASE("membrane density derivatives in C (FD)", "[membrane][derivatives]") {
  std::mt19937 rng(4);
  MembraneParams p{3.75, 0.0, true};
  const StateCase cases[] = {{"uniaxial", TensionState::Uniaxial, true},
                             {"biaxial", TensionState::Biaxial, true},
                             {"neo-Hookean", TensionState::Biaxial, false}};
  for (const auto& sc : cases) {
    p.tension_field = sc.tension_field;
    for (int trial = 0; trial < 10; ++trial) {
      const Vec2 s = random_stretches(rng, sc.state, sc.tension_field);
      const Mat32 F = make_F(s[0], s[1], uniform(rng, 0, 3.14), random_rotation(rng));
      const Mat2 C = F.transpose() * F;
      const Eigen::VectorXd v = sym_to_vec(C);
      auto f = [&](const Eigen::VectorXd& w) { return membrane_density(vec_to_sym(w), p, false).psi; };
      auto g = [&](const Eigen::VectorXd& w) {
        return Eigen::VectorXd(sym_to_vec(membrane_density(vec_to_sym(w), p, false).dpsi_dC));
      };
      const MembraneDensity d = membrane_density(C, p, true);
      REQUIRE(d.state == sc.state);
      FdOptions opt;
      opt.require_h2 = true;
      opt.label = std::string("density ") + sc.name + " dpsi/dC";
      check_gradient(f, v, sym_to_vec(d.dpsi_dC), opt);
      opt.label = std::string("density ") + sc.name + " d2psi/dC2";
      check_hessian(g, v, d.d2psi_dC2, opt);
      // apply_density_hessian is the same linear map.
      const Mat2 dC = vec_to_sym(Vec3(0.3, -0.2, 0.5));
      CHECK((sym_to_vec(apply_density_hessian(d, dC)) - d.d2psi_dC2 * sym_to_vec(dC)).norm() < 1e-14);
    }
  }
}

TEST_CASE("membrane element FD gradient and Hessian in each state", "[membrane][derivatives]") {
  std::mt19937 rng(5);
  const StateCase cases[] = {{"uniaxial", TensionState::Uniaxial, true},
                             {"biaxial", TensionState::Biaxial, true},
                             {"neo-Hookean (tension_field=false)", TensionState::Biaxial, false}};
  for (const auto& sc : cases) {
    MembraneParams p{3.75, 0.0, sc.tension_field};  // eps = 0: the Hessian is the exact second derivative
    for (int trial = 0; trial < 8; ++trial) {
      const Tri t = random_rest(rng);
      const Vec2 s = random_stretches(rng, sc.state, sc.tension_field);
      const Mat3 X = corners(make_F(s[0], s[1], uniform(rng, 0, 3.14), random_rotation(rng)), t,
                             Vec3(uniform(rng, -2, 2), uniform(rng, -2, 2), uniform(rng, -2, 2)));
      TensionState st;
      const double E = membrane_element(X, t.r, p, nullptr, nullptr, &st);
      REQUIRE(st == sc.state);
      CHECK(E > 0.0);
      fd_check_element(X, t, p, sc.name);
    }
  }
  SECTION("compressed neo-Hookean") {
    MembraneParams p{3.75, 0.0, false};
    const Tri t = random_rest(rng);
    const Mat3 X = corners(make_F(0.8, 0.6, 0.4, random_rotation(rng)), t, Vec3(1, 2, 3));
    fd_check_element(X, t, p, "neo-Hookean compressed");
  }
  SECTION("biaxial with one compressed direction") {
    MembraneParams p{3.75, 0.0, true};
    const Tri t = random_rest(rng);
    const Mat3 X = corners(make_F(1.5, 0.95, 0.4, random_rotation(rng)), t, Vec3(1, 2, 3));
    REQUIRE(tension_state(X, t.r) == TensionState::Biaxial);
    fd_check_element(X, t, p, "biaxial, s1 < 1");
  }
}

TEST_CASE("membrane with compression stiffness: FD gradient and Hessian in all three states", "[membrane][derivatives]") {
  std::mt19937 rng(15);
  for (TensionState state : {TensionState::Slack, TensionState::Uniaxial, TensionState::Biaxial}) {
    MembraneParams p{3.75, 0.0, true};
    p.compression_eps = 1e-3;
    MembraneParams pure = p;
    pure.compression_eps = 0.0;
    MembraneParams nh{3.75 * 1e-3, 0.0, false};
    for (int trial = 0; trial < 6; ++trial) {
      const Tri t = random_rest(rng);
      const Vec2 s = random_stretches(rng, state, true);
      const Mat3 X = corners(make_F(s[0], s[1], uniform(rng, 0, 3.14), random_rotation(rng)), t,
                             Vec3(uniform(rng, -2, 2), uniform(rng, -2, 2), uniform(rng, -2, 2)));
      TensionState st;
      const double E = membrane_element(X, t.r, p, nullptr, nullptr, &st);
      REQUIRE(st == state);
      // energy = relaxed + eps_c x unrelaxed
      CHECK(E == Approx(membrane_element(X, t.r, pure, nullptr, nullptr) + membrane_element(X, t.r, nh, nullptr, nullptr))
                     .epsilon(1e-12));
      CHECK(E > 0.0);  // even slack elements store energy now
      fd_check_element(X, t, p, "compression stiffness");
    }
  }
}

TEST_CASE("membrane slack state: zero energy and gradient, eps-Hessian of the stated form", "[membrane][derivatives]") {
  std::mt19937 rng(6);
  for (int trial = 0; trial < 10; ++trial) {
    const Tri t = random_rest(rng);
    const Vec2 s = random_stretches(rng, TensionState::Slack, true);
    const Mat3 X = corners(make_F(s[0], s[1], uniform(rng, 0, 3.14), random_rotation(rng)), t, Vec3(1, -1, 2));
    const MembraneParams p{3.75, 1e-6, true};
    Vec9 g;
    Mat9 H;
    TensionState st;
    const double E = membrane_element(X, t.r, p, &g, &H, &st);
    REQUIRE(st == TensionState::Slack);
    CHECK(E == 0.0);
    CHECK(g.isZero(0.0));
    // Guard: the eps Hessian is not zero, and is PSD.
    REQUIRE(H.cwiseAbs().maxCoeff() > 1e-9);
    Eigen::SelfAdjointEigenSolver<Mat9> eig(H);
    CHECK(eig.eigenvalues().minCoeff() >= -1e-14 * eig.eigenvalues().maxCoeff());
    // dX^T H dY = A eps k (tr dC_x tr dC_y + dC_x : dC_y)
    for (int k = 0; k < 5; ++k) {
      const Vec9 dx = Vec9::Random(), dy = Vec9::Random();
      const Mat2 Cx = delta_C(X, t.r, dx), Cy = delta_C(X, t.r, dy);
      const double expected =
          t.r.area * p.relax_eps * p.stiffness * (Cx.trace() * Cy.trace() + (Cx.array() * Cy.array()).sum());
      CHECK(dx.dot(H * dy) == Approx(expected).epsilon(1e-12));
    }
    // Without eps the slack Hessian vanishes.
    const MembraneParams p0{3.75, 0.0, true};
    membrane_element(X, t.r, p0, nullptr, &H);
    CHECK(H.isZero(0.0));
  }
}

TEST_CASE("membrane eps terms touch only the Hessian, as stated", "[membrane][derivatives]") {
  std::mt19937 rng(7);
  const double eps = 1e-3;  // large enough to measure the difference accurately
  for (const TensionState s : {TensionState::Uniaxial, TensionState::Biaxial}) {
    for (int trial = 0; trial < 5; ++trial) {
      const Tri t = random_rest(rng);
      const Vec2 sig = random_stretches(rng, s, true);
      const Mat3 X = corners(make_F(sig[0], sig[1], uniform(rng, 0, 3.14), random_rotation(rng)), t, Vec3::Zero());
      const MembraneParams pe{3.75, eps, true}, p0{3.75, 0.0, true};
      Vec9 ge, g0;
      Mat9 He, H0;
      const double Ee = membrane_element(X, t.r, pe, &ge, &He);
      const double E0 = membrane_element(X, t.r, p0, &g0, &H0);
      CHECK(Ee == E0);
      CHECK(ge == g0);
      const Mat9 dH = He - H0;
      if (s == TensionState::Biaxial) {
        CHECK(dH.isZero(0.0));
        continue;
      }
      // Uniaxial: dX^T dH dY = A eps k (q2^T dC_x q2)(q2^T dC_y q2), q2 = eigenvector of the smaller eigenvalue.
      const Mat32 F = X * t.r.D.transpose();
      Eigen::SelfAdjointEigenSolver<Mat2> es(F.transpose() * F);
      const Vec2 q2 = es.eigenvectors().col(0);
      REQUIRE(dH.cwiseAbs().maxCoeff() > 1e-6);
      for (int k = 0; k < 5; ++k) {
        const Vec9 dx = Vec9::Random(), dy = Vec9::Random();
        const double a = q2.dot(delta_C(X, t.r, dx) * q2), b = q2.dot(delta_C(X, t.r, dy) * q2);
        const double expected = t.r.area * eps * pe.stiffness * a * b;
        CHECK(dx.dot(dH * dy) == Approx(expected).epsilon(1e-9).margin(1e-12 * H0.norm()));
      }
      Eigen::SelfAdjointEigenSolver<Mat9> eig(dH);
      CHECK(eig.eigenvalues().minCoeff() >= -1e-12 * H0.norm());  // the added term is PSD (rank one)
    }
  }
}

TEST_CASE("membrane density is C^1 across the state transitions", "[membrane]") {
  const MembraneParams p{3.75, 1e-6, true};
  std::mt19937 rng(8);
  const double delta = 1e-9;
  auto C_of = [](double l1, double l2, double theta) {
    Mat2 Q;
    Q << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
    return Mat2(Q * Eigen::Vector2d(l1, l2).asDiagonal() * Q.transpose());
  };
  for (int trial = 0; trial < 20; ++trial) {
    const double theta = uniform(rng, 0, 3.14);
    {  // uniaxial <-> biaxial at lambda_2 = lambda_1^{-1/2}
      const double l1 = uniform(rng, 1.05, 3.0);
      const double l2 = 1.0 / std::sqrt(l1);
      const MembraneDensity below = membrane_density(C_of(l1, l2 * (1 - delta), theta), p, false);
      const MembraneDensity above = membrane_density(C_of(l1, l2 * (1 + delta), theta), p, false);
      REQUIRE(below.state == TensionState::Uniaxial);
      REQUIRE(above.state == TensionState::Biaxial);
      CHECK(below.psi > 1e-3);
      CHECK(below.psi == Approx(above.psi).epsilon(1e-7));
      CHECK((below.dpsi_dC - above.dpsi_dC).norm() < 1e-7 * p.stiffness);
      CHECK(below.dpsi_dC.norm() > 1e-2);  // guard: a nonzero derivative is being compared
    }
    {  // slack <-> uniaxial at lambda_1 = 1 (lambda_2 < 1)
      const double l2 = uniform(rng, 0.2, 0.9);
      const MembraneDensity below = membrane_density(C_of(1 - 1e-6, l2, theta), p, false);
      const MembraneDensity above = membrane_density(C_of(1 + 1e-6, l2, theta), p, false);
      REQUIRE(below.state == TensionState::Slack);
      REQUIRE(above.state == TensionState::Uniaxial);
      // psi ~ (3/8) (l1 - 1)^2 and dpsi/dC ~ (3/2) k (l1 - 1): both vanish continuously at the boundary.
      CHECK(above.psi > -1e-14);
      CHECK(above.psi < 1e-11);
      CHECK(above.dpsi_dC.norm() < 1e-5);
      CHECK(above.dpsi_dC.norm() > 1e-7);  // the gradient really switches on (linearly in l1 - 1)
    }
  }
}

TEST_CASE("membrane element invariances", "[membrane]") {
  std::mt19937 rng(9);
  const MembraneParams p{3.75, 1e-6, true};
  for (const TensionState s : {TensionState::Uniaxial, TensionState::Biaxial}) {
    for (int trial = 0; trial < 5; ++trial) {
      const Tri t = random_rest(rng);
      const Vec2 sig = random_stretches(rng, s, true);
      const Mat3 X = corners(make_F(sig[0], sig[1], uniform(rng, 0, 3.14), random_rotation(rng)), t, Vec3(1, 2, 3));
      Vec9 g;
      Mat9 H;
      const double E = membrane_element(X, t.r, p, &g, &H);
      REQUIRE(g.norm() > 1e-3);
      // Translation invariance: the corner gradients sum to zero and H annihilates translations.
      const Vec3 gsum = g.segment<3>(0) + g.segment<3>(3) + g.segment<3>(6);
      CHECK(gsum.norm() < 1e-12 * g.norm());
      for (int c = 0; c < 3; ++c) {
        Vec9 tr = Vec9::Zero();
        for (int a = 0; a < 3; ++a) tr[3 * a + c] = 1.0;
        CHECK((H * tr).norm() < 1e-11 * H.norm());
      }
      // Rotation invariance: zero net torque.
      Vec3 torque = Vec3::Zero();
      for (int a = 0; a < 3; ++a) torque += X.col(a).cross(g.segment<3>(3 * a));
      CHECK(torque.norm() < 1e-12 * g.norm() * X.norm());
      // Rigid motion: energy unchanged, gradient rotates, Hessian rotates.
      const Mat3 R = random_rotation(rng);
      const Vec3 shift(-4, 0.5, 7);
      const Mat3 Y = (R * X).colwise() + shift;
      Vec9 gy;
      Mat9 Hy;
      const double Ey = membrane_element(Y, t.r, p, &gy, &Hy);
      CHECK(Ey == Approx(E).epsilon(1e-12));
      Mat9 RR = Mat9::Zero();
      for (int a = 0; a < 3; ++a) RR.block<3, 3>(3 * a, 3 * a) = R;
      CHECK((gy - RR * g).norm() < 1e-12 * g.norm());
      CHECK((Hy - RR * H * RR.transpose()).norm() < 1e-11 * H.norm());
    }
  }
}

TEST_CASE("membrane energy is independent of the rest orientation (bottom sheet)", "[membrane]") {
  std::mt19937 rng(10);
  const MembraneParams p{3.75, 1e-6, true};
  for (const TensionState s : {TensionState::Uniaxial, TensionState::Biaxial}) {
    const Tri t = random_rest(rng);
    const Vec2 sig = random_stretches(rng, s, true);
    const Mat3 X = corners(make_F(sig[0], sig[1], 0.5, random_rotation(rng)), t, Vec3(1, 2, 3));
    // Density level: C' = P C P, P = diag(1, -1).
    const Mat32 F = X * t.r.D.transpose();
    const Mat2 C = F.transpose() * F;
    const Mat2 P = Eigen::Vector2d(1, -1).asDiagonal();
    const MembraneDensity d = membrane_density(C, p, true), dp = membrane_density(P * C * P, p, true);
    CHECK(dp.psi == Approx(d.psi).epsilon(1e-13));
    CHECK((dp.dpsi_dC - P * d.dpsi_dC * P).norm() < 1e-13);
    // Element level: mirror the rest corners (q = P p) and reorder corners (0, 2, 1) to keep a positive area.
    const RestTriangle mirrored = make_rest_triangle(P * t.p[0], P * t.p[2], P * t.p[1]);
    Mat3 Xm;
    Xm << X.col(0), X.col(2), X.col(1);
    Vec9 g, gm;
    Mat9 H, Hm;
    const double E = membrane_element(X, t.r, p, &g, &H);
    const double Em = membrane_element(Xm, mirrored, p, &gm, &Hm);
    REQUIRE(E > 0.0);
    CHECK(Em == Approx(E).epsilon(1e-12));
    const int perm[3] = {0, 2, 1};
    for (int a = 0; a < 3; ++a) {
      CHECK((gm.segment<3>(3 * a) - g.segment<3>(3 * perm[a])).norm() < 1e-12 * g.norm());
      for (int b = 0; b < 3; ++b)
        CHECK((Hm.block<3, 3>(3 * a, 3 * b) - H.block<3, 3>(3 * perm[a], 3 * perm[b])).norm() < 1e-11 * H.norm());
    }
  }
}

TEST_CASE("membrane projected Hessian: PSD in every state, exact where the density's parts are PSD", "[membrane]") {
  std::mt19937 rng(23);
  int exact_cases = 0, projected_cases = 0;
  for (bool tf : {true, false}) {
    for (TensionState state : {TensionState::Slack, TensionState::Uniaxial, TensionState::Biaxial}) {
      if (!tf && state != TensionState::Biaxial) continue;
      MembraneParams p{3.75, 1e-6, tf};
      p.compression_eps = tf ? 1e-3 : 0.0;
      for (int trial = 0; trial < 12; ++trial) {
        const Tri t = random_rest(rng);
        // Without the tension field, also compressed and mixed stretches (indefinite neo-Hookean Hessians).
        const Vec2 s = tf ? random_stretches(rng, state, true) : Vec2(uniform(rng, 0.6, 1.5), uniform(rng, 0.5, 0.9));
        const Mat32 F = make_F(std::max(s[0], s[1]), std::min(s[0], s[1]), uniform(rng, 0, 3.14), random_rotation(rng));
        const Mat3 X = corners(F, t, Vec3(uniform(rng, -2, 2), uniform(rng, -2, 2), uniform(rng, -2, 2)));
        Mat9 H, Hp;
        Vec9 g, gp;
        const double E = membrane_element(X, t.r, p, &g, &H, nullptr, false);
        const double Ep = membrane_element(X, t.r, p, &gp, &Hp, nullptr, true);
        CHECK(Ep == E);  // projection touches the Hessian only
        CHECK((gp - g).norm() == 0.0);
        const double scale = std::max(H.cwiseAbs().maxCoeff(), 1e-300);
        CHECK((Hp - Hp.transpose()).cwiseAbs().maxCoeff() <= 1e-14 * scale);
        Eigen::SelfAdjointEigenSolver<Mat9> es(Hp);
        INFO("state " << int(state) << " tension_field " << tf << " min eigenvalue " << es.eigenvalues().minCoeff());
        CHECK(es.eigenvalues().minCoeff() >= -1e-12 * scale);
        // The projection is inactive exactly when the 3x3 density Hessian in C and the stress are PSD.
        const Mat2 C = F.transpose() * F;
        const MembraneDensity d = membrane_density(C, p, true);
        Eigen::SelfAdjointEigenSolver<Mat3> el(d.d2psi_dC2);
        Eigen::SelfAdjointEigenSolver<Mat2> ess(d.dpsi_dC);
        const bool parts_psd = el.eigenvalues().minCoeff() >= 0 && ess.eigenvalues().minCoeff() >= 0;
        if (parts_psd) {
          ++exact_cases;
          CHECK((Hp - H).cwiseAbs().maxCoeff() <= 1e-12 * scale);
        } else {
          ++projected_cases;
          CHECK((Hp - H).cwiseAbs().maxCoeff() > 1e-10 * scale);
        }
      }
    }
  }
  CHECK(exact_cases > 0);
  CHECK(projected_cases > 0);
}
