// Hinge bending element: dihedral angle against a direct construction, FD gradient and Hessian of the
// angle and the energy (random, nearly flat and strongly folded hinges), rigid-motion invariance, and the
// continuum limit on a cylinder.
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "../support/finite_difference.hpp"
#include "inflatable/sheet/bending.hpp"

using namespace inflatable;
using namespace inflatable::sheet;
using inflatable::testing::check_gradient;
using inflatable::testing::check_hessian;
using inflatable::testing::FdOptions;

namespace {
Mat34 unflat(const Eigen::VectorXd& x) { return Eigen::Map<const Mat34>(x.data()); }
Eigen::VectorXd flat(const Mat34& X) { return Eigen::Map<const Vec12>(X.data()); }

// Hinge with edge (0,0,0)-(1,0,0), wings at +y / -y rotated up by phi1 / phi2 about the edge.
Mat34 folded(double phi1, double phi2, double s1 = 0.3, double s2 = 0.6) {
  Mat34 X;
  X.col(0) = Vec3(0, 0, 0);
  X.col(1) = Vec3(1, 0, 0);
  X.col(2) = Vec3(s1, std::cos(phi1), std::sin(phi1));
  X.col(3) = Vec3(s2, -std::cos(phi2), std::sin(phi2));
  return X;
}
}  // namespace

TEST_CASE("dihedral angle matches the construction and is rigid-motion invariant", "[bending]") {
  for (double p1 : {-1.0, -0.2, 0.0, 0.4, 1.3})
    for (double p2 : {-0.7, 0.0, 0.5, 1.1}) {
      const Mat34 X = folded(p1, p2);
      // both wings up by phi: the sheet folds upward; theta = -(phi1 + phi2) with this orientation
      CHECK(dihedral_angle(X, nullptr, nullptr) == Approx(-(p1 + p2)).margin(1e-13));
      const Mat3 R = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
      const Mat34 Y = (R * X).colwise() + Vec3(4, -5, 6);
      CHECK(dihedral_angle(Y, nullptr, nullptr) == Approx(-(p1 + p2)).margin(1e-12));
      Vec12 g;
      dihedral_angle(X, &g, nullptr);
      Vec3 sum = Vec3::Zero(), torque = Vec3::Zero();
      for (int k = 0; k < 4; ++k) {
        sum += g.segment<3>(3 * k);
        torque += X.col(k).cross(g.segment<3>(3 * k));
      }
      CHECK(sum.norm() < 1e-12);
      CHECK(torque.norm() < 1e-12);
    }
}

TEST_CASE("dihedral angle: FD gradient and Hessian", "[bending][derivatives]") {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Mat34> cases = {folded(0.0, 0.0), folded(1e-4, -3e-4), folded(0.8, 0.9), folded(1.4, 1.45),
                              folded(-0.3, 1.2, -0.4, 1.3)};
  for (int t = 0; t < 8; ++t) {
    Mat34 X = folded(u(rng), u(rng), 0.5 + 0.4 * u(rng), 0.5 + 0.4 * u(rng));
    for (int i = 0; i < 12; ++i) X.data()[i] += 0.2 * u(rng);
    cases.push_back(X);
  }
  for (const Mat34& X : cases) {
    auto th = [&](const Eigen::VectorXd& x) { return dihedral_angle(unflat(x), nullptr, nullptr); };
    auto thg = [&](const Eigen::VectorXd& x) {
      Vec12 g;
      dihedral_angle(unflat(x), &g, nullptr);
      return Eigen::VectorXd(g);
    };
    Vec12 g;
    Mat12 H;
    dihedral_angle(X, &g, &H);
    FdOptions opt;
    opt.scale = 1.0;
    opt.steps = {1e-3, 1e-4, 1e-5};
    opt.label = "dihedral gradient";
    check_gradient(th, flat(X), g, opt);
    opt.label = "dihedral Hessian";
    check_hessian(thg, flat(X), H, opt);

  }
}

TEST_CASE("hinge stiffness: kappa theta^2 over a strip-meshed cylinder approaches (D/2) R^-2 per area", "[bending]") {
  // Cylinder of radius R and length Lz meshed with n strips around; each strip a quad split in two.
  const double R = 3.0, Lz = 2.0, D = 0.02;
  for (int n : {32, 128}) {
    const double w = 2 * R * std::sin(M_PI / n);  // chord (rest strip width)
    auto pt = [&](int i, double z) { return Vec3(R * std::cos(2 * M_PI * i / n), R * std::sin(2 * M_PI * i / n), z); };
    double E = 0;
    for (int i = 0; i < n; ++i) {
      // axial edge between strips i-1 and i: x0 = (i, 0), x1 = (i, Lz); wings at i+1 and i-1
      Mat34 X;
      X.col(0) = pt(i, 0);
      X.col(1) = pt(i, Lz);
      X.col(2) = pt(i - 1, Lz);
      X.col(3) = pt(i + 1, 0);
      const double kappa = hinge_stiffness(D, Lz, Lz * w);  // two triangles of area Lz w / 2
      const double theta = dihedral_angle(X, nullptr, nullptr);
      E += kappa * theta * theta;
    }
    const double continuum = 0.5 * D / (R * R) * (2 * M_PI * R * Lz);
    CHECK(E == Approx(continuum).epsilon(n == 32 ? 0.01 : 1e-3));
  }
}

