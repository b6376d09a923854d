// Stripe patterns on the flat sheet (Knoeppel, Crane, Pinkall, Schroeder, "Stripe Patterns on Surfaces",
// SIGGRAPH 2015; paper sec. 5.1; ALGORITHMS.md 3.1-3.2), specialised to a planar domain.
//
// Input: the flattened mesh with, per vertex, the direction u0 of maximal stretch (a line field: angle mod
// pi) and the stretch sigma_0. The stripe phase theta increases by 2 pi per channel spacing along u0, so
// its iso-lines (the walls) run along u1. Unknown: psi : V -> C, |psi| ~ 1, psi_j ~ e^{i omega_ij} psi_i.
//
// Planar specialisation: every tangent plane is the plane itself, so directions are expressed in the
// global frame, parallel transport is the identity and there is no per-vertex reference half-edge - the
// boundary needs no special treatment (the energy has natural boundary conditions).
//   - Representative X_i = (cos phi_i, sin phi_i); an edge ij "crosses sheets" when X_i . X_j < 0 (s = -1).
//   - omega_ij = (lambda / 2) (X_i + s X_j) . (p_j - p_i), lambda = 2 pi / spacing.
//   - E(psi) = sum_edges w_ij |psi~_j - e^{i omega_ij} psi_i|^2, psi~_j = psi_j (s = 1) or conj(psi_j);
//     w_ij = cotan weight (cot a + cot b) / 2 with the angles of field-singular triangles left out and
//     negative weights clamped to 0 (keeps E >= 0 on obtuse meshes).
//   - psi = the eigenvector of the smallest eigenvalue of E relative to the lumped mass M, by inverse
//     iteration on one CHOLMOD factorization of A + eps M (real 2N x 2N form; the conjugations make E only
//     real-quadratic), then normalised to |psi_i| = 1.
// Phase inside a triangle (stripe_phase): corner representatives made consistent with the first corner,
// carrier l linear with l_j - l_i = omega_ij, l_k - l_i = omega_ik, and theta(p) = l(p) + arg z(p) where
// z = sum_m b_m psi_m e^{-i l_m} is the linear interpolation of the demodulated field. A zero of psi inside
// the triangle (a fork of the stripes) is a zero of z, around which theta winds by 2 pi. On an edge the
// symmetric edge formula is used so that both triangles agree (up to theta -> -theta, which cos theta
// and the wall distance ignore).
#pragma once
#include <complex>
#include <vector>

#include "inflatable/core/types.hpp"
#include "inflatable/mesh/mesh_topology.hpp"
#include "inflatable/solve/cholmod.hpp"
#include "inflatable/solve/sparse.hpp"

namespace inflatable::trace {

struct StripeMesh {
  MatX2 V;      // n x 2 (mm)
  MatX3i F;     // CCW
  VecX angle;   // n: direction u0 (stripe phase increases along it), radians, mod pi
  VecX sigma;   // n: stretch sigma_0 (for the wall width)
};

struct StripeOptions {
  double spacing_mm = 20.0;   // wall-centre spacing: lambda = 2 pi / spacing
  int max_iterations = 60;    // inverse iterations
  double tolerance = 1e-10;   // stop when the Rayleigh quotient changes by less than tol * |mu| + 1e-14
  unsigned seed = 1234567;    // random start vector
  solve::CholmodSolver::Ordering ordering = solve::CholmodSolver::Ordering::Amd;
};

struct StripeField {
  mesh::MeshEdges edges;
  VecX omega;                    // per edge, from edges.vertices[e][0] to [1]
  std::vector<signed char> sign; // per edge: +1, or -1 when the edge crosses sheets
  VecX weight;                   // per edge cotan weight (after clamping)
  VecX mass;                     // per vertex lumped area
  std::vector<int> field_index2; // per face: twice the index of the line field around it (0, +-1)
  std::vector<char> psi_zero;    // per face: the demodulated psi winds around it (a stripe fork)
  std::vector<std::complex<double>> psi;  // per vertex, |psi| = 1
  double lambda = 0;
  double eigenvalue = 0;         // Rayleigh quotient E(psi)/(psi^T M psi) before normalisation (1/mm^2)
  double residual = 0;           // |A x - mu M x| / |A x| (relative eigen-residual)
  int iterations = 0;
  Index field_singular_faces = 0, psi_zero_faces = 0;
  double seconds_assembly = 0, seconds_factorization = 0, seconds_iterations = 0;
};

// Representative direction of vertex v.
inline Vec2 stripe_direction(const StripeMesh& m, Index v) {
  return Vec2(std::cos(m.angle[v]), std::sin(m.angle[v]));
}

// The real 2N x 2N matrix of E (upper triangle) for the given edge data: E(x) = x^T A x with
// x = (Re psi_0, Im psi_0, Re psi_1, ...). Exposed for the tests.
struct StripeSystem {
  solve::SparsityPattern pattern;
  std::vector<double> values;
};
StripeSystem stripe_system(const StripeMesh& m, const StripeField& f);

// Direct evaluation of E for any psi (tests: equals x^T A x).
double stripe_energy(const StripeMesh& m, const StripeField& f, const std::vector<std::complex<double>>& psi);

// Everything but psi: edges, omega, signs, weights, mass, field indices.
StripeField stripe_geometry(const StripeMesh& m, const StripeOptions& o);

// Full solve: stripe_geometry + eigenvector + psi-zero flags.
StripeField solve_stripes(const StripeMesh& m, const StripeOptions& o);

// Demodulated corner values of face f (corner representatives consistent with corner 0) and the carrier
// at the corners; exposed so that callers can bound the phase variation over the face.
struct FaceStripe {
  std::complex<double> z[3];
  double carrier[3];
  bool conj[3];
};
FaceStripe face_stripe(const StripeMesh& m, const StripeField& f, Index face);

// Phase theta (radians, any branch) at barycentric coordinates b of face `face`.
double stripe_phase(const StripeMesh& m, const StripeField& f, Index face, const Vec3& b);

// Canonical wall width c(sigma) in [0, 2 pi] (ALGORITHMS.md 2.1) and the signed distance to the walls
// in phase units: sdf = |pi - theta mod 2 pi| - c/2 (negative inside a wall).
double canonical_wall_width(double sigma);
double wall_sdf(double theta, double c);

}  // namespace inflatable::trace
