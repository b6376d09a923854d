// Small triangle meshes built in code for the mesh tests (positions in mm, faces consistently oriented).
#pragma once
#include <array>
#include <cmath>
#include <vector>

#include "inflatable/mesh/tri_mesh.hpp"

namespace inflatable::testing {

inline mesh::TriMesh make_mesh(const std::vector<Vec3>& V, const std::vector<std::array<int, 3>>& F) {
  mesh::TriMesh m;
  m.V.resize(static_cast<Index>(V.size()), 3);
  m.F.resize(static_cast<Index>(F.size()), 3);
  for (std::size_t i = 0; i < V.size(); ++i) m.V.row(static_cast<Index>(i)) = V[i].transpose();
  for (std::size_t i = 0; i < F.size(); ++i) m.F.row(static_cast<Index>(i)) << F[i][0], F[i][1], F[i][2];
  return m;
}

// Quads of an nu x nv vertex lattice (index i + nu j) split into two triangles with alternating diagonals;
// wrap_u / wrap_v glue the last column / row to the first. Counter-clockwise in (u, v).
inline std::vector<std::array<int, 3>> lattice_faces(int nu, int nv, bool wrap_u, bool wrap_v) {
  std::vector<std::array<int, 3>> F;
  const int qu = wrap_u ? nu : nu - 1, qv = wrap_v ? nv : nv - 1;
  for (int j = 0; j < qv; ++j)
    for (int i = 0; i < qu; ++i) {
      const int i1 = (i + 1) % nu, j1 = (j + 1) % nv;
      const int a = i + nu * j, b = i1 + nu * j, c = i + nu * j1, d = i1 + nu * j1;
      if ((i + j) % 2 == 0) {
        F.push_back({a, b, d});
        F.push_back({a, d, c});
      } else {
        F.push_back({a, b, c});
        F.push_back({b, d, c});
      }
    }
  return F;
}

// Planar nx x ny grid with unit spacing in z = 0 (a disk).
inline mesh::TriMesh grid(int nx, int ny) {
  std::vector<Vec3> V;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) V.emplace_back(i, j, 0);
  return make_mesh(V, lattice_faces(nx, ny, false, false));
}

// The 5 x 4 grid bent into a cylinder-like sheet with irrational-looking coordinates (20 V, 24 F).
inline mesh::TriMesh bent_grid() {
  std::vector<Vec3> V;
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 5; ++i) {
      const double u = i / 4.0, w = j / 3.0;
      V.emplace_back(30 * std::sin(1.2 * u) + 0.1 * w, 20 * w + 1.0 / 3.0, 30 * (1 - std::cos(1.2 * u)) + 0.7 * u * w);
    }
  return make_mesh(V, lattice_faces(5, 4, false, false));
}

// Planar ring, radii 1..2, n vertices around, k rings (two boundary loops).
inline mesh::TriMesh annulus(int n, int k) {
  std::vector<Vec3> V;
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < n; ++i) {
      const double r = 1.0 + j / (k - 1.0), t = 2 * M_PI * i / n;
      V.emplace_back(r * std::cos(t), r * std::sin(t), 0);
    }
  return make_mesh(V, lattice_faces(n, k, true, false));
}

// Closed torus, radii 3 and 1, n x m vertices.
inline mesh::TriMesh torus(int n, int m) {
  std::vector<Vec3> V;
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) {
      const double a = 2 * M_PI * i / n, b = 2 * M_PI * j / m, r = 3 + std::cos(b);
      V.emplace_back(r * std::cos(a), r * std::sin(a), std::sin(b));
    }
  return make_mesh(V, lattice_faces(n, m, true, true));
}

// Closed tetrahedron, outward normals.
inline mesh::TriMesh tetrahedron() {
  return make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {{{0, 2, 1}}, {{0, 1, 3}}, {{0, 3, 2}}, {{1, 2, 3}}});
}

// Closed octahedron with vertices on the unit sphere, outward normals.
inline mesh::TriMesh octahedron() {
  std::vector<Vec3> V = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  std::vector<std::array<int, 3>> F;
  for (int sx = 0; sx < 2; ++sx)
    for (int sy = 0; sy < 2; ++sy)
      for (int sz = 0; sz < 2; ++sz) {
        const int x = sx, y = 2 + sy, z = 4 + sz;
        if ((sx + sy + sz) % 2 == 0) F.push_back({x, y, z});
        else F.push_back({x, z, y});
      }
  return make_mesh(V, F);
}

}  // namespace inflatable::testing
