// Tension-field incompressible neo-Hookean membrane element (see membrane.hpp for the formulas).
#include "inflatable/sheet/membrane.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/LU>

#include "inflatable/core/error.hpp"

namespace inflatable::sheet {

namespace {

constexpr double kSqrt2 = 1.41421356237309504880;
constexpr double kDegenerateGap = 1e-14;  // |lambda_1 - lambda_2| below which d(q1 q1^T) is dropped

inline TensionState classify(double lambda1, double lambda2) {
  if (lambda1 < 1.0 && lambda2 < 1.0) return TensionState::Slack;
  if (lambda2 < 1.0 / std::sqrt(lambda1)) return TensionState::Uniaxial;
  return TensionState::Biaxial;
}

// v(u u^T) for a unit vector u.
// sym_eig2 in two parts: the eigenvalues (all that the tension state needs) and, on request, the eigenvectors.
struct Eig2Parts {
  double d, b, r;
  SymEig2 e;  // lambda and gap filled by eig2_values, q1 and q2 by eig2_vectors
};

inline void eig2_values(const Mat2& C, Eig2Parts& p) {
  const double a = C(0, 0), c = C(1, 1), b = 0.5 * (C(0, 1) + C(1, 0));
  const double m = 0.5 * (a + c);
  const double d = 0.5 * (a - c);
  const double r = std::sqrt(d * d + b * b);
  p.d = d;
  p.b = b;
  p.r = r;
  p.e.gap = 2.0 * r;
  p.e.lambda[0] = m + r;
  // The smaller eigenvalue from det / lambda_1 avoids cancellation when lambda_2 << lambda_1.
  p.e.lambda[1] = p.e.lambda[0] > 0.0 ? (a * c - b * b) / p.e.lambda[0] : m - r;
}

inline void eig2_vectors(Eig2Parts& p) {
  if (p.r == 0.0) {
    p.e.q1 = Vec2(1.0, 0.0);
  } else {
    // Null vector of C - lambda_1 I; pick the representation whose norm is >= r (no cancellation).
    Vec2 v = p.d >= 0.0 ? Vec2(p.d + p.r, p.b) : Vec2(p.b, p.r - p.d);
    p.e.q1 = v / v.norm();
  }
  p.e.q2 = Vec2(-p.e.q1[1], p.e.q1[0]);
}

inline Vec3 outer_vec(const Vec2& u) { return Vec3(u[0] * u[0], u[1] * u[1], kSqrt2 * u[0] * u[1]); }

inline void biaxial_density(const Mat2& C, double k, bool with_hessian, MembraneDensity& out) {
  const double a = C(0, 0), c = C(1, 1), b = 0.5 * (C(0, 1) + C(1, 0));
  const double det = a * c - b * b;
  out.state = TensionState::Biaxial;
  if (!(det > 0.0)) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    out.psi = std::numeric_limits<double>::infinity();
    out.dpsi_dC.setConstant(nan);
    if (with_hessian) out.d2psi_dC2.setConstant(nan);
    return;
  }
  const double inv_det = 1.0 / det;
  const double inv_det2 = inv_det * inv_det;
  // tr C + 1/det C - 3 without cancellation: with D = C - I (a - 1 and c - 1 are exact for a, c in
  // [0.5, 2]), tr C + 1/det C - 3 = (tr(D)^2 + tr(D) det(D) - det(D)) / det(C). The naive sum loses
  // ~1e-16 absolute per element, i.e. ~1e-10 relative at the 1e-3 strains of an inflated film, which
  // makes the total energy too noisy for the line search near convergence.
  const double da = a - 1.0, dc = c - 1.0;
  const double trD = da + dc, detD = da * dc - b * b;
  out.psi = k * (trD * trD + trD * detD - detD) * inv_det;
  // dpsi/dC = k (I - adj(C) / det^2), adj(C) = [[c, -b], [-b, a]]
  out.dpsi_dC(0, 0) = k * (1.0 - c * inv_det2);
  out.dpsi_dC(1, 1) = k * (1.0 - a * inv_det2);
  out.dpsi_dC(0, 1) = out.dpsi_dC(1, 0) = k * b * inv_det2;
  if (with_hessian) {
    // L = k [ (2/det^3) u u^T - (1/det^2) P ],  u = v(adj C), P v(dC) = v(adj dC).
    const Vec3 u(c, a, -kSqrt2 * b);
    Mat3 L = (2.0 * k * inv_det2 * inv_det) * (u * u.transpose());
    const double t = k * inv_det2;
    L(0, 1) -= t;
    L(1, 0) -= t;
    L(2, 2) += t;
    out.d2psi_dC2 = L;
  }
}

inline void relaxed_density(const Mat2& C, const MembraneParams& p, bool with_hessian, MembraneDensity& out);

inline void density_impl(const Mat2& C, const MembraneParams& p, bool with_hessian, MembraneDensity& out) {
  relaxed_density(C, p, with_hessian, out);
  if (p.tension_field && p.compression_eps > 0.0) {
    // + eps_c x the unrelaxed density: a small true resistance to compression (and a barrier against
    // collapsing triangles) on top of the tension field.
    MembraneDensity full;
    biaxial_density(C, p.compression_eps * p.stiffness, with_hessian, full);
    out.psi += full.psi;
    out.dpsi_dC += full.dpsi_dC;
    if (with_hessian) out.d2psi_dC2 += full.d2psi_dC2;
  }
}

inline void relaxed_density(const Mat2& C, const MembraneParams& p, bool with_hessian, MembraneDensity& out) {
  const double k = p.stiffness;
  if (with_hessian) out.d2psi_dC2.setZero();
  if (!p.tension_field) {
    biaxial_density(C, k, with_hessian, out);
    return;
  }
  Eig2Parts parts;
  eig2_values(C, parts);
  const SymEig2& e = parts.e;
  const TensionState s = classify(e.lambda[0], e.lambda[1]);
  out.state = s;
  if (s == TensionState::Biaxial) {
    biaxial_density(C, k, with_hessian, out);
    return;
  }
  if (s == TensionState::Slack) {
    out.psi = 0.0;
    out.dpsi_dC.setZero();
    const double eps = p.relax_eps;
    if (with_hessian && eps != 0.0) {
      // eps k (tr(dC) I + dC):  L = eps k (t t^T + I), t = v(I) = (1, 1, 0)
      const double ek = eps * k;
      Mat3 L = ek * Mat3::Identity();
      L(0, 0) += ek;
      L(0, 1) += ek;
      L(1, 0) += ek;
      L(1, 1) += ek;
      out.d2psi_dC2 = L;
    }
    return;
  }
  // Uniaxial: psi = k (l1 + 2 l1^{-1/2} - 3), dpsi/dC = k (1 - l1^{-3/2}) q1 q1^T.
  eig2_vectors(parts);
  const double l1 = e.lambda[0];
  const double s1 = 1.0 / std::sqrt(l1);  // l1^{-1/2}
  const double s3 = s1 * s1 * s1;         // l1^{-3/2}
  const double g = 1.0 - s3;
  // l1 + 2 l1^{-1/2} - 3 = (s - 1)^2 (s + 2) / s with s = sqrt(l1): no cancellation near l1 = 1.
  const double sq = std::sqrt(l1);
  const double sm1 = (l1 - 1.0) / (sq + 1.0);
  out.psi = k * sm1 * sm1 * (sq + 2.0) / sq;
  out.dpsi_dC.noalias() = (k * g) * (e.q1 * e.q1.transpose());
  if (with_hessian) {
    // L = k [ g/(l1-l2) m12 m12^T + 1.5 l1^{-5/2} m11 m11^T + eps m22 m22^T ]
    const Vec3 m11 = outer_vec(e.q1);
    const Vec3 m22 = outer_vec(e.q2);
    const Vec3 m12(kSqrt2 * e.q1[0] * e.q2[0], kSqrt2 * e.q1[1] * e.q2[1],
                   e.q1[0] * e.q2[1] + e.q1[1] * e.q2[0]);
    const double cvec = e.gap < kDegenerateGap ? 0.0 : g / e.gap;
    Mat3 L = (k * cvec) * (m12 * m12.transpose());
    L.noalias() += (1.5 * k * s3 * s1 * s1) * (m11 * m11.transpose());
    if (p.relax_eps != 0.0) L.noalias() += (p.relax_eps * k) * (m22 * m22.transpose());
    out.d2psi_dC2 = L;
  }
}

}  // namespace

