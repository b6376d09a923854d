#include "inflatable/flatten/flatten_energy.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "inflatable/core/error.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/geometry/shape_operator.hpp"
#include "inflatable/solve/assembly.hpp"

namespace inflatable::flatten {

using geometry::Mat4;
using geometry::Scalar4;
using geometry::Vec4;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec8 = Eigen::Matrix<double, 8, 1>;
using Mat8 = Eigen::Matrix<double, 8, 8>;
using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat12 = Eigen::Matrix<double, 12, 12>;

Mat32 barycentric_gradients(const MatX3& V, const MatX3i& F, Index f, double* area) {
  const Mat32 B = geometry::triangle_frame(V, F, f);
  const Vec3 x0 = V.row(F(f, 0)), x1 = V.row(F(f, 1)), x2 = V.row(F(f, 2));
  Mat2 Dm;
  Dm.col(0) = B.transpose() * (x1 - x0);
  Dm.col(1) = B.transpose() * (x2 - x0);
  const double det = Dm.determinant();
  if (!(std::abs(det) > 0) || !std::isfinite(det)) throw_internal("flatten: degenerate face " + std::to_string(f));
  if (area != nullptr) *area = 0.5 * std::abs(det);
  Mat32 S;
  S << -1, -1, 1, 0, 0, 1;
  return S * Dm.inverse();
}

FlattenEnergy::FlattenEnergy(const MatX3& V, const MatX3i& F, std::vector<StencilPair> stencil,
                             std::vector<Mat2> shape_operators, double sigma_min, double sigma_max)
    : F_(F), num_vertices_(V.rows()), stencil_(std::move(stencil)), shape_(std::move(shape_operators)),
      sigma_min_(sigma_min), sigma_max_(sigma_max) {
  const Index m = F.rows();
  if (!shape_.empty() && static_cast<Index>(shape_.size()) != m)
    throw_internal("FlattenEnergy: one shape operator per face expected");
  grad_.resize(static_cast<std::size_t>(m));
  area_.resize(static_cast<std::size_t>(m));
  total_area_ = 0;
  for (Index f = 0; f < m; ++f) {
    grad_[f] = barycentric_gradients(V, F, f, &area_[f]);
    total_area_ += area_[f];
  }
  for (const StencilPair& p : stencil_)
    if (p.i < 0 || p.j < 0 || p.i >= m || p.j >= m || p.i == p.j) throw_internal("FlattenEnergy: bad stencil pair");
  face_nodes_.resize(static_cast<std::size_t>(3 * m));
  for (Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) face_nodes_[3 * f + k] = F(f, k);
  pair_nodes_.resize(6 * stencil_.size());
  for (std::size_t p = 0; p < stencil_.size(); ++p)
    for (int k = 0; k < 3; ++k) {
      pair_nodes_[6 * p + k] = F(stencil_[p].i, k);
      pair_nodes_[6 * p + 3 + k] = F(stencil_[p].j, k);
    }
  face_schedule_ = solve::block_schedule(face_nodes_, 3, num_vertices_);
  pair_schedule_ = solve::block_schedule(pair_nodes_, 6, num_vertices_);
  scatter_.build(num_vertices_, {{&face_nodes_, 3}, {&pair_nodes_, 6}}, 2);
  x_ = VecX::Zero(2 * num_vertices_);
}

void FlattenEnergy::set_vars(const VecX& x) {
  if (x.size() != num_vars()) throw_internal("FlattenEnergy::set_vars: wrong size");
  x_ = x;
  cache_valid_ = false;
}

Mat2 FlattenEnergy::jacobian(Index f) const {
  Mat2 J = Mat2::Zero();
  for (int k = 0; k < 3; ++k) J += x_.segment<2>(2 * F_(f, k)) * grad_[f].row(k);
  return J;
}

Eigen::Matrix<double, 4, 6> FlattenEnergy::jac_map(Index f) const {
  // J_rc = sum_k uv_k[r] G(k, c): d J_rc / d uv_k[r] = G(k, c); vec(J) index 2 r + c, variable 2 k + r.
  Eigen::Matrix<double, 4, 6> L = Eigen::Matrix<double, 4, 6>::Zero();
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c)
      for (int k = 0; k < 3; ++k) L(2 * r + c, 2 * k + r) = grad_[f](k, c);
  return L;
}

void FlattenEnergy::ensure_cache() {
  if (cache_valid_) return;
  svd_.resize(static_cast<std::size_t>(F_.rows()));
  parallel_for(F_.rows(), [&](Index f) { svd_[f] = geometry::svd2_derivatives(jacobian(f), true); });
  cache_valid_ = true;
}

