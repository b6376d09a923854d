// A planar disk of concentric rings (ring k has 6k vertices), triangulated strip by strip: a target with
// one boundary loop, no symmetry-induced degeneracies and well-shaped triangles.
#pragma once
#include <array>
#include <cmath>
#include <vector>

#include "inflatable/mesh/tri_mesh.hpp"

namespace inflatable::testing {

inline mesh::TriMesh ring_disk(double radius, int rings) {
  std::vector<Vec3> V{Vec3::Zero()};
  std::vector<int> start{0};
  for (int k = 1; k <= rings; ++k) {
    start.push_back(static_cast<int>(V.size()));
    const int n = 6 * k;
    for (int j = 0; j < n; ++j) {
      const double a = 2 * M_PI * (j + 0.5 * (k % 2)) / n;
      V.emplace_back(radius * k / rings * std::cos(a), radius * k / rings * std::sin(a), 0.0);
    }
  }
  std::vector<std::array<int, 3>> F;
  for (int k = 1; k <= rings; ++k) {
    const int n_in = 6 * (k - 1), n_out = 6 * k;
    auto angle = [](int ring, int j) { return 2 * M_PI * (j + 0.5 * (ring % 2)) / (6 * ring); };
    if (k == 1) {
      for (int j = 0; j < 6; ++j) F.push_back({0, start[1] + j, start[1] + (j + 1) % 6});
      continue;
    }
    // Merge the two rings by angle (unwrapped, increasing), advancing on the ring whose next vertex comes
    // first; both orientations (inner, outer, outer+1) and (inner, outer, inner+1) are counter-clockwise.
    const double a0 = angle(k, 0);
    int i0 = 0;  // the inner vertex with the largest angle <= a0 (cyclically)
    double best = -1e9;
    for (int t = 0; t < n_in; ++t) {
      double at = angle(k - 1, t);
      if (at > a0 + 1e-12) at -= 2 * M_PI;
      if (at > best) {
        best = at;
        i0 = t;
      }
    }
    std::vector<double> phi_in(static_cast<std::size_t>(n_in + 1)), phi_out(static_cast<std::size_t>(n_out + 1));
    for (int t = 0; t <= n_in; ++t) phi_in[t] = best + 2 * M_PI * t / n_in;
    for (int t = 0; t <= n_out; ++t) phi_out[t] = a0 + 2 * M_PI * t / n_out;
    auto in_v = [&](int t) { return start[k - 1] + (i0 + t) % n_in; };
    auto out_v = [&](int t) { return start[k] + t % n_out; };
    int i = 0, j = 0;
    while (i < n_in || j < n_out) {
      if (j < n_out && (i == n_in || phi_out[j + 1] <= phi_in[i + 1])) {
        F.push_back({in_v(i), out_v(j), out_v(j + 1)});
        ++j;
      } else {
        F.push_back({in_v(i), out_v(j), in_v(i + 1)});
        ++i;
      }
    }
  }
  mesh::TriMesh m;
  m.V.resize(static_cast<Index>(V.size()), 3);
  for (std::size_t v = 0; v < V.size(); ++v) m.V.row(static_cast<Index>(v)) = V[v].transpose();
  m.F.resize(static_cast<Index>(F.size()), 3);
  for (std::size_t f = 0; f < F.size(); ++f) m.F.row(static_cast<Index>(f)) << F[f][0], F[f][1], F[f][2];
  return m;
}

}  // namespace inflatable::testing