TEST_CASE("crease pair: zero for mirror-symmetric sheets, FD gradient and Hessian", "[bending][derivatives]") {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(-1, 1);
  auto flat6 = [](const Mat36& X) { return Eigen::VectorXd(Eigen::Map<const Vec18>(X.data())); };
  auto unflat6 = [](const Eigen::VectorXd& x) { return Mat36(Eigen::Map<const Mat36>(x.data())); };
  for (int t = 0; t < 8; ++t) {
    // Mirror-symmetric about z = 0: top wings up, bottom wings down by the same angles.
    const double p1 = 0.3 + 0.5 * std::abs(u(rng)), p2 = 0.3 + 0.5 * std::abs(u(rng));
    const Mat34 T = folded(p1, p2), B = folded(-p1, -p2);
    Mat36 X;
    X << T.col(0), T.col(1), T.col(2), T.col(3), B.col(2), B.col(3);
    CHECK(crease_pair_element(X, 1.0, nullptr, nullptr) == Approx(0).margin(1e-24));
    // A wall on one side (b2 = t2) with the bottom tube leaving symmetrically: also zero.
    Mat36 W = X;
    W.col(2) = Vec3(0.3, 1, 0);
    W.col(4) = W.col(2);
    CHECK(crease_pair_element(W, 1.0, nullptr, nullptr) == Approx(0).margin(1e-24));
    // Zero-width fusing curve between round tubes: each sheet folds by nearly pi, and the top angle may
    // wrap across +-pi while the bottom one does not; the energy must not jump.
    {
      Mat36 C;
      const Mat34 Tn = folded(M_PI / 2 - 1e-3, M_PI / 2 + 2e-3), Bn = folded(-M_PI / 2 + 1e-3, -M_PI / 2 - 2e-3);
      C << Tn.col(0), Tn.col(1), Tn.col(2), Tn.col(3), Bn.col(2), Bn.col(3);
      CHECK(crease_pair_element(C, 1.0, nullptr, nullptr) == Approx(0).margin(1e-20));
    }
    // Tilted (both sheets rotated the same way about the edge): positive energy.
    Mat36 Y = X;
    Y.col(2) = folded(p1 + 0.2, p2).col(2);
    Y.col(4) = folded(-p1 + 0.2, -p2).col(2);
    CHECK(crease_pair_element(Y, 1.0, nullptr, nullptr) > 1e-3);
    // FD on a random perturbation
    Mat36 Z = Y;
    for (int i = 0; i < 18; ++i) Z.data()[i] += 0.1 * u(rng);
    const double kappa = 0.8;
    auto e = [&](const Eigen::VectorXd& x) { return crease_pair_element(unflat6(x), kappa, nullptr, nullptr); };
    auto eg = [&](const Eigen::VectorXd& x) {
      Vec18 g;
      crease_pair_element(unflat6(x), kappa, &g, nullptr);
      return Eigen::VectorXd(g);
    };
    Vec18 g;
    Mat18 H;
    crease_pair_element(Z, kappa, &g, &H);
    FdOptions opt;
    opt.steps = {1e-3, 1e-4, 1e-5};
    opt.label = "crease pair gradient";
    check_gradient(e, flat6(Z), g, opt);
    opt.label = "crease pair Hessian";
    check_hessian(eg, flat6(Z), H, opt);
    // Gauss-Newton Hessian (the projected one): 2 kappa g g^T with g = grad / (2 kappa s), positive
    // semi-definite of rank 1, and the exact Hessian wherever the angle sum s vanishes.
    Mat18 Hgn;
    Vec18 g2;
    CHECK(crease_pair_element(Z, kappa, &g2, &Hgn, true) == Approx(crease_pair_element(Z, kappa, nullptr, nullptr)));
    CHECK((g2 - g).norm() == Approx(0).margin(1e-14));
    const double s = std::sqrt(crease_pair_element(Z, kappa, nullptr, nullptr) / kappa);
    CHECK((Hgn - g * g.transpose() / (2 * kappa * s * s)).norm() <= 1e-10 * Hgn.norm());
    CHECK(Eigen::SelfAdjointEigenSolver<Mat18>(Hgn).eigenvalues().minCoeff() >= -1e-12 * Hgn.norm());
    Mat18 Hx, Hs;
    crease_pair_element(X, kappa, nullptr, &Hx);
    crease_pair_element(X, kappa, nullptr, &Hs, true);
    CHECK(Hx.norm() > 0);
    CHECK((Hs - Hx).norm() <= 1e-12 * Hx.norm());
  }
}