namespace {

struct FaceLocal {
  double fit = 0, bend = 0;
  Vec4 g = Vec4::Zero();
  Mat4 h = Mat4::Zero();
};

// Fit and bending of one face in J-space. want: 0 value, 1 gradient, 2 Hessian.
FaceLocal face_terms(const geometry::Svd2Derivatives& s, double area, double total_area, double smin, double smax,
                     const Mat2* S, double w_bend, int want) {
  FaceLocal r;
  const double c = area / total_area;
  const double d1 = s.s1.v - 1.0;
  const double clamped = std::clamp(s.s0.v, smin, smax);
  const double dist = s.s0.v - clamped;
  r.fit = 0.5 * c * (d1 * d1 + dist * dist);
  if (want >= 1) r.g = c * (d1 * s.s1.g + dist * s.s0.g);
  if (want >= 2) {
    r.h = c * (s.s1.g * s.s1.g.transpose() + d1 * s.s1.h + dist * s.s0.h);
    if (dist != 0.0) r.h += c * s.s0.g * s.s0.g.transpose();
  }
  if (S != nullptr && w_bend != 0.0 && !s.degenerate) {
    const double m = 0.5 * ((*S)(0, 0) - (*S)(1, 1)), s12 = (*S)(0, 1);
    const double kappa = 0.5 * S->trace() - (m * s.dir_v[0].v + s12 * s.dir_v[1].v);
    const double cb = 0.25 * w_bend * area;
    r.bend = cb * kappa * kappa;
    if (want >= 1) {
      const Vec4 gk = -(m * s.dir_v[0].g + s12 * s.dir_v[1].g);
      r.g += 2 * cb * kappa * gk;
      if (want >= 2) r.h += 2 * cb * (gk * gk.transpose() - kappa * (m * s.dir_v[0].h + s12 * s.dir_v[1].h));
    }
  } else if (S != nullptr && w_bend != 0.0) {
    // Degenerate (isotropic) Jacobian: no channel direction; use the mean curvature squared as the value.
    const double kappa = 0.5 * S->trace();
    r.bend = 0.25 * w_bend * area * kappa * kappa;
  }
  return r;
}

struct PairLocal {
  double stretch = 0, direction = 0;
  Vec8 g = Vec8::Zero();
  Mat8 h = Mat8::Zero();
};

// want 2: exact Hessian; want 3: Gauss-Newton Hessian (PSD by construction: the stretch term as
// ws l (s0_i - s0_j)^2 / 2 and the direction term as (wp l / 8) |d_i - d_j|^2, residual curvature dropped).
PairLocal pair_terms(const geometry::Svd2Derivatives& a, const geometry::Svd2Derivatives& b, double l, double ws,
                     double wp, int want) {
  PairLocal r;
  if (ws != 0.0) {
    const double delta = a.s0.v - b.s0.v;
    r.stretch = 0.5 * ws * l * delta * delta;
    if (want >= 1) {
      Vec8 gd;
      gd << a.s0.g, -b.s0.g;
      r.g += ws * l * delta * gd;
      if (want >= 2) r.h += ws * l * gd * gd.transpose();
      if (want == 2) {
        r.h.topLeftCorner<4, 4>() += ws * l * delta * a.s0.h;
        r.h.bottomRightCorner<4, 4>() -= ws * l * delta * b.s0.h;
      }
    }
  }
  if (wp != 0.0) {
    const double c = 0.25 * wp * l;
    const double dot = a.dir_u[0].v * b.dir_u[0].v + a.dir_u[1].v * b.dir_u[1].v;
    r.direction = c * (1.0 - dot);
    if (want >= 1 && !a.degenerate && !b.degenerate) {
      Vec4 ga = Vec4::Zero(), gb = Vec4::Zero();
      for (int k = 0; k < 2; ++k) {
        ga += b.dir_u[k].v * a.dir_u[k].g;
        gb += a.dir_u[k].v * b.dir_u[k].g;
      }
      r.g.head<4>() -= c * ga;
      r.g.tail<4>() -= c * gb;
      if (want == 3) {
        // 1 - d_i . d_j = |d_i - d_j|^2 / 2 for unit d: Gauss-Newton c (Jd_i, -Jd_j)^T (Jd_i, -Jd_j).
        Eigen::Matrix<double, 2, 8> Jd;
        for (int k = 0; k < 2; ++k) Jd.row(k) << a.dir_u[k].g.transpose(), -b.dir_u[k].g.transpose();
        r.h += c * Jd.transpose() * Jd;
      } else if (want == 2) {
        Mat4 haa = Mat4::Zero(), hbb = Mat4::Zero(), hab = Mat4::Zero();
        for (int k = 0; k < 2; ++k) {
          haa += b.dir_u[k].v * a.dir_u[k].h;
          hbb += a.dir_u[k].v * b.dir_u[k].h;
          hab += a.dir_u[k].g * b.dir_u[k].g.transpose();
        }
        r.h.topLeftCorner<4, 4>() -= c * haa;
        r.h.bottomRightCorner<4, 4>() -= c * hbb;
        r.h.topRightCorner<4, 4>() -= c * hab;
        r.h.bottomLeftCorner<4, 4>() -= c * hab.transpose();
      }
    }
  }
  return r;
}

}  // namespace

