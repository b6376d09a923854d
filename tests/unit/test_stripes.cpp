// Stripe field (trace/stripes): the assembled quadratic form against the direct energy, the exact plane
// wave of a constant field (with and without flipped line-field representatives), phase continuity across
// edges, and the singularities of a radial field.
#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <random>

#include "../support/disk_mesh.hpp"
#include "../support/test_meshes.hpp"
#include "inflatable/trace/stripes.hpp"

using inflatable::Index;
using inflatable::MatX2;
using inflatable::Vec2;
using inflatable::Vec3;
using inflatable::VecX;
using namespace inflatable::trace;
using Cplx = std::complex<double>;

namespace {

// Jittered lattice on [0, W] x [0, H], nx x ny vertices.
StripeMesh jittered_rectangle(double W, double H, int nx, int ny, double angle, unsigned seed) {
  const auto g = inflatable::testing::grid(nx, ny);
  StripeMesh m;
  m.F = g.F;
  m.V.resize(g.V.rows(), 2);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-0.25, 0.25);
  for (Index v = 0; v < g.V.rows(); ++v) {
    const double i = g.V(v, 0), j = g.V(v, 1);
    const double ji = (i > 0 && i < nx - 1) ? U(rng) : 0, jj = (j > 0 && j < ny - 1) ? U(rng) : 0;
    m.V(v, 0) = (i + ji) * W / (nx - 1);
    m.V(v, 1) = (j + jj) * H / (ny - 1);
  }
  m.angle = VecX::Constant(m.V.rows(), angle);
  m.sigma = VecX::Constant(m.V.rows(), 1.45);
  return m;
}

double x_dot_a_x(const StripeSystem& s, const std::vector<Cplx>& psi) {
  VecX x(2 * static_cast<Index>(psi.size())), y;
  for (std::size_t v = 0; v < psi.size(); ++v) {
    x[2 * static_cast<Index>(v)] = psi[v].real();
    x[2 * static_cast<Index>(v) + 1] = psi[v].imag();
  }
  inflatable::solve::symmetric_multiply(s.pattern, s.values, x, y);
  return x.dot(y);
}

// Angles base +- amp, each representative flipped by pi at random: edges where neighbours disagree cross
// sheets (they couple psi_j to conj(psi_i)).
void random_line_field(StripeMesh& m, std::mt19937& rng, double base, double amp) {
  std::uniform_real_distribution<double> U(-1, 1);
  for (Index v = 0; v < m.V.rows(); ++v) m.angle[v] = base + amp * U(rng) + (U(rng) > 0 ? M_PI : 0.0);
}

}  // namespace

TEST_CASE("stripes: the assembled matrix is the stripe energy (with sheet crossings)", "[trace][stripes]") {
  StripeMesh m = jittered_rectangle(100, 60, 12, 8, 0.3, 5);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-1, 1);
  random_line_field(m, rng, 0.3, 0.6);
  StripeOptions o;
  o.spacing_mm = 17;
  const StripeField f = stripe_geometry(m, o);
  int crossings = 0;
  for (auto s : f.sign) crossings += s < 0;
  REQUIRE(crossings > 10);
  const StripeSystem sys = stripe_system(m, f);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<Cplx> psi(static_cast<std::size_t>(m.V.rows()));
    for (auto& p : psi) p = Cplx(U(rng), U(rng));
    const double E = stripe_energy(m, f, psi);
    REQUIRE(E > 0);
    REQUIRE(x_dot_a_x(sys, psi) == Approx(E).epsilon(1e-12));
  }
  for (Index e = 0; e < f.edges.size(); ++e) REQUIRE(f.weight[e] >= 0);
}

