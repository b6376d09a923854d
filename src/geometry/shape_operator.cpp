#include "inflatable/geometry/shape_operator.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <exception>
#include <mutex>
#include <string>
#include <utility>

#include "inflatable/core/error.hpp"

namespace inflatable::geometry {

namespace {

void check_mesh(const MatX3& V, const MatX3i& F, const char* where) {
  for (Index v = 0; v < V.rows(); ++v) {
    if (!V.row(v).allFinite()) {
      throw_input(std::string(where) + ": vertex " + std::to_string(v) + " has a non-finite coordinate");
    }
  }
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int idx = F(f, k);
      if (idx < 0 || idx >= V.rows()) {
        throw_input(std::string(where) + ": face " + std::to_string(f) + ": vertex index " + std::to_string(idx) +
                    " out of range (mesh has " + std::to_string(V.rows()) + " vertices)");
      }
    }
  }
}

// Vertex adjacency in compressed form: neighbours of v are adj[off[v] .. off[v+1]), sorted, unique,
// without v itself.
struct Adjacency {
  std::vector<Index> off;
  std::vector<int> adj;
};

Adjacency vertex_adjacency(Index nv, const MatX3i& F) {
  std::vector<std::pair<int, int>> pairs;
  pairs.reserve(static_cast<std::size_t>(F.rows()) * 6);
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      if (a == b) continue;
      pairs.emplace_back(a, b);
      pairs.emplace_back(b, a);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  Adjacency A;
  A.off.assign(static_cast<std::size_t>(nv) + 1, 0);
  A.adj.reserve(pairs.size());
  for (const auto& p : pairs) {
    ++A.off[static_cast<std::size_t>(p.first) + 1];
    A.adj.push_back(p.second);
  }
  for (Index v = 0; v < nv; ++v) A.off[static_cast<std::size_t>(v) + 1] += A.off[static_cast<std::size_t>(v)];
  return A;
}

MatX3 normals_unchecked(const MatX3& V, const MatX3i& F, std::vector<bool>* valid) {
  MatX3 N = MatX3::Zero(V.rows(), 3);
  for (Index f = 0; f < F.rows(); ++f) {
    const Vec3 x0 = V.row(F(f, 0)).transpose();
    const Vec3 n = (V.row(F(f, 1)).transpose() - x0).cross(V.row(F(f, 2)).transpose() - x0);
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += n.transpose();
  }
  if (valid) valid->assign(static_cast<std::size_t>(V.rows()), false);
  for (Index v = 0; v < V.rows(); ++v) {
    const double len = N.row(v).norm();
    if (len > 0.0 && std::isfinite(len)) {
      N.row(v) /= len;
      if (valid) (*valid)[static_cast<std::size_t>(v)] = true;
    } else {
      N.row(v) = Eigen::RowVector3d(0.0, 0.0, 1.0);
    }
  }
  return N;
}

// Any unit vector orthogonal to the unit vector n.
Vec3 any_orthogonal(const Vec3& n) {
  Index k = 0;
  n.cwiseAbs().minCoeff(&k);
  return n.cross(Vec3::Unit(k)).normalized();
}

struct Scratch {
  std::vector<int> mark;       // mark[v] == current vertex: v already visited by its search
  std::vector<int> members;    // fit points
  std::vector<int> frontier;   // visited vertices outside the current point set (next ring to add)
  std::vector<int> work;
  std::vector<int> ring;
  Eigen::Matrix<double, Eigen::Dynamic, 5> A;
  VecX rhs;
};

struct VertexResult {
  double k1 = 0.0, k2 = 0.0;
  Vec3 d1 = Vec3::UnitX(), d2 = Vec3::UnitY();
  int points = 0;
};

class VertexFitter {
 public:
  VertexFitter(const MatX3& V, const Adjacency& adj, const MatX3& N, const std::vector<bool>& normal_ok,
               double radius, const CurvatureOptions& opt)
      : V_(V), adj_(adj), N_(N), normal_ok_(normal_ok), radius2_(radius * radius), opt_(opt) {}