FlattenTerms FlattenEnergy::terms() {
  ensure_cache();
  const Index m = F_.rows();
  const Index np = static_cast<Index>(stencil_.size());
  std::vector<double> fit(static_cast<std::size_t>(m)), bend(static_cast<std::size_t>(m));
  std::vector<double> st(static_cast<std::size_t>(np)), dir(static_cast<std::size_t>(np));
  parallel_for(m, [&](Index f) {
    const FaceLocal r = face_terms(svd_[f], area_[f], total_area_, sigma_min_, sigma_max_,
                                   shape_.empty() ? nullptr : &shape_[f], weights_.bending, 0);
    fit[f] = r.fit;
    bend[f] = r.bend;
  });
  parallel_for(np, [&](Index p) {
    const StencilPair& sp = stencil_[p];
    const PairLocal r = pair_terms(svd_[sp.i], svd_[sp.j], sp.w, weights_.stretch, weights_.direction, 0);
    st[p] = r.stretch;
    dir[p] = r.direction;
  });
  solve::CompensatedSum a, b, c, d;
  for (Index f = 0; f < m; ++f) {
    a.add(fit[f]);
    b.add(bend[f]);
  }
  for (Index p = 0; p < np; ++p) {
    c.add(st[p]);
    d.add(dir[p]);
  }
  FlattenTerms t;
  t.fit = a.value();
  t.bending = b.value();
  t.stretch = c.value();
  t.direction = d.value();
  return t;
}

void FlattenEnergy::gradient(VecX& g) {
  ensure_cache();
  g.setZero(num_vars());
  parallel_for_phases(face_schedule_, [&](Index f) {
    const FaceLocal r = face_terms(svd_[f], area_[f], total_area_, sigma_min_, sigma_max_,
                                   shape_.empty() ? nullptr : &shape_[f], weights_.bending, 1);
    const Vec6 g6 = jac_map(f).transpose() * r.g;
    for (int k = 0; k < 3; ++k) g.segment<2>(2 * F_(f, k)) += g6.segment<2>(2 * k);
  });
  parallel_for_phases(pair_schedule_, [&](Index p) {
    const StencilPair& sp = stencil_[p];
    const PairLocal r = pair_terms(svd_[sp.i], svd_[sp.j], sp.w, weights_.stretch, weights_.direction, 1);
    const Vec6 ga = jac_map(sp.i).transpose() * r.g.head<4>();
    const Vec6 gb = jac_map(sp.j).transpose() * r.g.tail<4>();
    for (int k = 0; k < 3; ++k) {
      g.segment<2>(2 * F_(sp.i, k)) += ga.segment<2>(2 * k);
      g.segment<2>(2 * F_(sp.j, k)) += gb.segment<2>(2 * k);
    }
  });
}

void FlattenEnergy::hessian(std::vector<double>& values, bool project) {
  ensure_cache();
  const auto& pat = scatter_.pattern();
  values.assign(static_cast<std::size_t>(pat.nnz()), 0.0);
  parallel_for_phases(face_schedule_, [&](Index f) {
    const FaceLocal r = face_terms(svd_[f], area_[f], total_area_, sigma_min_, sigma_max_,
                                   shape_.empty() ? nullptr : &shape_[f], weights_.bending, 2);
    // Projection in J-space (4x4): H = L^T H_J L is PSD whenever H_J is, at a fraction of the cost.
    Mat4 HJ = r.h;
    if (project) solve::project_psd(HJ);
    const Eigen::Matrix<double, 4, 6> L = jac_map(f);
    const Mat6 H = L.transpose() * HJ * L;
    scatter_.scatter<3, 2>(0, f, H, &face_nodes_[3 * f], values.data());
  });
  parallel_for_phases(pair_schedule_, [&](Index p) {
    const StencilPair& sp = stencil_[p];
    // Projected: the Gauss-Newton Hessian of the pair (PSD, and far cheaper than an 8x8 eigensolve).
    const PairLocal r = pair_terms(svd_[sp.i], svd_[sp.j], sp.w, weights_.stretch, weights_.direction, project ? 3 : 2);
    const Mat8& HJ = r.h;
    Eigen::Matrix<double, 8, 12> L = Eigen::Matrix<double, 8, 12>::Zero();
    L.topLeftCorner<4, 6>() = jac_map(sp.i);
    L.bottomRightCorner<4, 6>() = jac_map(sp.j);
    const Mat12 H = L.transpose() * HJ * L;
    scatter_.scatter<6, 2>(1, p, H, &pair_nodes_[6 * p], values.data());
  });
}

}  // namespace inflatable::flatten
