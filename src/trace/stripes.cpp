#include "inflatable/trace/stripes.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/solve/cholmod.hpp"

namespace inflatable::trace {

namespace {

constexpr double kPi = 3.14159265358979323846;
using Cplx = std::complex<double>;

double wrap_pi(double a) {  // to (-pi, pi]
  a = std::fmod(a, 2 * kPi);
  if (a > kPi) a -= 2 * kPi;
  if (a <= -kPi) a += 2 * kPi;
  return a;
}

Vec2 dir(const StripeMesh& m, Index v) { return stripe_direction(m, v); }

}  // namespace

double canonical_wall_width(double sigma) {
  const double c = (2 * kPi / sigma - 4) / (1 - 2 / kPi);
  return std::clamp(c, 0.0, 2 * kPi);
}

double wall_sdf(double theta, double c) {
  double t = std::fmod(theta, 2 * kPi);
  if (t < 0) t += 2 * kPi;
  return std::abs(kPi - t) - 0.5 * c;
}

StripeField stripe_geometry(const StripeMesh& m, const StripeOptions& o) {
  if (!(o.spacing_mm > 0)) throw_config("stripes: spacing must be > 0");
  StripeField f;
  f.lambda = 2 * kPi / o.spacing_mm;
  f.edges = mesh::mesh_edges(m.F);
  const Index ne = f.edges.size(), nf = m.F.rows(), nv = m.V.rows();
  f.omega.resize(ne);
  f.sign.resize(static_cast<std::size_t>(ne));
  f.weight = VecX::Zero(ne);
  f.mass = VecX::Zero(nv);
  for (Index e = 0; e < ne; ++e) {
    const int a = f.edges.vertices[e][0], b = f.edges.vertices[e][1];
    const Vec2 Xa = dir(m, a), Xb = dir(m, b);
    const double s = Xa.dot(Xb) >= 0 ? 1.0 : -1.0;
    f.sign[e] = static_cast<signed char>(s);
    f.omega[e] = 0.5 * f.lambda * (Xa + s * Xb).dot(m.V.row(b) - m.V.row(a));
  }
  f.field_index2.assign(static_cast<std::size_t>(nf), 0);
  for (Index t = 0; t < nf; ++t) {
    double turn = 0;
    for (int k = 0; k < 3; ++k) turn += wrap_pi(2 * m.angle[m.F(t, (k + 1) % 3)] - 2 * m.angle[m.F(t, k)]);
    f.field_index2[t] = static_cast<int>(std::lround(turn / (2 * kPi)));
    if (f.field_index2[t] != 0) ++f.field_singular_faces;
  }
  for (Index t = 0; t < nf; ++t) {
    const Vec2 p[3] = {m.V.row(m.F(t, 0)), m.V.row(m.F(t, 1)), m.V.row(m.F(t, 2))};
    const Vec2 e1 = p[1] - p[0], e2 = p[2] - p[0];
    const double area = 0.5 * (e1.x() * e2.y() - e1.y() * e2.x());
    for (int k = 0; k < 3; ++k) f.mass[m.F(t, k)] += std::abs(area) / 3.0;
    if (f.field_index2[t] != 0) continue;
    for (int k = 0; k < 3; ++k) {
      const Vec2 u = p[(k + 1) % 3] - p[k], v = p[(k + 2) % 3] - p[k];
      const double cr = std::abs(u.x() * v.y() - u.y() * v.x());
      if (cr <= 0) continue;
      const double cot = u.dot(v) / cr;
      f.weight[f.edges.face_edges[t][(k + 1) % 3]] += 0.5 * cot;
    }
  }
  for (Index e = 0; e < ne; ++e) f.weight[e] = std::max(f.weight[e], 0.0);
  return f;
}

StripeSystem stripe_system(const StripeMesh& m, const StripeField& f) {
  StripeSystem sys;
  const Index ne = f.edges.size();
  std::vector<int> nodes(static_cast<std::size_t>(2 * ne));
  for (Index e = 0; e < ne; ++e) {
    nodes[2 * e] = f.edges.vertices[e][0];
    nodes[2 * e + 1] = f.edges.vertices[e][1];
  }
  solve::BlockScatter scatter;
  scatter.build(m.V.rows(), {{&nodes, 2}}, 2);
  sys.pattern = scatter.pattern();
  sys.values.assign(static_cast<std::size_t>(sys.pattern.nnz()), 0.0);
  for (Index e = 0; e < ne; ++e) {
    const double w = f.weight[e], c = std::cos(f.omega[e]), s = std::sin(f.omega[e]);
    Mat2 R;
    R << c, -s, s, c;
    Mat2 CR = R;
    if (f.sign[e] < 0) CR.row(1) *= -1.0;
    Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
    H.topLeftCorner<2, 2>() = w * Mat2::Identity();
    H.bottomRightCorner<2, 2>() = w * Mat2::Identity();
    H.bottomLeftCorner<2, 2>() = -w * CR;
    H.topRightCorner<2, 2>() = -w * CR.transpose();
    scatter.scatter<2, 2>(0, e, H, &nodes[2 * e], sys.values.data());
  }
  return sys;
}

double stripe_energy(const StripeMesh& m, const StripeField& f, const std::vector<Cplx>& psi) {
  (void)m;
  double E = 0;
  for (Index e = 0; e < f.edges.size(); ++e) {
    const int a = f.edges.vertices[e][0], b = f.edges.vertices[e][1];
    const Cplx pb = f.sign[e] < 0 ? std::conj(psi[b]) : psi[b];
    E += f.weight[e] * std::norm(pb - std::polar(1.0, f.omega[e]) * psi[a]);
  }
  return E;
}

FaceStripe face_stripe(const StripeMesh& m, const StripeField& f, Index face) {
  FaceStripe fs;
  const int v0 = m.F(face, 0);
  const Vec2 X0 = dir(m, v0), p0 = m.V.row(v0);
  fs.z[0] = f.psi[v0];
  fs.carrier[0] = 0;
  fs.conj[0] = false;
  for (int k = 1; k < 3; ++k) {
    const int v = m.F(face, k);
    Vec2 X = dir(m, v);
    const bool flip = X0.dot(X) < 0;
    if (flip) X = -X;
    fs.conj[k] = flip;
    fs.carrier[k] = 0.5 * f.lambda * (X0 + X).dot(m.V.row(v).transpose() - p0);
    const Cplx psi = flip ? std::conj(f.psi[v]) : f.psi[v];
    fs.z[k] = psi * std::polar(1.0, -fs.carrier[k]);
  }
  return fs;
}

double stripe_phase(const StripeMesh& m, const StripeField& f, Index face, const Vec3& b) {
  int zeros = 0, nz = -1;
  for (int k = 0; k < 3; ++k) {
    if (b[k] == 0.0) {
      ++zeros;
    } else {
      nz = k;
    }
  }
  if (zeros == 2) return std::arg(f.psi[m.F(face, nz)]);
  if (zeros == 1) {
    // On an edge: the symmetric edge formula, from the lower vertex index.
    int ka = -1, kb = -1;
    for (int k = 0; k < 3; ++k) {
      if (b[k] == 0.0) continue;
      (ka < 0 ? ka : kb) = k;
    }
    int a = m.F(face, ka), c = m.F(face, kb);
    double t = b[kb];
    if (a > c) {
      std::swap(a, c);
      t = b[ka];
    }
    const Vec2 Xa = dir(m, a), Xc = dir(m, c);
    const double s = Xa.dot(Xc) >= 0 ? 1.0 : -1.0;
    const double w = 0.5 * f.lambda * (Xa + s * Xc).dot(m.V.row(c) - m.V.row(a));
    const Cplx pc = s < 0 ? std::conj(f.psi[c]) : f.psi[c];
    return t * w + std::arg((1 - t) * f.psi[a] + t * pc * std::polar(1.0, -w));
  }
  const FaceStripe fs = face_stripe(m, f, face);
  const Cplx z = b[0] * fs.z[0] + b[1] * fs.z[1] + b[2] * fs.z[2];
  return b[1] * fs.carrier[1] + b[2] * fs.carrier[2] + std::arg(z);
}

StripeField solve_stripes(const StripeMesh& m, const StripeOptions& o) {
  Stopwatch sw;
  StripeField f = stripe_geometry(m, o);
  const Index n = m.V.rows();
  StripeSystem sys = stripe_system(m, f);
  f.seconds_assembly = sw.seconds();

  // A + eps M, eps tiny against lambda^2 (the eigenvalues of a well-resolved pattern are O(lambda^2) and
  // smaller); raised if round-off makes the factorization fail.
  solve::CholmodSolver chol(o.ordering);
  chol.set_prepermute(false);  // one factorization, then many solves: the pre-permuted copy would not pay
  chol.analyze(sys.pattern);
  std::vector<double> shifted;
  double eps = 1e-8 * f.lambda * f.lambda;
  bool ok = false;
  for (int attempt = 0; attempt < 8 && !ok; ++attempt, eps *= 100) {
    shifted = sys.values;
    for (Index v = 0; v < n; ++v) {
      for (int c = 0; c < 2; ++c) shifted[static_cast<std::size_t>(sys.pattern.find(2 * v + c, 2 * v + c))] += eps * f.mass[v];
    }
    ok = chol.factorize(shifted);
  }
  if (!ok) throw_internal("stripes: the stripe energy matrix could not be factorized");
  f.seconds_factorization = sw.seconds() - f.seconds_assembly;
  spdlog::debug("stripes: assembly {:.3f} s, ordering + factorization {:.3f} s ({}), factor nnz {:.0f}", f.seconds_assembly,
                f.seconds_factorization, chol.ordering_name(), chol.factor_nnz());

  VecX Mdiag(2 * n);
  for (Index v = 0; v < n; ++v) Mdiag[2 * v] = Mdiag[2 * v + 1] = f.mass[v];
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  VecX x(2 * n), y(2 * n), Ax(2 * n);
  for (Index i = 0; i < 2 * n; ++i) x[i] = U(rng);
  auto mnorm = [&](const VecX& v) { return std::sqrt(v.dot(Mdiag.cwiseProduct(v))); };
  x /= mnorm(x);
  double mu = 0, mu_prev = -1;
  int it = 0;
  for (; it < o.max_iterations; ++it) {
    chol.solve(Mdiag.cwiseProduct(x), y);
    x = y / mnorm(y);
    solve::symmetric_multiply(sys.pattern, sys.values, x, Ax);
    mu = x.dot(Ax);
    if (spdlog::should_log(spdlog::level::debug)) {
      spdlog::debug("stripes: inverse iteration {:3d}  mu {:.12e}  residual {:.3e}", it, mu,
                    (Ax - mu * Mdiag.cwiseProduct(x)).norm() / (f.lambda * f.lambda * Mdiag.cwiseProduct(x).norm()));
    }
    if (it > 2 && std::abs(mu - mu_prev) <= o.tolerance * std::abs(mu) + 1e-14 * f.lambda * f.lambda) {
      ++it;
      break;
    }
    mu_prev = mu;
  }
  f.iterations = it;
  f.eigenvalue = mu;
  f.residual = (Ax - mu * Mdiag.cwiseProduct(x)).norm() / (f.lambda * f.lambda * Mdiag.cwiseProduct(x).norm());
  f.psi.resize(static_cast<std::size_t>(n));
  for (Index v = 0; v < n; ++v) {
    const Cplx p(x[2 * v], x[2 * v + 1]);
    const double r = std::abs(p);
    f.psi[v] = r > 0 ? p / r : Cplx(1.0, 0.0);
  }
  f.seconds_iterations = sw.seconds() - f.seconds_assembly - f.seconds_factorization;

  f.psi_zero.assign(static_cast<std::size_t>(m.F.rows()), 0);
  for (Index t = 0; t < m.F.rows(); ++t) {
    const FaceStripe fs = face_stripe(m, f, t);
    double wind = 0;
    for (int k = 0; k < 3; ++k) wind += std::arg(fs.z[(k + 1) % 3] / fs.z[k]);
    if (std::abs(wind) > kPi) {
      f.psi_zero[t] = 1;
      ++f.psi_zero_faces;
    }
  }
  return f;
}

}  // namespace inflatable::trace