  VertexResult fit(int i, Scratch& s) const {
    VertexResult out;
    const Vec3 n = N_.row(i).transpose();
    const Vec3 xi = V_.row(i).transpose();
    // Tangent frame: x from the lowest-index neighbour with a non-zero tangential projection.
    Vec3 ex = Vec3::Zero();
    for (Index p = adj_.off[static_cast<std::size_t>(i)]; p < adj_.off[static_cast<std::size_t>(i) + 1]; ++p) {
      const Vec3 e = V_.row(adj_.adj[static_cast<std::size_t>(p)]).transpose() - xi;
      const Vec3 t = e - e.dot(n) * n;
      if (t.norm() > 1e-12 * e.norm()) {
        ex = t.normalized();
        break;
      }
    }
    if (ex.squaredNorm() == 0.0) ex = any_orthogonal(n);
    const Vec3 ey = n.cross(ex);
    out.d1 = ex;
    out.d2 = ey;
    if (!normal_ok_[static_cast<std::size_t>(i)]) return out;

    gather(i, s);
    for (int attempt = 0;; ++attempt) {
      if (solve(i, ex, ey, n, s, out)) return out;
      if (attempt >= opt_.max_extra_rings || s.frontier.empty()) break;
      grow(i, s);
    }
    out = VertexResult{};
    out.d1 = ex;
    out.d2 = ey;
    return out;
  }

 private:
  void adjacent(int v, int i, Scratch& s, std::vector<int>& into) const {
    for (Index p = adj_.off[static_cast<std::size_t>(v)]; p < adj_.off[static_cast<std::size_t>(v) + 1]; ++p) {
      const int w = adj_.adj[static_cast<std::size_t>(p)];
      if (s.mark[static_cast<std::size_t>(w)] == i) continue;
      s.mark[static_cast<std::size_t>(w)] = i;
      into.push_back(w);
    }
  }

  // Connected part of the ball around i, then whole rings until min_points.
  void gather(int i, Scratch& s) const {
    s.members.clear();
    s.frontier.clear();
    s.mark[static_cast<std::size_t>(i)] = i;
    const Vec3 xi = V_.row(i).transpose();
    s.ring.assign(1, i);
    while (!s.ring.empty()) {
      s.work.clear();
      for (int v : s.ring) adjacent(v, i, s, s.work);
      s.ring.clear();
      for (int w : s.work) {
        if ((V_.row(w).transpose() - xi).squaredNorm() <= radius2_) {
          s.members.push_back(w);
          s.ring.push_back(w);
        } else {
          s.frontier.push_back(w);
        }
      }
    }
    while (static_cast<int>(s.members.size()) < opt_.min_points && !s.frontier.empty()) grow(i, s);
  }

  // Adds the frontier ring to the point set and advances the frontier by one ring.
  void grow(int i, Scratch& s) const {
    s.work.clear();
    for (int v : s.frontier) {
      s.members.push_back(v);
      adjacent(v, i, s, s.work);
    }
    std::swap(s.frontier, s.work);
  }

  bool solve(int i, const Vec3& ex, const Vec3& ey, const Vec3& n, Scratch& s, VertexResult& out) const {
    const Index m = static_cast<Index>(s.members.size());
    if (m < 5) return false;
    const Vec3 xi = V_.row(i).transpose();
    double extent = 0.0;
    for (int w : s.members) extent = std::max(extent, (V_.row(w).transpose() - xi).norm());
    if (!(extent > 0.0)) return false;
    const double sc = 1.0 / extent;
    s.A.resize(m, 5);
    s.rhs.resize(m);
    for (Index r = 0; r < m; ++r) {
      const Vec3 q = (V_.row(s.members[static_cast<std::size_t>(r)]).transpose() - xi) * sc;
      const double x = q.dot(ex), y = q.dot(ey);
      s.A.row(r) << x * x, x * y, y * y, x, y;
      s.rhs[r] = q.dot(n);
    }
    Eigen::ColPivHouseholderQR<Eigen::Matrix<double, Eigen::Dynamic, 5>> qr(s.A);
    qr.setThreshold(1e-8);
    if (qr.rank() < 5) return false;
    const Eigen::Matrix<double, 5, 1> c = qr.solve(s.rhs);
    // Undo the scaling: z = a x^2 + b xy + c y^2 + d x + e y in mm.
    const HeightFieldCurvature hf = height_field_curvature(c[0] * sc, c[1] * sc, c[2] * sc, c[3], c[4]);
    const double k1 = hf.k1, k2 = hf.k2;
    const Vec3 d1 = (hf.d1[0] * ex + hf.d1[1] * ey + hf.d1[2] * n).normalized();
    const Vec3 d2 = (hf.d2[0] * ex + hf.d2[1] * ey + hf.d2[2] * n).normalized();
    if (!std::isfinite(k1) || !std::isfinite(k2) || !d1.allFinite() || !d2.allFinite()) return false;
    out.k1 = k1;
    out.k2 = k2;
    out.d1 = d1;
    out.d2 = d2;
    out.points = static_cast<int>(m);
    return true;
  }

