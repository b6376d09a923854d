// The `flatten` stage: a target surface in, a planar map within the channels' admissible stretch out
// (paper sec. 5, ALGORITHMS.md 2). Pipeline: scale -> checks -> shape operator and dual stencil -> LSCM ->
// local-global (Aharoni et al.) -> Newton on the regularized energy, once per round of the weight
// schedule -> per-face fields and a feasibility report.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "inflatable/core/config.hpp"
#include "inflatable/flatten/flatten_energy.hpp"
#include "inflatable/flatten/initial_map.hpp"
#include "inflatable/flatten/stretch_range.hpp"
#include "inflatable/solve/newton.hpp"

namespace inflatable::flatten {

const Json& default_config();
const std::vector<ConfigRule>& config_rules();

struct RoundReport {
  int level = 0;  // 0 = the input mesh, k = after k Loop subdivisions
  FlattenWeights weights;
  FlattenTerms terms;  // at the end of the round
  solve::NewtonReport newton;
};

struct Feasibility {
  double in_range_fraction = 0;         // area fraction with s0 in [sigma_min - margin, sigma_max + margin]
  double strict_in_range_fraction = 0;  // ... in [sigma_min, sigma_max]
  double above_range_fraction = 0;      // s0 > sigma_max + margin: the target needs more contraction
  double below_range_fraction = 0;      // s0 < sigma_min - margin
  double sigma1_ok_fraction = 0;        // |s1 - 1| <= sigma1_tolerance
  double mean_abs_sigma1_dev = 0;       // area-weighted mean |s1 - 1|
  double max_abs_sigma1_dev = 0;
  double mean_direction_change_deg = 0; // mean angle between the channel directions of edge-adjacent faces
  int interior_singularities = 0;       // interior vertices around which the direction field turns
  int inverted_faces = 0;
  double s0_min = 0, s0_max = 0, s0_mean = 0;
};

struct FlattenResult {
  MatX3 V;    // the scaled target (mm)
  MatX3i F;
  double scale = 1;  // applied to the input coordinates
  MatX2 uv;          // flat map (mm)
  StretchRange range;
  ChannelGeometry channels;
  VecX sigma0, sigma1, angle;  // per face; angle = channel direction (u1) in the plane, radians in [0, pi)
  Feasibility feasibility;
  LocalGlobalReport local_global;
  double lscm_seconds = 0, setup_seconds = 0, newton_seconds = 0;
  std::vector<RoundReport> rounds;
  std::string stencil;
  Index stencil_pairs = 0;
  double surface_area_mm2 = 0;
  int boundary_loops = 0;
};

using FlattenProgress = std::function<void(const std::string& phase, int round, const solve::NewtonIteration*)>;

// Target given as a mesh already read (and validated) from `source`. With /target/subdivide = k > 0 the
// whole weight schedule runs on the input mesh, the map is carried to each Loop subdivision level (new
// vertices at the uv midpoints of their edges) and the last round is repeated there; the result refers to
// the finest level. Throws Error(Input) for a target too
// small for the channel spacing, Error(Config) for inconsistent channel geometry; Newton trouble in a
// round is recorded in its report (the stage goes on with the next round from the last iterate).
FlattenResult run_flatten(const MatX3& V, const MatX3i& F, const std::string& source, const Json& config,
                          const FlattenProgress& progress = {});

// Consistency checks a rule table cannot express (schedule lists of equal length, channel geometry that
// leaves a wall-fraction range); throws Error(Config) starting with `source` (the config file's name).
void check_config(const Json& cfg, const std::string& source);

// Evaluate the fields and the feasibility of a map (used by run_flatten and the tests).
void face_fields(const MatX3& V, const MatX3i& F, const MatX2& uv, VecX& sigma0, VecX& sigma1, VecX& angle);
Feasibility assess(const MatX3& V, const MatX3i& F, const MatX2& uv, const StretchRange& range, double margin,
                   double sigma1_tolerance);

}  // namespace inflatable::flatten
