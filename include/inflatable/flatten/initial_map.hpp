// Initial maps of the flattening (ALGORITHMS.md 2.2): least-squares conformal map (LSCM) and the
// local-global iterations of Aharoni et al. 2018 that fit every triangle's Jacobian to the form
// U diag(sigma, 1) V^T with sigma clamped to a range. Positions in the units of V (mm); uv as an n x 2
// array in the same units. Linear systems are solved with a sparse Cholesky factored once.
#pragma once
#include <functional>

#include "inflatable/core/types.hpp"

namespace inflatable::flatten {

// LSCM with vertex `pin0` at (0, 0) and `pin1` (the vertex farthest from pin0, when -1) at
// (|x_pin1 - x_pin0|, 0), then uniformly rescaled so that the triangle areas match the target's in the
// least-squares sense. Throws Error(Solver) if the system is singular (e.g. a degenerate mesh).
MatX2 lscm(const MatX3& V, const MatX3i& F, int pin0 = 0, int pin1 = -1);

struct LocalGlobalReport {
  int iterations = 0;
  double energy = 0;           // 1/2 sum A ||J - M||^2 / sum A at the end (relative to the area)
  double relative_change = 0;  // last relative energy change
  double seconds = 0;
};

// Aharoni local-global: `max_iterations` at most, stopping early when the relative energy change of an
// iteration is below `tolerance` (0 = run all). Vertex 0 is held at its start position. uv is updated.
LocalGlobalReport local_global(const MatX3& V, const MatX3i& F, MatX2& uv, double sigma_min, double sigma_max,
                               int max_iterations, double tolerance,
                               const std::function<void(int, double)>& progress = {});

}  // namespace inflatable::flatten