  const MatX3& V_;
  const Adjacency& adj_;
  const MatX3& N_;
  const std::vector<bool>& normal_ok_;
  double radius2_;
  CurvatureOptions opt_;
};

}  // namespace

HeightFieldCurvature height_field_curvature(double a, double b, double c, double d, double e) {
  // First and second fundamental forms of r(x, y) = (x, y, h(x, y)) at 0.
  Mat2 I;
  I << 1.0 + d * d, d * e, d * e, 1.0 + e * e;
  const double W = std::sqrt(1.0 + d * d + e * e);
  Mat2 II;
  II << 2.0 * a, b, b, 2.0 * c;
  II /= W;
  // Generalized symmetric eigenproblem II u = k I u through I = L L^T: M = L^-1 II L^-T, u = L^-T w.
  const double l11 = std::sqrt(I(0, 0));
  const double l21 = I(1, 0) / l11;
  const double l22 = std::sqrt(I(1, 1) - l21 * l21);
  Mat2 Linv;
  Linv << 1.0 / l11, 0.0, -l21 / (l11 * l22), 1.0 / l22;
  Mat2 M = Linv * II * Linv.transpose();
  M = (0.5 * (M + M.transpose())).eval();
  Eigen::SelfAdjointEigenSolver<Mat2> es;
  es.computeDirect(M);
  const Vec2 u = Linv.transpose() * es.eigenvectors().col(1);  // eigenvalues ascending: col 1 = largest
  HeightFieldCurvature out;
  out.k1 = es.eigenvalues()[1];
  out.k2 = es.eigenvalues()[0];
  out.normal = Vec3(-d, -e, 1.0) / W;
  out.d1 = Vec3(u[0], u[1], d * u[0] + e * u[1]).normalized();
  out.d2 = out.normal.cross(out.d1).normalized();
  return out;
}

namespace {

Mat32 frame_unchecked(const MatX3& V, const MatX3i& F, Index f) {
  const Vec3 x0 = V.row(F(f, 0)).transpose();
  const Vec3 e1 = V.row(F(f, 1)).transpose() - x0;
  const Vec3 e2 = V.row(F(f, 2)).transpose() - x0;
  const Vec3 n = e1.cross(e2);
  const double l1 = e1.norm(), l2 = e2.norm(), ln = n.norm();
  if (!(l1 > 0.0) || !(ln > 1e-12 * l1 * l2)) {
    throw_input("triangle_frame: face " + std::to_string(f) + " is degenerate (zero area)");
  }
  Mat32 B;
  B.col(0) = e1 / l1;
  B.col(1) = (n / ln).cross(B.col(0));
  return B;
}

}  // namespace

MatX3 vertex_normals(const MatX3& V, const MatX3i& F) {
  check_mesh(V, F, "vertex_normals");
  return normals_unchecked(V, F, nullptr);
}

