// A layout of straight parallel channels (curves, seeds), meshed by the real mesher in the tests.
#pragma once
#include <cmath>
#include <vector>

#include "inflatable/sheet/layout.hpp"

namespace inflatable::testing {

// `n` channels of width w between n + 1 walls of width d, length `len` (mm), polylines sampled every `seg`.
inline sheet::Layout channel_layout(int n, double w, double d, double len, double seg) {
  sheet::Layout L;
  const int nx = static_cast<int>(std::round(len / seg));
  std::vector<double> ys;
  for (int c = 0; c <= n; ++c) {
    ys.push_back(c * (w + d));
    ys.push_back(c * (w + d) + d);
  }
  const double H = ys.back();
  sheet::Polyline b;
  b.closed = true;
  for (int i = 0; i < nx; ++i) b.points.emplace_back(len * i / nx, 0.0);
  for (std::size_t j = 0; j + 1 < ys.size(); ++j) b.points.emplace_back(len, ys[j]);
  for (int i = nx; i > 0; --i) b.points.emplace_back(len * i / nx, H);
  for (std::size_t j = ys.size() - 1; j > 0; --j) b.points.emplace_back(0.0, ys[j]);
  L.boundary.push_back(b);
  for (std::size_t j = 1; j + 1 < ys.size(); ++j) {
    sheet::Polyline wall;
    for (int i = 0; i <= nx; ++i) wall.points.emplace_back(len * i / nx, ys[j]);
    L.walls.push_back(wall);
  }
  for (int c = 0; c <= n; ++c) L.fused_seeds.emplace_back(len / 2, c * (w + d) + d / 2);
  L.spacing_mm = w + d;
  L.source = "channels";
  return L;
}

}  // namespace inflatable::testing