RestTriangle make_rest_triangle(const Vec2& p0, const Vec2& p1, const Vec2& p2) {
  Mat2 M;
  M.col(0) = p1 - p0;
  M.col(1) = p2 - p0;
  const double det = M.determinant();
  const double area = 0.5 * det;
  if (!(area > 0.0) || !std::isfinite(area)) {
    std::ostringstream msg;
    msg << "make_rest_triangle: signed rest area " << area << " is not positive (corners (" << p0.x() << ", "
        << p0.y() << "), (" << p1.x() << ", " << p1.y() << "), (" << p2.x() << ", " << p2.y() << "))";
    throw Error(ErrorKind::Internal, msg.str());
  }
  // Barycentrics (b1, b2) = M^{-1} (p - p0): their gradients are the rows of M^{-1}.
  const Mat2 Minv = M.inverse();
  RestTriangle r;
  r.area = area;
  r.D.col(1) = Minv.row(0).transpose();
  r.D.col(2) = Minv.row(1).transpose();
  r.D.col(0) = -r.D.col(1) - r.D.col(2);
  return r;
}

SymEig2 sym_eig2(const Mat2& C) {
  Eig2Parts p;
  eig2_values(C, p);
  eig2_vectors(p);
  return p.e;
}

Vec3 sym_to_vec(const Mat2& A) { return Vec3(A(0, 0), A(1, 1), kSqrt2 * 0.5 * (A(0, 1) + A(1, 0))); }

