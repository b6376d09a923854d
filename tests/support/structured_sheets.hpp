// Structured sheet meshes with known closed-form behaviour, built without the CGAL mesher so that
// physics tests check the simulator alone.
#pragma once
#include <cmath>
#include <vector>

#include "inflatable/sheet/sheet_mesh.hpp"

namespace inflatable::testing {

// Straight parallel channels along x: `channels` channels of width w separated (and bordered) by walls
// of width d, length `length`; tube strips get `rows_per_channel` interior vertex rows, walls none.
// Sheet-boundary vertices are fused (sealed channel ends). Cells are split by the diagonal through an
// unfused corner so no tube triangle has three fused corners.
inline sheet::SheetMesh straight_channels(int channels, double w, double d, double length, double dx,
                                          int rows_per_channel) {
  std::vector<double> ys;
  std::vector<char> row_fused;
  double y = 0;
  for (int c = 0; c < channels; ++c) {
    // wall [y, y + d]
    ys.push_back(y);
    row_fused.push_back(1);
    ys.push_back(y + d);
    row_fused.push_back(1);
    y += d;
    for (int r = 1; r <= rows_per_channel; ++r) {
      ys.push_back(y + w * r / (rows_per_channel + 1));
      row_fused.push_back(0);
    }
    y += w;
  }
  ys.push_back(y);
  row_fused.push_back(1);
  ys.push_back(y + d);
  row_fused.push_back(1);
  const int nx = static_cast<int>(std::round(length / dx)) + 1;
  const int ny = static_cast<int>(ys.size());
  sheet::SheetMesh m;
  m.V.resize(Index(nx) * ny, 2);
  m.fused.assign(static_cast<std::size_t>(nx * ny), 0);
  auto id = [&](int i, int j) { return j * nx + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      m.V.row(id(i, j)) << length * i / (nx - 1), ys[j];
      const bool boundary = i == 0 || i == nx - 1 || j == 0 || j == ny - 1;
      m.fused[id(i, j)] = (row_fused[j] || boundary) ? 1 : 0;
    }
  std::vector<std::array<int, 3>> faces;
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), e = id(i, j + 1);
      // diagonal a-c unless only b or e is unfused
      const bool use_bd = (!m.fused[b] || !m.fused[e]) && m.fused[a] && m.fused[c];
      if (use_bd) {
        faces.push_back({a, b, e});
        faces.push_back({b, c, e});
      } else {
        faces.push_back({a, b, c});
        faces.push_back({a, c, e});
      }
    }
  m.F.resize(static_cast<Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f) m.F.row(static_cast<Index>(f)) << faces[f][0], faces[f][1], faces[f][2];
  return m;
}

}  // namespace inflatable::testing