TEST_CASE("stripes: gradient and Hessian of the stripe energy against finite differences", "[trace][stripes]") {
  // E(x) = x^T A x: gradient 2 A x, Hessian 2 A (the assembled matrix), checked by central differences of
  // the directly evaluated energy.
  StripeMesh m = jittered_rectangle(60, 40, 7, 5, 0.2, 13);
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> U(-1, 1);
  random_line_field(m, rng, 0.2, 0.8);
  StripeOptions o;
  o.spacing_mm = 15;
  const StripeField f = stripe_geometry(m, o);
  const StripeSystem sys = stripe_system(m, f);
  const Index n = m.V.rows();
  VecX x(2 * n), g;
  for (Index i = 0; i < 2 * n; ++i) x[i] = U(rng);
  auto energy = [&](const VecX& y) {
    std::vector<Cplx> psi(static_cast<std::size_t>(n));
    for (Index v = 0; v < n; ++v) psi[static_cast<std::size_t>(v)] = Cplx(y[2 * v], y[2 * v + 1]);
    return stripe_energy(m, f, psi);
  };
  inflatable::solve::symmetric_multiply(sys.pattern, sys.values, x, g);
  g *= 2.0;  // gradient of x^T A x
  const double h = 1e-5;
  for (Index i = 0; i < 2 * n; ++i) {
    VecX xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    REQUIRE((energy(xp) - energy(xm)) / (2 * h) == Approx(g[i]).margin(1e-7));
  }
  // Hessian columns: central differences of the gradient 2 A x must equal 2 A e_j, and 2 A e_j must equal
  // the second differences of the energy itself.
  for (Index j = 0; j < 2 * n; j += 3) {
    VecX e = VecX::Zero(2 * n), Ae;
    e[j] = 1;
    inflatable::solve::symmetric_multiply(sys.pattern, sys.values, e, Ae);
    for (Index i = 0; i < 2 * n; i += 2) {
      VecX pp = x, pm = x, mp = x, mm = x;
      pp[i] += h, pp[j] += h;
      pm[i] += h, pm[j] -= h;
      mp[i] -= h, mp[j] += h;
      mm[i] -= h, mm[j] -= h;
      const double fd = (energy(pp) - energy(pm) - energy(mp) + energy(mm)) / (4 * h * h);
      REQUIRE(fd == Approx(2 * Ae[i]).margin(1e-4));
    }
  }
}

TEST_CASE("stripes: a constant field gives the exact plane wave", "[trace][stripes]") {
  const double angle = 0.4, spacing = 20;
  StripeMesh m = jittered_rectangle(200, 120, 41, 25, angle, 3);
  // Flip the representative at random vertices: the line field is the same, the edges cross sheets.
  std::mt19937 rng(7);
  bool flipped_any = false;
  for (Index v = 0; v < m.V.rows(); ++v) {
    if (rng() % 3 == 0) {
      m.angle[v] += M_PI;
      flipped_any = true;
    }
  }
  REQUIRE(flipped_any);
  StripeOptions o;
  o.spacing_mm = spacing;
  const StripeField f = solve_stripes(m, o);
  REQUIRE(f.field_singular_faces == 0);
  REQUIRE(f.psi_zero_faces == 0);
  const double lambda = 2 * M_PI / spacing;
  REQUIRE(f.eigenvalue < 1e-9 * lambda * lambda);
  // psi is the plane wave up to a global phase (and conjugation at flipped vertices).
  const Vec2 X(std::cos(angle), std::sin(angle));
  Cplx ref(0, 0);
  for (Index v = 0; v < m.V.rows(); ++v) {
    const Vec2 Xv(std::cos(m.angle[v]), std::sin(m.angle[v]));
    const Cplx pv = Xv.dot(X) > 0 ? f.psi[v] : std::conj(f.psi[v]);
    ref += pv * std::polar(1.0, -lambda * X.dot(m.V.row(v).transpose()));
  }
  ref /= std::abs(ref);
  double max_err = 0;
  for (Index t = 0; t < m.F.rows(); ++t) {
    for (const Vec3& b : {Vec3(0.2, 0.3, 0.5), Vec3(0.6, 0.4, 0.0), Vec3(1.0, 0.0, 0.0)}) {
      const Vec2 p = b[0] * m.V.row(m.F(t, 0)) + b[1] * m.V.row(m.F(t, 1)) + b[2] * m.V.row(m.F(t, 2));
      const double theta = stripe_phase(m, f, t, b);
      const double want = lambda * X.dot(p) + std::arg(ref);
      max_err = std::max(max_err, std::abs(std::cos(theta) - std::cos(want)));
    }
  }
  REQUIRE(max_err < 1e-6);
}