Mat2 vec_to_sym(const Vec3& v) {
  Mat2 A;
  A(0, 0) = v[0];
  A(1, 1) = v[1];
  A(0, 1) = A(1, 0) = v[2] / kSqrt2;
  return A;
}

MembraneDensity membrane_density(const Mat2& C, const MembraneParams& p, bool with_hessian) {
  MembraneDensity out;
  density_impl(C, p, with_hessian, out);
  return out;
}

Mat2 apply_density_hessian(const MembraneDensity& d, const Mat2& dC) {
  return vec_to_sym(d.d2psi_dC2 * sym_to_vec(dC));
}

TensionState classify_tension_state(const Mat2& C) {
  Eig2Parts p;
  eig2_values(C, p);
  return classify(p.e.lambda[0], p.e.lambda[1]);
}

Mat32 deformation_gradient(const Mat3& X, const RestTriangle& r) { return X * r.D.transpose(); }

double membrane_element(const Mat3& X, const RestTriangle& r, const MembraneParams& p, Vec9* grad,
                        Mat9* hess, TensionState* state, bool project) {
  const Mat32 F = X * r.D.transpose();
  const Mat2 C = F.transpose() * F;
  MembraneDensity dens;
  density_impl(C, p, hess != nullptr, dens);
  if (state) *state = dens.state;
  const double A = r.area;
  // Zero stress (and zero geometric stiffness) only in a slack element without compression stiffness.
  const bool slack = dens.state == TensionState::Slack && !(p.tension_field && p.compression_eps > 0.0);
  const Mat2 S = 2.0 * dens.dpsi_dC;  // PK2 stress
  Mat2 Sh = S;                         // stress in the geometric stiffness (its PSD part when projecting)
  if (hess && project) {
    // The decompositions only where they can change something, with the same tests as before: sym_eig2's
    // smaller eigenvalue is det / lambda_1 >= 0 whenever det >= 0 and the trace is positive (lambda_1 > 0), and
    // the 3x3 eigenvalues come out of computeDirect the same with or without its eigenvectors.
    const double sa = S(0, 0), sc = S(1, 1), sb = 0.5 * (S(0, 1) + S(1, 0));
    if (!(sa * sc - sb * sb >= 0.0 && sa + sc > 0.0)) {
      const SymEig2 es = sym_eig2(S);
      if (es.lambda[1] < 0)
        Sh = std::max(es.lambda[0], 0.0) * es.q1 * es.q1.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Mat3> el;
    el.computeDirect(dens.d2psi_dC2, Eigen::EigenvaluesOnly);
    if (el.eigenvalues()[0] < 0) {
      el.computeDirect(dens.d2psi_dC2);
      dens.d2psi_dC2 = el.eigenvectors() * el.eigenvalues().cwiseMax(0.0).asDiagonal() * el.eigenvectors().transpose();
    }
  }

  if (grad) {
    if (slack) {
      grad->setZero();
    } else {
      // dE/dx_a = A (F S) D(:, a)
      const Mat32 FS = F * S;
      Eigen::Map<Mat3> G(grad->data());
      G.noalias() = A * (FS * r.D);
    }
  }

  if (hess) {
    if (slack && p.relax_eps == 0.0) {
      hess->setZero();
    } else {
      // dF for (corner a, component c) is e_c D(:,a)^T; dC = f_c D_a^T + D_a f_c^T with f_c = row c of F.
      // H = A [ (D^T S D) (x) I_3 + W^T L W ],  W(:, 3a+c) = v(dC_ac).
      Eigen::Matrix<double, 3, 9> W;
      for (int a = 0; a < 3; ++a) {
        const double d0 = r.D(0, a), d1 = r.D(1, a);
        for (int c = 0; c < 3; ++c) {
          const double f0 = F(c, 0), f1 = F(c, 1);
          W(0, 3 * a + c) = 2.0 * f0 * d0;
          W(1, 3 * a + c) = 2.0 * f1 * d1;
          W(2, 3 * a + c) = kSqrt2 * (f0 * d1 + f1 * d0);
        }
      }
      Eigen::Matrix<double, 3, 9> LW;
      LW.noalias() = dens.d2psi_dC2 * W;
      Mat9& H = *hess;
      for (int j = 0; j < 9; ++j) {
        for (int i = 0; i <= j; ++i) {
          const double h = A * W.col(i).dot(LW.col(j));
          H(i, j) = h;
          H(j, i) = h;
        }
      }
      if (!slack) {
        const Mat3 K = A * (r.D.transpose() * Sh * r.D);
        for (int a = 0; a < 3; ++a) {
          for (int b = 0; b < 3; ++b) {
            const double kab = 0.5 * (K(a, b) + K(b, a));  // exactly symmetric
            for (int c = 0; c < 3; ++c) H(3 * a + c, 3 * b + c) += kab;
          }
        }
      }
    }
  }
  return A * dens.psi;
}

Vec2 principal_stretches(const Mat3& X, const RestTriangle& r) {
  const Mat32 F = X * r.D.transpose();
  const SymEig2 e = sym_eig2(F.transpose() * F);
  return Vec2(std::sqrt(std::max(e.lambda[0], 0.0)), std::sqrt(std::max(e.lambda[1], 0.0)));
}

TensionState tension_state(const Mat3& X, const RestTriangle& r) {
  const Mat32 F = X * r.D.transpose();
  return classify_tension_state(F.transpose() * F);
}

}  // namespace inflatable::sheet