VertexCurvature principal_curvatures(const MatX3& V, const MatX3i& F, const CurvatureOptions& options) {
  check_mesh(V, F, "principal_curvatures");
  if (!(options.radius_factor > 0.0) || !std::isfinite(options.radius_factor)) {
    throw_config("principal_curvatures: radius_factor must be positive, got " + std::to_string(options.radius_factor));
  }
  if (options.min_points < 5) {
    throw_config("principal_curvatures: min_points must be at least 5, got " + std::to_string(options.min_points));
  }
  if (options.max_extra_rings < 0) {
    throw_config("principal_curvatures: max_extra_rings must be >= 0, got " + std::to_string(options.max_extra_rings));
  }
  const Index nv = V.rows();
  VertexCurvature out;
  out.k1 = VecX::Zero(nv);
  out.k2 = VecX::Zero(nv);
  out.d1 = MatX3::Zero(nv, 3);
  out.d2 = MatX3::Zero(nv, 3);
  out.fit_points.assign(static_cast<std::size_t>(nv), 0);
  std::vector<bool> normal_ok;
  out.normal = normals_unchecked(V, F, &normal_ok);
  if (nv == 0) return out;

  const Adjacency adj = vertex_adjacency(nv, F);
  double total = 0.0;
  Index count = 0;
  for (Index v = 0; v < nv; ++v) {
    for (Index p = adj.off[static_cast<std::size_t>(v)]; p < adj.off[static_cast<std::size_t>(v) + 1]; ++p) {
      const int w = adj.adj[static_cast<std::size_t>(p)];
      if (w > v) {
        total += (V.row(w) - V.row(v)).norm();
        ++count;
      }
    }
  }
  const double mean_edge = count > 0 ? total / static_cast<double>(count) : 0.0;
  const VertexFitter fitter(V, adj, out.normal, normal_ok, options.radius_factor * mean_edge, options);

  std::exception_ptr error;
  std::mutex error_mutex;
#pragma omp parallel
  {
    Scratch s;  // per thread
#pragma omp for schedule(static)
    for (Index v = 0; v < nv; ++v) {
      try {
        if (s.mark.empty()) s.mark.assign(static_cast<std::size_t>(nv), -1);
        const VertexResult r = fitter.fit(static_cast<int>(v), s);
        out.k1[v] = r.k1;
        out.k2[v] = r.k2;
        out.d1.row(v) = r.d1.transpose();
        out.d2.row(v) = r.d2.transpose();
        out.fit_points[static_cast<std::size_t>(v)] = r.points;
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  }
  if (error) std::rethrow_exception(error);
  return out;
}

Mat32 triangle_frame(const MatX3& V, const MatX3i& F, Index f) {
  if (f < 0 || f >= F.rows()) {
    throw_input("triangle_frame: face " + std::to_string(f) + " out of range (mesh has " + std::to_string(F.rows()) +
                " faces)");
  }
  for (int k = 0; k < 3; ++k) {
    const int idx = F(f, k);
    if (idx < 0 || idx >= V.rows()) {
      throw_input("triangle_frame: face " + std::to_string(f) + ": vertex index " + std::to_string(idx) +
                  " out of range (mesh has " + std::to_string(V.rows()) + " vertices)");
    }
  }
  return frame_unchecked(V, F, f);
}

std::vector<Mat32> triangle_frames(const MatX3& V, const MatX3i& F) {
  check_mesh(V, F, "triangle_frames");
  std::vector<Mat32> B(static_cast<std::size_t>(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) B[static_cast<std::size_t>(f)] = frame_unchecked(V, F, f);
  return B;
}

std::vector<Mat2> per_face_shape_operator(const MatX3& V, const MatX3i& F, const VertexCurvature& vd) {
  check_mesh(V, F, "per_face_shape_operator");
  const Index nv = V.rows();
  if (vd.k1.size() != nv || vd.k2.size() != nv || vd.d1.rows() != nv || vd.d2.rows() != nv) {
    throw_input("per_face_shape_operator: vertex data has " + std::to_string(vd.k1.size()) + " entries, mesh has " +
                std::to_string(nv) + " vertices");
  }
  std::vector<Mat2> S(static_cast<std::size_t>(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    const Mat32 B = frame_unchecked(V, F, f);
    Mat2 St = Mat2::Zero();
    for (int k = 0; k < 3; ++k) {
      const int v = F(f, k);
      Vec2 p1 = B.transpose() * vd.d1.row(v).transpose();
      Vec2 p2 = B.transpose() * vd.d2.row(v).transpose();
      const double n1 = p1.norm(), n2 = p2.norm();
      const bool ok1 = n1 >= 1e-12, ok2 = n2 >= 1e-12;
      if (!ok1 && !ok2) continue;
      if (ok1) p1 /= n1;
      if (ok2) p2 /= n2;
      if (!ok1) p1 = Vec2(p2[1], -p2[0]);  // p2 = R(+90) p1
      if (!ok2) p2 = Vec2(-p1[1], p1[0]);
      St += vd.k1[v] * p1 * p1.transpose() + vd.k2[v] * p2 * p2.transpose();
    }
    St /= 3.0;
    St(0, 1) = St(1, 0) = 0.5 * (St(0, 1) + St(1, 0));
    S[static_cast<std::size_t>(f)] = St;
  }
  return S;
}

}  // namespace inflatable::geometry
