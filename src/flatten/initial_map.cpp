#include "inflatable/flatten/initial_map.hpp"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/flatten/flatten_energy.hpp"
#include "inflatable/geometry/svd2.hpp"

namespace inflatable::flatten {

namespace {

using SpMat = Eigen::SparseMatrix<double>;
using Triplet = Eigen::Triplet<double>;

struct FaceGeom {
  Mat32 G;  // barycentric gradients in the triangle frame (rows = corners)
  double area;
};

std::vector<FaceGeom> face_geometry(const MatX3& V, const MatX3i& F) {
  std::vector<FaceGeom> g(static_cast<std::size_t>(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) g[f].G = barycentric_gradients(V, F, f, &g[f].area);
  return g;
}

Mat2 face_jacobian(const MatX2& uv, const MatX3i& F, const FaceGeom& g, Index f) {
  Mat2 J = Mat2::Zero();
  for (int k = 0; k < 3; ++k) J += uv.row(F(f, k)).transpose() * g.G.row(k);
  return J;
}

}  // namespace

MatX2 lscm(const MatX3& V, const MatX3i& F, int pin0, int pin1) {
  const Index n = V.rows();
  if (pin1 < 0) {
    double best = -1;
    for (Index v = 0; v < n; ++v) {
      const double d = (V.row(v) - V.row(pin0)).squaredNorm();
      if (d > best) {
        best = d;
        pin1 = static_cast<int>(v);
      }
    }
  }
  const auto geom = face_geometry(V, F);
  // Anti-conformal part q = F + iG of J = [a b; c d]: F = (a - d)/2, G = (b + c)/2; energy sum A |q|^2.
  Eigen::Vector4d fq(0.5, 0, 0, -0.5), gq(0, 0.5, 0.5, 0);
  const Eigen::Matrix4d M = fq * fq.transpose() + gq * gq.transpose();
  std::vector<Triplet> trip;
  trip.reserve(static_cast<std::size_t>(36 * F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    Eigen::Matrix<double, 4, 6> L = Eigen::Matrix<double, 4, 6>::Zero();
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 2; ++c)
        for (int k = 0; k < 3; ++k) L(2 * r + c, 2 * k + r) = geom[f].G(k, c);
    const Eigen::Matrix<double, 6, 6> H = 2.0 * geom[f].area * L.transpose() * M * L;
    for (int a = 0; a < 6; ++a)
      for (int b = 0; b < 6; ++b)
        trip.emplace_back(2 * F(f, a / 2) + a % 2, 2 * F(f, b / 2) + b % 2, H(a, b));
  }
  // Reduced system over the free variables.
  std::vector<Index> red(static_cast<std::size_t>(2 * n), -1);
  VecX fixed_val = VecX::Zero(2 * n);
  std::vector<bool> is_fixed(static_cast<std::size_t>(2 * n), false);
  is_fixed[2 * pin0] = is_fixed[2 * pin0 + 1] = is_fixed[2 * pin1] = is_fixed[2 * pin1 + 1] = true;
  fixed_val[2 * pin1] = (V.row(pin1) - V.row(pin0)).norm();
  Index nf = 0;
  for (Index i = 0; i < 2 * n; ++i)
    if (!is_fixed[i]) red[i] = nf++;
  std::vector<Triplet> tr;
  VecX rhs = VecX::Zero(nf);
  for (const Triplet& t : trip) {
    const Index r = red[t.row()], c = red[t.col()];
    if (r >= 0 && c >= 0)
      tr.emplace_back(r, c, t.value());
    else if (r >= 0)
      rhs[r] -= t.value() * fixed_val[t.col()];
  }
  SpMat A(nf, nf);
  A.setFromTriplets(tr.begin(), tr.end());
  Eigen::SimplicialLDLT<SpMat> chol(A);
  if (chol.info() != Eigen::Success) throw Error(ErrorKind::Solver, "LSCM: the conformal system is singular");
  const VecX xf = chol.solve(rhs);
  MatX2 uv(n, 2);
  for (Index v = 0; v < n; ++v)
    for (int c = 0; c < 2; ++c) {
      const Index i = 2 * v + c;
      uv(v, c) = is_fixed[i] ? fixed_val[i] : xf[red[i]];
    }
  // Least-squares area match: s = (A_orig . A_param) / |A_param|^2, uv *= sqrt(s).
  double num = 0, den = 0;
  for (Index f = 0; f < F.rows(); ++f) {
    const Vec2 a = uv.row(F(f, 0)), b = uv.row(F(f, 1)), c = uv.row(F(f, 2));
    const double ap = 0.5 * ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
    num += geom[f].area * ap;
    den += ap * ap;
  }
  if (!(den > 0) || !(num > 0)) throw Error(ErrorKind::Solver, "LSCM: degenerate or inverted conformal map");
  uv *= std::sqrt(num / den);
  return uv;
}

LocalGlobalReport local_global(const MatX3& V, const MatX3i& F, MatX2& uv, double sigma_min, double sigma_max,
                               int max_iterations, double tolerance, const std::function<void(int, double)>& progress) {
  Stopwatch clock;
  const Index n = V.rows(), m = F.rows();
  const auto geom = face_geometry(V, F);
  double total_area = 0;
  for (const auto& g : geom) total_area += g.area;
  // Global step: K u_r = sum_T A_T G_T M_T,r (r = 0, 1), K = sum_T A_T G_T G_T^T, vertex 0 held.
  std::vector<Triplet> trip;
  trip.reserve(static_cast<std::size_t>(9 * m));
  for (Index f = 0; f < m; ++f) {
    const Eigen::Matrix3d K = geom[f].area * geom[f].G * geom[f].G.transpose();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (F(f, a) != 0 && F(f, b) != 0) trip.emplace_back(F(f, a) - 1, F(f, b) - 1, K(a, b));
  }
  SpMat K(n - 1, n - 1);
  K.setFromTriplets(trip.begin(), trip.end());
  Eigen::SimplicialLLT<SpMat> chol(K);
  if (chol.info() != Eigen::Success) throw Error(ErrorKind::Solver, "local-global: the Laplacian is singular");
  // Coupling of the held vertex 0 to the others (moves to the right-hand side; constant).
  Eigen::MatrixX2d rhs_held = Eigen::MatrixX2d::Zero(n - 1, 2);
  const Eigen::RowVector2d held = uv.row(0);
  for (Index f = 0; f < m; ++f) {
    const Eigen::Matrix3d Kf = geom[f].area * geom[f].G * geom[f].G.transpose();
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c)
        if (F(f, a) != 0 && F(f, c) == 0) rhs_held.row(F(f, a) - 1) -= Kf(a, c) * held;
  }
  std::vector<Mat2> target(static_cast<std::size_t>(m));
  LocalGlobalReport rep;
  double prev = -1;
  for (int it = 0; it < max_iterations; ++it) {
    // Local step.
    std::vector<double> e(static_cast<std::size_t>(m));
    parallel_for(m, [&](Index f) {
      const Mat2 J = face_jacobian(uv, F, geom[f], f);
      const geometry::Svd2 s = geometry::svd2(J);
      Mat2 U, W;
      U << s.u0, s.u1;
      W << s.v0, s.v1;
      target[f] = U * Eigen::Vector2d(std::clamp(s.s0, sigma_min, sigma_max), 1.0).asDiagonal() * W.transpose();
      e[f] = 0.5 * geom[f].area * (J - target[f]).squaredNorm();
    });
    double energy = 0;
    for (double v : e) energy += v;
    energy /= total_area;
    rep.relative_change = prev > 0 ? std::abs(prev - energy) / prev : 1.0;
    rep.energy = energy;
    if (progress) progress(it, energy);
    if (it > 0 && tolerance > 0 && rep.relative_change < tolerance) break;
    prev = energy;
    // Global step.
    Eigen::MatrixX2d rhs = rhs_held;  // rhs_r = sum_T A G M_r^T - coupling to the held vertex
    for (Index f = 0; f < m; ++f) {
      const Eigen::Matrix<double, 3, 2> b = geom[f].area * geom[f].G * target[f].transpose();
      for (int a = 0; a < 3; ++a)
        if (F(f, a) != 0) rhs.row(F(f, a) - 1) += b.row(a);
    }
    const Eigen::MatrixX2d sol = chol.solve(rhs);
    uv.bottomRows(n - 1) = sol;
    rep.iterations = it + 1;
  }
  rep.seconds = clock.seconds();
  return rep;
}

}  // namespace inflatable::flatten
