// Small analytic target surfaces (triangle meshes) for the geometry tests: icosphere, cylinder, planar
// and height-field grids, and rigid motions. Header-only, deterministic (fixed-seed std::mt19937).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::testing {

constexpr double kPi = 3.14159265358979323846;

struct TriMesh {
  MatX3 V;
  MatX3i F;
};

inline TriMesh from_vectors(const std::vector<Vec3>& v, const std::vector<Eigen::Vector3i>& f) {
  TriMesh m;
  m.V.resize(static_cast<Index>(v.size()), 3);
  m.F.resize(static_cast<Index>(f.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i) m.V.row(static_cast<Index>(i)) = v[i].transpose();
  for (std::size_t i = 0; i < f.size(); ++i) m.F.row(static_cast<Index>(i)) = f[i].transpose();
  return m;
}

// Reverses the orientation of every face (normals flip).
inline TriMesh flipped(TriMesh m) {
  for (Index f = 0; f < m.F.rows(); ++f) std::swap(m.F(f, 1), m.F(f, 2));
  return m;
}

// Icosphere of radius R centred at the origin, `levels` 1:4 subdivisions, outward (CCW) faces.
inline TriMesh icosphere(int levels, double R) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                         {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (Vec3& p : v) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::make_pair(std::min(a, b), std::max(a, b));
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[static_cast<std::size_t>(a)] + v[static_cast<std::size_t>(b)]).normalized());
      const int id = static_cast<int>(v.size()) - 1;
      mid.emplace(key, id);
      return id;
    };
    std::vector<Eigen::Vector3i> g;
    for (const auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      g.push_back({tri[0], a, c});
      g.push_back({tri[1], b, a});
      g.push_back({tri[2], c, b});
      g.push_back({a, b, c});
    }
    f = std::move(g);
  }
  for (Vec3& p : v) p *= R;
  return from_vectors(v, f);
}

// Closed-around cylinder x = R cos(theta), y = R sin(theta), z in [0, length]; n_theta x (n_z + 1)
// vertices, quads split along alternating diagonals; outward faces (flip for inward).
inline TriMesh cylinder(double R, int n_theta, int n_z, double length) {
  std::vector<Vec3> v;
  std::vector<Eigen::Vector3i> f;
  for (int j = 0; j <= n_z; ++j) {
    for (int i = 0; i < n_theta; ++i) {
      const double th = 2.0 * kPi * i / n_theta;
      v.emplace_back(R * std::cos(th), R * std::sin(th), length * j / n_z);
    }
  }
  auto id = [&](int i, int j) { return j * n_theta + (i % n_theta); };
  for (int j = 0; j < n_z; ++j) {
    for (int i = 0; i < n_theta; ++i) {
      const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      if ((i + j) % 2 == 0) {
        f.push_back({a, b, c});
        f.push_back({a, c, d});
      } else {
        f.push_back({a, b, d});
        f.push_back({b, c, d});
      }
    }
  }
  return from_vectors(v, f);
}

// Planar grid on [0, nx h] x [0, ny h] (z = 0), CCW seen from +z; interior vertices jittered by up to
// jitter * h in x and y (uniform, fixed seed); quads split along alternating diagonals (interior
// valences 4 and 8), or all along the same diagonal (valence 6) if !alternate.
inline TriMesh planar_grid(int nx, int ny, double h, double jitter, unsigned seed = 1, bool alternate = true) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Vec3> v;
  std::vector<Eigen::Vector3i> f;
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      Vec3 p(i * h, j * h, 0.0);
      const double jx = u(rng), jy = u(rng);
      if (i > 0 && i < nx && j > 0 && j < ny) {
        p.x() += jitter * h * jx;
        p.y() += jitter * h * jy;
      }
      v.push_back(p);
    }
  }
  auto id = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      if (!alternate || (i + j) % 2 == 0) {
        f.push_back({a, b, c});
        f.push_back({a, c, d});
      } else {
        f.push_back({a, b, d});
        f.push_back({b, c, d});
      }
    }
  }
  return from_vectors(v, f);
}

// The planar grid centred at the origin and lifted onto z = height(x, y).
template <class Height>
TriMesh height_field(int n, double h, double jitter, Height&& height, unsigned seed = 1) {
  TriMesh m = planar_grid(n, n, h, jitter, seed);
  const double c = 0.5 * n * h;
  for (Index v = 0; v < m.V.rows(); ++v) {
    m.V(v, 0) -= c;
    m.V(v, 1) -= c;
    m.V(v, 2) = height(m.V(v, 0), m.V(v, 1));
  }
  return m;
}

// x -> Q x + t for every vertex.
inline TriMesh rigidly_moved(TriMesh m, const Mat3& Q, const Vec3& t) {
  for (Index v = 0; v < m.V.rows(); ++v) m.V.row(v) = (Q * m.V.row(v).transpose() + t).transpose();
  return m;
}

inline Mat3 some_rotation() {
  return (Eigen::AngleAxisd(0.7, Vec3(1.0, 2.0, -0.5).normalized()) * Eigen::AngleAxisd(-1.9, Vec3::UnitZ()))
      .toRotationMatrix();
}

}  // namespace inflatable::testing