TEST_CASE("stripes: the phase is continuous across edges and the edge formula matches the faces", "[trace][stripes]") {
  StripeMesh m = jittered_rectangle(150, 100, 61, 41, 0.0, 9);  // edges ~ spacing / 7
  for (Index v = 0; v < m.V.rows(); ++v) {  // a smoothly turning field: phase is not a plane wave
    m.angle[v] = 0.5 + 0.004 * m.V(v, 0) + 0.003 * m.V(v, 1);
  }
  StripeOptions o;
  o.spacing_mm = 18;
  const StripeField f = solve_stripes(m, o);
  REQUIRE(f.residual < 1e-5);
  // A point on an edge evaluated from both faces gives the same cos(theta); a point just inside each face
  // is close to it.
  double max_jump = 0, max_inside = 0;
  for (Index e = 0; e < f.edges.size(); ++e) {
    if (f.edges.faces[e].size() != 2) continue;
    const int a = f.edges.vertices[e][0], c = f.edges.vertices[e][1];
    double vals[2], inside[2];
    for (int s = 0; s < 2; ++s) {
      const Index t = f.edges.faces[e][s];
      Vec3 b = Vec3::Zero(), bi;
      int ka = -1, kc = -1, ko = -1;
      for (int k = 0; k < 3; ++k) {
        if (m.F(t, k) == a) ka = k;
        else if (m.F(t, k) == c) kc = k;
        else ko = k;
      }
      b[ka] = 0.3;
      b[kc] = 0.7;
      bi = b * (1 - 1e-7);
      bi[ko] = 1e-7;
      vals[s] = std::cos(stripe_phase(m, f, t, b));
      inside[s] = std::cos(stripe_phase(m, f, t, bi));
    }
    max_jump = std::max(max_jump, std::abs(vals[0] - vals[1]));
    max_inside = std::max({max_inside, std::abs(inside[0] - vals[0]), std::abs(inside[1] - vals[1])});
  }
  REQUIRE(max_jump == 0.0);
  REQUIRE(max_inside < 1e-2);
}

TEST_CASE("stripes: a radial field on a disk has its singularity and stripe zero at the centre", "[trace][stripes]") {
  const auto d = inflatable::testing::ring_disk(100, 20);
  StripeMesh m;
  m.F = d.F;
  m.V = d.V.leftCols(2);
  m.angle.resize(m.V.rows());
  m.sigma = VecX::Constant(m.V.rows(), 1.45);
  for (Index v = 0; v < m.V.rows(); ++v) m.angle[v] = std::atan2(m.V(v, 1), m.V(v, 0));
  StripeOptions o;
  o.spacing_mm = 20;
  const StripeField f = solve_stripes(m, o);
  REQUIRE(f.field_singular_faces >= 1);  // the zero of psi sits on the centre vertex here
  for (Index t = 0; t < m.F.rows(); ++t) {
    if (f.field_index2[t] == 0 && !f.psi_zero[t]) continue;
    const Vec2 c = (m.V.row(m.F(t, 0)) + m.V.row(m.F(t, 1)) + m.V.row(m.F(t, 2))) / 3.0;
    REQUIRE(c.norm() < 15.0);
  }
  // Away from the centre the stripes are concentric rings: theta grows by 2 pi per spacing along a ray.
  int checked = 0;
  for (Index t = 0; t < m.F.rows(); ++t) {
    const Vec2 c = (m.V.row(m.F(t, 0)) + m.V.row(m.F(t, 1)) + m.V.row(m.F(t, 2))) / 3.0;
    if (c.norm() < 30 || c.norm() > 90) continue;
    const FaceStripe fs = face_stripe(m, f, t);
    // |d theta / d r| from the demodulated field being nearly constant: the carrier dominates.
    for (int k = 0; k < 3; ++k) REQUIRE(std::abs(fs.z[k] - fs.z[0]) < 0.3);
    ++checked;
  }
  REQUIRE(checked > 100);
}

TEST_CASE("stripes: wall width and signed distance", "[trace][stripes]") {
  // sigma_0 = 1.40985 <-> 20 % walls, 1.48598 <-> 10 % walls (ALGORITHMS.md 2.1).
  REQUIRE(canonical_wall_width(1.4098495) / (2 * M_PI) == Approx(0.2).epsilon(1e-4));
  REQUIRE(canonical_wall_width(1.4859762) / (2 * M_PI) == Approx(0.1).epsilon(1e-4));
  REQUIRE(canonical_wall_width(M_PI / 2) == Approx(0.0).margin(1e-12));
  const double c = 1.0;
  REQUIRE(wall_sdf(M_PI, c) == Approx(-0.5));
  REQUIRE(wall_sdf(M_PI + 0.5, c) == Approx(0.0).margin(1e-12));
  REQUIRE(wall_sdf(0.0, c) == Approx(M_PI - 0.5));
  REQUIRE(wall_sdf(-M_PI + 0.25 + 4 * M_PI, c) == Approx(-0.25));
}
