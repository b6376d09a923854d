#include "inflatable/trace/trace.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/flatten/flatten.hpp"
#include "inflatable/geometry/polyline.hpp"
#include "inflatable/geometry/triangle_locator.hpp"
#include "inflatable/mesh/mesh_topology.hpp"
#include "inflatable/mesh/refine.hpp"
#include "inflatable/sheet/mesher.hpp"
#include "inflatable/trace/contours.hpp"
#include "inflatable/trace/stripes.hpp"

namespace inflatable::trace {

namespace {

constexpr double kPi = 3.14159265358979323846;
using T = ConfigRule::Type;
using geometry::Curve;

}  // namespace

const Json& default_config() {
  static const Json j = Json::parse(R"({
    "stripes": {"spacing_mm": 0, "samples_per_period": 8, "max_iterations": 60, "tolerance": 1e-10, "seed": 1234567,
                "ordering": "amd"},
    "contours": {"resolution_mm": 0.4},
    "equalize": {"sheet_rounds": 3, "radius_fraction": 0.75, "max_factor": 1.6, "tolerance": 0.03},
    "cleanup": {"min_contour_length_mm": 10, "glancing_angle_deg": 45, "min_corner_angle_deg": 30, "trim_distance_fraction": 0.2,
                "edge_length_mm": 4, "tolerance_mm": 0.1, "merge_distance_fraction": 0.05,
                "boundary_snap_fraction": 0},
    "loops": {"break": true, "gap_width_fraction": 0.3, "min_channel_area_fraction": 0.25,
              "min_channel_width_fraction": 0.15},
    "meshing": {"max_area_mm2": 0, "min_angle_deg": 20, "wall_interior_vertices": false, "wall_min_angle": true,
                "spurious_edge_min_rel_length": 0.3},
    "check": {"cell_spacings": 3, "window_spacings": 1.5, "min_cell_coverage": 0.9}
  })");
  return j;
}

const std::vector<ConfigRule>& config_rules() {
  static const std::vector<ConfigRule> r = {
      {"/stripes/spacing_mm", T::Number, 0, 1e6, false, {}, "wall-centre spacing of the stripes (mm); 0 = the flattening's channel spacing"},
      {"/stripes/samples_per_period", T::Number, 3, 1e3, false, {}, "refine the flat mesh until every edge is below spacing / this"},
      {"/stripes/max_iterations", T::Integer, 1, 1e6, false, {}, "inverse-power iterations of the stripe eigenproblem at most"},
      {"/stripes/tolerance", T::Number, 0, 1, false, {}, "stop the iterations when the eigenvalue estimate changes by less than this (relative)"},
      {"/stripes/seed", T::Integer, 0, 4294967295.0, false, {}, "seed of the random start vector (the result is deterministic for a seed)"},
      {"/stripes/ordering", T::String, 0, 0, false, {"amd", "metis", "nesdis", "auto"}, "fill-reducing ordering of the stripe system's factorization"},
      {"/contours/resolution_mm", T::Number, 0, 1e3, true, {}, "sample spacing of the wall distance near the walls (mm)"},
      {"/equalize/sheet_rounds", T::Integer, 0, 100, false, {}, "re-trace this many times, each with the widths corrected from the wall faces of the sheet just built (clean-up included); 0 = the width c(sigma_0) everywhere"},
      {"/equalize/radius_fraction", T::Number, 0, 100, true, {}, "standard deviation of the equalization window, x spacing"},
      {"/equalize/tolerance", T::Number, 0, 1, false, {}, "relative deviation of the windowed wall fraction left alone (larger ones are corrected down to it)"},
      {"/equalize/max_factor", T::Number, 1, 10, false, {}, "the width may change by at most this factor either way"},
      {"/cleanup/min_contour_length_mm", T::Number, 0, 1e6, false, {}, "drop wall contours shorter than this (mm)"},
      {"/cleanup/glancing_angle_deg", T::Number, 0, 90, false, {}, "trim wall ends meeting the sheet boundary at a smaller angle, and drop walls with such an end that stay within the trim distance of the boundary (deg; 0 = off)"},
      {"/cleanup/min_corner_angle_deg", T::Number, 0, 90, false, {}, "blunt sharper corners of the curves (wall tips at stripe forks) by cutting them off (deg; 0 = off)"},
      {"/cleanup/trim_distance_fraction", T::Number, 0, 10, true, {}, "a trimmed end leaves the curve where it is this x spacing away from the boundary and runs straight to it"},
      {"/cleanup/edge_length_mm", T::Number, 0, 1e6, true, {}, "longest segment of the output curves (mm)"},
      {"/cleanup/tolerance_mm", T::Number, 0, 1e6, true, {}, "largest distance of the output curves from the traced zero set (mm)"},
      {"/cleanup/merge_distance_fraction", T::Number, 0, 1, false, {}, "remove curve points closer than this x spacing to another curve (0 = off)"},
      {"/cleanup/boundary_snap_fraction", T::Number, 0, 1, false, {}, "a wall end closer than this x spacing to a boundary vertex moves onto it"},
      {"/loops/break", T::Boolean, 0, 0, false, {}, "open channels sealed off from the sheet boundary by a gap through a wall"},
      {"/loops/gap_width_fraction", T::Number, 0, 10, true, {}, "width of such a gap, x spacing"},
      {"/loops/min_channel_area_fraction", T::Number, 0, 1e3, false, {}, "channels smaller than this x spacing^2 are fused (not opened)"},
      {"/loops/min_channel_width_fraction", T::Number, 0, 1e3, false, {}, "channels narrower than this x spacing on average (2 area / perimeter) are fused (e.g. slivers along the boundary)"},
      {"/meshing/max_area_mm2", T::Number, 0, 1e9, false, {}, "largest channel triangle (mm^2); 0 = spacing^2 / 50"},
      {"/meshing/min_angle_deg", T::Number, 0, 30, false, {}, "smallest channel triangle angle (deg)"},
      {"/meshing/wall_interior_vertices", T::Boolean, 0, 0, false, {}, "allow vertices inside walls (walls are then refined like channels)"},
      {"/meshing/wall_min_angle", T::Boolean, 0, 0, false, {}, "refine walls for the angle bound only: interior wall vertices only where thin walls need them"},
      {"/meshing/spurious_edge_min_rel_length", T::Number, 0, 1e3, false, {}, "split channel edges joining two fused vertices longer than this x mean edge"},
      {"/check/cell_spacings", T::Number, 0.5, 1e3, false, {}, "wall-fraction check: square cells of this many spacings"},
      {"/check/window_spacings", T::Number, 0.25, 1e3, false, {}, "wall-fraction check: also in Gaussian windows of this standard deviation (x spacing) on a grid of one spacing"},
      {"/check/min_cell_coverage", T::Number, 0, 1, false, {}, "wall-fraction check: only cells (windows: weight) covered by the sheet to at least this fraction"},
  };
  return r;
}

namespace {

double tri_area(const Vec2& a, const Vec2& b, const Vec2& c) {
  return 0.5 * ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
}

// Clusters of flagged faces connected through shared vertices.
int count_clusters(const MatX3i& F, const std::vector<char>& flag) {
  std::vector<int> parent(static_cast<std::size_t>(F.rows()));
  std::iota(parent.begin(), parent.end(), 0);
  std::function<int(int)> find = [&](int x) {
    while (parent[static_cast<std::size_t>(x)] != x) x = parent[static_cast<std::size_t>(x)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(x)])];
    return x;
  };
  std::unordered_map<int, int> first;  // vertex -> a flagged face
  for (Index f = 0; f < F.rows(); ++f) {
    if (!flag[static_cast<std::size_t>(f)]) continue;
    for (int k = 0; k < 3; ++k) {
      auto [it, inserted] = first.emplace(F(f, k), static_cast<int>(f));
      if (!inserted) parent[static_cast<std::size_t>(find(static_cast<int>(f)))] = find(it->second);
    }
  }
  int n = 0;
  for (Index f = 0; f < F.rows(); ++f) n += flag[static_cast<std::size_t>(f)] && find(static_cast<int>(f)) == f;
  return n;
}

// Wall-width equalization (README, trace method step 7). With the width c(sigma_0) in phase units the
// walls take the asked share of the area wherever the phase runs evenly; around stripe forks it does not
// (the phase stalls short of pi in a widened channel, or a wall thins to its tip), and the clean-up (short
// contours dropped, tips blunted) removes a little more there.
// The equalizer keeps a width factor per stripe-mesh vertex. A round compares, in a Gaussian window
// around each vertex (standard deviation sigma; masses splatted bilinearly on a grid of sigma / 8 and
// convolved separably), the wall area of a traced sheet (clean-up included) to the area c(sigma_0) / 2 pi
// asks for, and multiplies the factor by their ratio beyond the tolerance (clamped to [1/max, max]),
// fading the correction out where the window is cut by the sheet boundary. The window's response at the
// stripe period, exp(-2 pi^2 sigma^2 / spacing^2), is ~1e-5 for sigma = 0.75 spacing, so a regular field
// keeps c(sigma_0) (the tolerance absorbs the rest).
class WidthEqualizer {
 public:
  WidthEqualizer(const StripeMesh& sm, const VecX& asked, double sigma_mm, double max_factor, double tolerance)
      : sm_(sm), asked_(asked), cw_(asked), factor_(VecX::Ones(sm.V.rows())), sigma_(sigma_mm), max_(max_factor),
        tol_(tolerance) {
    for (Index v = 0; v < sm.V.rows(); ++v) box_.extend(sm.V.row(v).transpose());
    // Grid of sigma / 8 with a margin of 3 sigma, so windows near the sheet boundary are not clipped.
    h_ = sigma_ / 8.0;
    margin_ = 3.0 * sigma_;
    gx_ = static_cast<long>((box_.sizes().x() + 2 * margin_) / h_) + 2;
    gy_ = static_cast<long>((box_.sizes().y() + 2 * margin_) / h_) + 2;
    const Index nf = sm.F.rows();
    std::vector<double> area(static_cast<std::size_t>(nf));
    std::vector<Vec2> centroid(static_cast<std::size_t>(nf));
    std::vector<double> ask(static_cast<std::size_t>(nf));
    for (Index f = 0; f < nf; ++f) {
      const Vec2 a = sm.V.row(sm.F(f, 0)).transpose(), b = sm.V.row(sm.F(f, 1)).transpose(), c = sm.V.row(sm.F(f, 2)).transpose();
      area[static_cast<std::size_t>(f)] = std::abs(tri_area(a, b, c));
      centroid[static_cast<std::size_t>(f)] = (a + b + c) / 3.0;
      ask[static_cast<std::size_t>(f)] = area[static_cast<std::size_t>(f)] * (asked[sm.F(f, 0)] + asked[sm.F(f, 1)] + asked[sm.F(f, 2)]) / (6.0 * kPi);
    }
    area_s_ = smooth(splat(centroid, area));
    ask_s_ = smooth(splat(centroid, ask));
  }

  const VecX& widths() const { return cw_; }

  void sheet_round(const sheet::SheetMesh& S) {
    std::vector<Vec2> pts;
    std::vector<double> wall;
    for (Index f = 0; f < S.num_faces(); ++f) {
      if (!S.is_wall_face(f)) continue;
      const Vec2 a = S.V.row(S.F(f, 0)).transpose(), b = S.V.row(S.F(f, 1)).transpose(), c = S.V.row(S.F(f, 2)).transpose();
      pts.push_back((a + b + c) / 3.0);
      wall.push_back(std::abs(tri_area(a, b, c)));
    }
    update(smooth(splat(pts, wall)));
  }

 private:
  // Bilinear splat of point masses onto the grid (first-order exact positions).
  std::vector<double> splat(const std::vector<Vec2>& p, const std::vector<double>& m) const {
    std::vector<double> g(static_cast<std::size_t>(gx_ * gy_), 0.0);
    for (std::size_t k = 0; k < p.size(); ++k) {
      const double x = (p[k].x() - box_.min().x() + margin_) / h_, y = (p[k].y() - box_.min().y() + margin_) / h_;
      const long i = std::clamp(static_cast<long>(std::floor(x)), 0L, gx_ - 2), j = std::clamp(static_cast<long>(std::floor(y)), 0L, gy_ - 2);
      const double fx = std::clamp(x - static_cast<double>(i), 0.0, 1.0), fy = std::clamp(y - static_cast<double>(j), 0.0, 1.0);
      g[static_cast<std::size_t>(j * gx_ + i)] += m[k] * (1 - fx) * (1 - fy);
      g[static_cast<std::size_t>(j * gx_ + i + 1)] += m[k] * fx * (1 - fy);
      g[static_cast<std::size_t>((j + 1) * gx_ + i)] += m[k] * (1 - fx) * fy;
      g[static_cast<std::size_t>((j + 1) * gx_ + i + 1)] += m[k] * fx * fy;
    }
    return g;
  }

  // Separable Gaussian convolution (standard deviation sigma), truncated at 3 sigma.
  std::vector<double> smooth(const std::vector<double>& g) const {
    const long r = static_cast<long>(std::ceil(3.0 * sigma_ / h_));
    std::vector<double> kernel(static_cast<std::size_t>(2 * r + 1));
    for (long k = -r; k <= r; ++k) kernel[static_cast<std::size_t>(k + r)] = std::exp(-0.5 * std::pow(static_cast<double>(k) * h_ / sigma_, 2));
    std::vector<double> t(g.size(), 0.0), out(g.size(), 0.0);
#pragma omp parallel for schedule(static)
    for (long j = 0; j < gy_; ++j)
      for (long i = 0; i < gx_; ++i) {
        double acc = 0;
        for (long k = std::max(-r, -i); k <= std::min(r, gx_ - 1 - i); ++k) acc += kernel[static_cast<std::size_t>(k + r)] * g[static_cast<std::size_t>(j * gx_ + i + k)];
        t[static_cast<std::size_t>(j * gx_ + i)] = acc;
      }
#pragma omp parallel for schedule(static)
    for (long j = 0; j < gy_; ++j)
      for (long i = 0; i < gx_; ++i) {
        double acc = 0;
        for (long k = std::max(-r, -j); k <= std::min(r, gy_ - 1 - j); ++k) acc += kernel[static_cast<std::size_t>(k + r)] * t[static_cast<std::size_t>((j + k) * gx_ + i)];
        out[static_cast<std::size_t>(j * gx_ + i)] = acc;
      }
    return out;
  }

  double sample(const std::vector<double>& g, const Vec2& p) const {
    const double x = (p.x() - box_.min().x() + margin_) / h_, y = (p.y() - box_.min().y() + margin_) / h_;
    const long i = std::clamp(static_cast<long>(std::floor(x)), 0L, gx_ - 2), j = std::clamp(static_cast<long>(std::floor(y)), 0L, gy_ - 2);
    const double fx = std::clamp(x - static_cast<double>(i), 0.0, 1.0), fy = std::clamp(y - static_cast<double>(j), 0.0, 1.0);
    return (1 - fx) * (1 - fy) * g[static_cast<std::size_t>(j * gx_ + i)] + fx * (1 - fy) * g[static_cast<std::size_t>(j * gx_ + i + 1)] +
           (1 - fx) * fy * g[static_cast<std::size_t>((j + 1) * gx_ + i)] + fx * fy * g[static_cast<std::size_t>((j + 1) * gx_ + i + 1)];
  }

  void update(const std::vector<double>& got_s) {
    const Index nv = sm_.V.rows();
    // Full window weight of one unit of area per grid cell: the discrete Gaussian's sum, (sum_k kernel)^2 h^2.
    const long r = static_cast<long>(std::ceil(3.0 * sigma_ / h_));
    double ks = 0;
    for (long k = -r; k <= r; ++k) ks += std::exp(-0.5 * std::pow(static_cast<double>(k) * h_ / sigma_, 2));
    const double full = ks * ks * h_ * h_;
    for (Index v = 0; v < nv; ++v) {
      const Vec2 p = sm_.V.row(v).transpose();
      const double sa = sample(ask_s_, p), sg = sample(got_s, p);
      // A window cut by the sheet boundary holds a partial period whose share depends on where the
      // stripes meet the boundary (and on slivers fused along it), not on the walls: no correction at
      // coverage <= 0.9 (1.3 sigma from a straight boundary), full from 0.99 (2.3 sigma).
      const double cov = sample(area_s_, p) / full;
      const double t = std::clamp((cov - 0.9) / 0.09, 0.0, 1.0);
      // Deviations within the tolerance are left alone (a regular field keeps exactly c(sigma_0)); larger
      // ones are corrected down to the tolerance.
      double ratio = sg > 0 ? sa / sg : max_;
      ratio = ratio > 1 ? std::max(1.0, ratio / (1 + tol_)) : std::min(1.0, ratio * (1 + tol_));
      factor_[v] = std::clamp(factor_[v] * std::pow(ratio, t * t * (3 - 2 * t)), 1.0 / max_, max_);
      cw_[v] = std::min(asked_[v] * factor_[v], kPi);
    }
  }

  const StripeMesh& sm_;
  VecX asked_, cw_, factor_;
  double sigma_, max_, tol_, h_ = 1, margin_ = 0;
  Eigen::AlignedBox2d box_;
  long gx_ = 2, gy_ = 2;
  std::vector<double> area_s_, ask_s_;
};

struct BoundaryPoint {
  int loop = -1, segment = -1;
  double t = 0;
  Vec2 point{0, 0};
  double distance = std::numeric_limits<double>::infinity();
};

struct Boundary {
  std::vector<std::vector<Vec2>> loops;  // outer first (CCW), then holes
  std::vector<Curve> curves;             // the same loops as closed curves, for closest-point queries
  BoundaryPoint closest(const Vec2& p) const {
    BoundaryPoint best;
    for (std::size_t l = 0; l < curves.size(); ++l) {
      const geometry::PolylinePoint q = geometry::closest_point(curves[l], p);
      if (q.distance < best.distance) {
        best = {static_cast<int>(l), static_cast<int>(q.segment), q.t, q.point, q.distance};
      }
    }
    return best;
  }
};

// Proper or touching intersection of segments ab and pq (shared endpoints do not count).
bool segments_cross(const Vec2& a, const Vec2& b, const Vec2& p, const Vec2& q) {
  if (a == p || a == q || b == p || b == q) return false;
  auto orient = [](const Vec2& x, const Vec2& y, const Vec2& z) {
    const double v = (y - x).x() * (z - x).y() - (y - x).y() * (z - x).x();
    return (v > 0) - (v < 0);
  };
  const int o1 = orient(a, b, p), o2 = orient(a, b, q), o3 = orient(p, q, a), o4 = orient(p, q, b);
  if (o1 != o2 && o3 != o4) return true;
  auto on = [](const Vec2& x, const Vec2& y, const Vec2& z) {  // z on segment xy, given collinear
    return std::min(x.x(), y.x()) <= z.x() && z.x() <= std::max(x.x(), y.x()) && std::min(x.y(), y.y()) <= z.y() &&
           z.y() <= std::max(x.y(), y.y());
  };
  return (o1 == 0 && on(a, b, p)) || (o2 == 0 && on(a, b, q)) || (o3 == 0 && on(p, q, a)) || (o4 == 0 && on(p, q, b));
}

// Does segment ab cross or touch a segment of any curve (except curves[skip]; shared endpoints do not count)?
bool crosses_curves(const Vec2& a, const Vec2& b, const std::vector<Curve>& curves,
                    std::size_t skip = static_cast<std::size_t>(-1)) {
  for (std::size_t j = 0; j < curves.size(); ++j) {
    if (j == skip) continue;
    const auto& P = curves[j].points;
    const std::size_t n = P.size(), m = curves[j].closed ? n : n - 1;
    for (std::size_t i = 0; i < m; ++i) {
      if (segments_cross(a, b, P[i], P[(i + 1) % n])) return true;
    }
  }
  return false;
}

// Replaces the interval [s0, s1] (arclength; for a closed curve taken modulo the length, s0 < s1 < s0 + L)
// of a curve by nothing: returns the remaining pieces (open), each with at least 2 points.
std::vector<Curve> cut_interval(const Curve& c, double s0, double s1) {
  const auto& P = c.points;
  const std::size_t n = P.size();
  std::vector<double> S(n + 1, 0.0);
  const std::size_t m = c.closed ? n : n - 1;
  for (std::size_t i = 0; i < m; ++i) S[i + 1] = S[i] + (P[(i + 1) % n] - P[i]).norm();
  const double L = S[m];
  if (!(L > 0)) return {};
  auto point_at = [&](double s) { return geometry::point_at_arclength(c, s); };
  // Points strictly between s1 and s0 + L (closed) or outside [s0, s1] (open), in curve order.
  std::vector<Curve> out;
  if (c.closed) {
    Curve piece;
    piece.points.push_back(point_at(s1));
    // Collect vertices with arclength in (s1, s0 + L) in increasing order.
    std::vector<std::pair<double, Vec2>> pts;
    for (std::size_t k = 0; k < n; ++k) {
      double sv = S[k];
      while (sv <= s1) sv += L;
      if (sv < s0 + L) pts.emplace_back(sv, P[k]);
    }
    std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& q : pts) piece.points.push_back(q.second);
    piece.points.push_back(point_at(s0));
    out.push_back(piece);
  } else {
    if (s0 > 0) {
      Curve a;
      for (std::size_t k = 0; k < n && S[k] < s0; ++k) a.points.push_back(P[k]);
      a.points.push_back(point_at(s0));
      if (a.points.size() >= 2) out.push_back(a);
    }
    if (s1 < L) {
      Curve b;
      b.points.push_back(point_at(s1));
      for (std::size_t k = 0; k < n; ++k) {
        if (S[k] > s1) b.points.push_back(P[k]);
      }
      if (b.points.size() >= 2) out.push_back(b);
    }
  }
  return out;
}


}  // namespace

TraceResult run_trace(const TraceInput& in, const Json& cfg, const TraceProgress& progress) {
  auto phase = [&](const std::string& p) {
    if (progress) progress(p);
  };
  const std::string src = in.source.empty() ? std::string("flattening") : in.source;
  if (in.F.rows() == 0) throw_input(src + ": the flattening has no faces");
  if (in.uv.rows() != in.target_V.rows()) {
    throw_input(src + ": the flat map has " + std::to_string(in.uv.rows()) + " vertices but the target has " +
                std::to_string(in.target_V.rows()) + " (they must match one to one)");
  }
  if (!in.uv.allFinite() || !in.target_V.allFinite()) throw_input(src + ": non-finite vertex coordinates");
  TraceResult res;
  TraceReport& rep = res.report;
  Stopwatch sw;

  const double spacing = cfg["stripes"]["spacing_mm"].get<double>() > 0 ? cfg["stripes"]["spacing_mm"].get<double>() : in.spacing_mm;
  if (!(spacing > 0)) throw_config(src + ": channel spacing must be > 0");
  rep.spacing_mm = spacing;
  const double smin = in.sigma_min, smax = in.sigma_max;

  // --- 1. fields at the vertices, refinement ------------------------------------------------------------
  phase("fields");
  MatX3i F = in.F;
  {
    double total = 0;
    for (Index f = 0; f < F.rows(); ++f) total += tri_area(in.uv.row(F(f, 0)), in.uv.row(F(f, 1)), in.uv.row(F(f, 2)));
    if (total < 0) F.col(1).swap(F.col(2));  // a mirrored map: keep the faces counter-clockwise
  }
  rep.flat_faces = F.rows();
  const Index nv = in.uv.rows();
  Eigen::MatrixXd attr = Eigen::MatrixXd::Zero(nv, 3);
  {
    // Per face (flatten's own evaluation): sigma_0 and the channel direction u1; the stripe direction u0 is
    // perpendicular, so its doubled angle is that of u1 plus pi.
    VecX s0, s1, ang;
    flatten::face_fields(in.target_V, in.F, in.uv, s0, s1, ang);
    VecX wsum = VecX::Zero(nv);
    for (Index f = 0; f < F.rows(); ++f) {
      const double w = std::abs(tri_area(in.uv.row(F(f, 0)), in.uv.row(F(f, 1)), in.uv.row(F(f, 2))));
      for (int k = 0; k < 3; ++k) {
        attr(F(f, k), 0) -= w * std::cos(2 * ang[f]);
        attr(F(f, k), 1) -= w * std::sin(2 * ang[f]);
        attr(F(f, k), 2) += w * s0[f];
        wsum[F(f, k)] += w;
      }
    }
    for (Index v = 0; v < nv; ++v) attr(v, 2) = wsum[v] > 0 ? attr(v, 2) / wsum[v] : 0.5 * (smin + smax);
  }
  mesh::RefineResult refined = mesh::refine_longest_edge(in.uv, F, attr, spacing / cfg["stripes"]["samples_per_period"].get<double>());
  StripeMesh sm;
  sm.V = refined.V;
  sm.F = refined.F;
  sm.angle.resize(sm.V.rows());
  sm.sigma.resize(sm.V.rows());
  for (Index v = 0; v < sm.V.rows(); ++v) {
    sm.angle[v] = 0.5 * std::atan2(refined.attributes(v, 1), refined.attributes(v, 0));
    sm.sigma[v] = std::clamp(refined.attributes(v, 2), smin, smax);
  }
  rep.stripe_vertices = sm.V.rows();
  rep.stripe_faces = sm.F.rows();
  rep.t_fields = sw.seconds();

  // --- 2. stripes ----------------------------------------------------------------------------------------
  phase("stripes");
  StripeOptions so;
  so.spacing_mm = spacing;
  so.max_iterations = cfg["stripes"]["max_iterations"].get<int>();
  so.tolerance = cfg["stripes"]["tolerance"].get<double>();
  so.seed = cfg["stripes"]["seed"].get<unsigned>();
  {
    const std::string o = cfg["stripes"]["ordering"].get<std::string>();
    using O = solve::CholmodSolver::Ordering;
    so.ordering = o == "metis" ? O::Metis : o == "nesdis" ? O::Nesdis : o == "auto" ? O::Auto : O::Amd;
  }
  const StripeField sf = solve_stripes(sm, so);
  rep.stripe_iterations = sf.iterations;
  rep.stripe_eigenvalue = sf.eigenvalue;
  rep.stripe_residual = sf.residual;
  {
    std::vector<char> fs(static_cast<std::size_t>(sm.F.rows()));
    for (Index f = 0; f < sm.F.rows(); ++f) fs[static_cast<std::size_t>(f)] = sf.field_index2[static_cast<std::size_t>(f)] != 0;
    rep.field_singularities = count_clusters(sm.F, fs);
    rep.stripe_forks = count_clusters(sm.F, sf.psi_zero);
  }
  rep.t_stripes = sw.seconds() - rep.t_fields;

  // --- 3. wall widths, then (per pass) contours, clean-up, regions and the sheet mesh ----------------------
  phase("equalize");
  VecX cw_asked(sm.V.rows());
  for (Index v = 0; v < sm.V.rows(); ++v) cw_asked[v] = canonical_wall_width(sm.sigma[v]);
  // Wall widths used by the wall distance: the canonical ones, equalized around stripe forks (each sheet
  // round re-traces with widths corrected from the sheet just built).
  WidthEqualizer equalizer(sm, cw_asked, cfg["equalize"]["radius_fraction"].get<double>() * spacing,
                           cfg["equalize"]["max_factor"].get<double>(), cfg["equalize"]["tolerance"].get<double>());
  const int sheet_rounds = cfg["equalize"]["sheet_rounds"].get<int>();
  double t_equalize = sw.seconds() - rep.t_fields - rep.t_stripes;
  geometry::TriangleLocator stripe_loc(sm.V, sm.F);
  // The sheet boundary (outer loop first, counter-clockwise): the same for every pass.
  Boundary boundary;
  {
    const auto loops = mesh::boundary_loops(F);
    std::vector<std::pair<double, std::vector<Vec2>>> L;
    for (const auto& loop : loops) {
      std::vector<Vec2> pts;
      for (int v : loop) pts.emplace_back(in.uv.row(v));
      double a = 0;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const Vec2& p = pts[i];
        const Vec2& q = pts[(i + 1) % pts.size()];
        a += p.x() * q.y() - p.y() * q.x();
      }
      L.emplace_back(std::abs(a), pts);
    }
    if (L.empty()) throw_input(src + ": the flattening has no boundary (a closed surface cannot be laid flat)");
    std::stable_sort(L.begin(), L.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
    for (auto& l : L) boundary.loops.push_back(std::move(l.second));
    // The outer loop counter-clockwise.
    double a = 0;
    const auto& o = boundary.loops[0];
    for (std::size_t i = 0; i < o.size(); ++i) a += o[i].x() * o[(i + 1) % o.size()].y() - o[i].y() * o[(i + 1) % o.size()].x();
    if (a < 0) std::reverse(boundary.loops[0].begin(), boundary.loops[0].end());
    for (const auto& loop : boundary.loops) {
      Curve c;
      c.points = loop;
      c.closed = true;
      boundary.curves.push_back(std::move(c));
    }
  }

  sheet::Layout layout;
  const TraceReport base = rep;
  double t_contours = 0, t_cleanup = 0, t_regions = 0, t_mesh = 0;
  for (int pass = 0;; ++pass) {
  rep = base;
  rep.equalize_passes = pass + 1;
  Stopwatch tp;
  phase("contours");
  const VecX& cw = equalizer.widths();
  auto sdf = [&](Index f, const Vec3& b) {
    const double c = b[0] * cw[sm.F(f, 0)] + b[1] * cw[sm.F(f, 1)] + b[2] * cw[sm.F(f, 2)];
    return wall_sdf(stripe_phase(sm, sf, f, b), c);
  };
  double max_edge = 0;
  for (Index f = 0; f < sm.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) max_edge = std::max(max_edge, (sm.V.row(sm.F(f, k)) - sm.V.row(sm.F(f, (k + 1) % 3))).norm());
  }
  const int N = std::max(1, static_cast<int>(std::ceil(max_edge / cfg["contours"]["resolution_mm"].get<double>())));
  rep.contour_subdivisions = N;
  std::vector<char> candidate(static_cast<std::size_t>(sm.F.rows()), 0);
  for (Index f = 0; f < sm.F.rows(); ++f) {
    const FaceStripe fs = face_stripe(sm, sf, f);
    double spread = 0;
    for (int a = 0; a < 3; ++a)
      for (int b = a + 1; b < 3; ++b) spread = std::max(spread, std::abs(fs.z[a] - fs.z[b]));
    const double lmin = std::min({fs.carrier[0], fs.carrier[1], fs.carrier[2]});
    const double lmax = std::max({fs.carrier[0], fs.carrier[1], fs.carrier[2]});
    const double cmin = std::min({cw[sm.F(f, 0)], cw[sm.F(f, 1)], cw[sm.F(f, 2)]});
    const double cmax = std::max({cw[sm.F(f, 0)], cw[sm.F(f, 1)], cw[sm.F(f, 2)]});
    double dmin = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      Vec3 b = Vec3::Zero();
      b[k] = 1;
      dmin = std::min(dmin, std::abs(sdf(f, b)));
    }
    const double bound = (lmax - lmin) + 0.5 * kPi * spread + 0.5 * (cmax - cmin) + 1e-9;
    candidate[static_cast<std::size_t>(f)] = spread > 1.0 || sf.field_index2[static_cast<std::size_t>(f)] != 0 || dmin <= bound;
  }
  ContourStats cst;
  const std::vector<ContourPolyline> raw = extract_contours(sm.V, sm.F, sf.edges, N, sdf, candidate, &cst);
  rep.contour_faces_refined = cst.faces_refined;
  rep.contour_samples = cst.samples_evaluated;
  rep.contours = static_cast<int>(raw.size());
  for (const auto& c : raw) rep.contours_closed += c.closed;
  t_contours += tp.seconds();
  tp = Stopwatch();

  // --- 4. clean-up ---------------------------------------------------------------------------------------
  phase("cleanup");
  const double min_len = cfg["cleanup"]["min_contour_length_mm"].get<double>();
  std::vector<Curve> curves;
  for (const auto& c : raw) {
    Curve k;
    k.points = c.points;
    k.closed = c.closed;
    if (k.points.size() < 2 || geometry::curve_length(k) < min_len || (k.closed && k.points.size() < 3)) {
      ++rep.contours_dropped;
      continue;
    }
    curves.push_back(std::move(k));
  }

  // Ends on the boundary: exact boundary points.
  for (Curve& c : curves) {
    if (c.closed) continue;
    for (int end = 0; end < 2; ++end) {
      Vec2& p = end == 0 ? c.points.front() : c.points.back();
      p = boundary.closest(p).point;
    }
  }

  // Glancing ends.
  const double glancing = cfg["cleanup"]["glancing_angle_deg"].get<double>() * kPi / 180.0;
  const double trim_dist = cfg["cleanup"]["trim_distance_fraction"].get<double>() * spacing;
  if (glancing > 0) {
    // Angle between an open curve's end (its direction over the first 0.1 spacing) and the boundary there.
    auto end_angle = [&](const Curve& c, int end) {
      const std::size_t n = c.points.size();
      auto pt = [&](std::size_t i) -> const Vec2& { return c.points[end == 0 ? i : n - 1 - i]; };
      const BoundaryPoint bp = boundary.closest(pt(0));
      const auto& loop = boundary.loops[static_cast<std::size_t>(bp.loop)];
      const Vec2 tb = (loop[(static_cast<std::size_t>(bp.segment) + 1) % loop.size()] - loop[static_cast<std::size_t>(bp.segment)]).normalized();
      Vec2 probe = pt(n - 1);
      double acc = 0;
      for (std::size_t i = 1; i < n; ++i) {
        acc += (pt(i) - pt(i - 1)).norm();
        if (acc >= 0.1 * spacing) {
          probe = pt(i);
          break;
        }
      }
      const Vec2 d = (probe - pt(0)).normalized();
      return std::acos(std::min(1.0, std::abs(d.dot(tb))));
    };
    // An open wall with a glancing end that never leaves the boundary's trim band cuts a sliver off the
    // sheet's edge (typically a chord across a bend of the boundary, a few mm inside it, glancing at both
    // ends). No trim can help there (there is no point to trim to), and the sliver's tip would force wall
    // triangles with its angle: the curve is dropped, and the sliver joins the region beside it. (A wall
    // running along a straight edge and meeting the boundary square at its ends is kept.)
    // Every point (and segment midpoint) within the band of the loop the curve starts on: a wall crossing a
    // neck narrower than twice the band, from one loop or stretch of the boundary to another, is no sliver.
    auto along_boundary = [&](const Curve& c) {
      const int loop = boundary.closest(c.points.front()).loop;
      auto near = [&](const Vec2& p) {
        const BoundaryPoint q = boundary.closest(p);
        return q.distance < trim_dist && q.loop == loop;
      };
      for (std::size_t i = 0; i < c.points.size(); ++i) {
        if (!near(c.points[i])) return false;
        if (i > 0 && !near(0.5 * (c.points[i - 1] + c.points[i]))) return false;
      }
      return true;
    };
    const std::size_t before_drop = curves.size();
    curves.erase(std::remove_if(curves.begin(), curves.end(),
                                [&](const Curve& c) {
                                  return !c.closed &&
                                         (end_angle(c, 0) < glancing || end_angle(c, 1) < glancing) && along_boundary(c);
                                }),
                 curves.end());
    rep.contours_along_boundary = static_cast<int>(before_drop - curves.size());
    for (std::size_t ci = 0; ci < curves.size(); ++ci) {
      Curve& c = curves[ci];
      if (c.closed) continue;
      for (int end = 0; end < 2; ++end) {
        if (end == 1) std::reverse(c.points.begin(), c.points.end());
        const double angle = end_angle(c, 0);
        if (angle < glancing) {
          // First point at least trim_dist from the boundary, within the first half of the curve.
          const double half = 0.5 * geometry::curve_length(c);
          double s = 0;
          std::size_t k = 0;
          for (std::size_t i = 1; i < c.points.size() && s < half; ++i) {
            s += (c.points[i] - c.points[i - 1]).norm();
            if (boundary.closest(c.points[i]).distance >= trim_dist) {
              k = i;
              break;
            }
          }
          // The straight end must not cross another curve.
          if (k > 0 && crosses_curves(boundary.closest(c.points[k]).point, c.points[k], curves, ci)) k = 0;
          if (k > 0) {
            const BoundaryPoint q = boundary.closest(c.points[k]);
            std::vector<Vec2> pts{q.point};
            pts.insert(pts.end(), c.points.begin() + static_cast<long>(k), c.points.end());
            c.points = std::move(pts);
            ++rep.ends_trimmed;
          }
        }
        if (end == 1) std::reverse(c.points.begin(), c.points.end());
      }
    }
  }

  // Snap ends to nearby boundary vertices, then insert the remaining ends into the boundary loops.
  const double snap = cfg["cleanup"]["boundary_snap_fraction"].get<double>() * spacing;
  struct Insert {
    double t;
    Vec2 p;
  };
  std::vector<std::vector<std::vector<Insert>>> inserts(boundary.loops.size());
  for (std::size_t l = 0; l < boundary.loops.size(); ++l) inserts[l].resize(boundary.loops[l].size());
  for (Curve& c : curves) {
    if (c.closed) continue;
    for (int end = 0; end < 2; ++end) {
      Vec2& p = end == 0 ? c.points.front() : c.points.back();
      const BoundaryPoint bp = boundary.closest(p);
      const auto& loop = boundary.loops[static_cast<std::size_t>(bp.loop)];
      const Vec2 a = loop[static_cast<std::size_t>(bp.segment)], b = loop[(static_cast<std::size_t>(bp.segment) + 1) % loop.size()];
      if ((p - a).norm() <= snap || (p - b).norm() <= snap) {
        p = (p - a).norm() <= (p - b).norm() ? a : b;
      } else {
        p = bp.point;
        inserts[static_cast<std::size_t>(bp.loop)][static_cast<std::size_t>(bp.segment)].push_back({bp.t, p});
      }
    }
  }
  std::vector<Curve> loops;
  for (std::size_t l = 0; l < boundary.loops.size(); ++l) {
    Curve c;
    c.closed = true;
    for (std::size_t i = 0; i < boundary.loops[l].size(); ++i) {
      c.points.push_back(boundary.loops[l][i]);
      auto& ins = inserts[l][i];
      std::sort(ins.begin(), ins.end(), [](const Insert& x, const Insert& y) { return x.t < y.t; });
      for (const Insert& q : ins) {
        if (q.p != c.points.back()) c.points.push_back(q.p);
      }
    }
    if (c.points.size() > 1 && c.points.back() == c.points.front()) c.points.pop_back();
    c.fixed.assign(c.points.size(), 1);
    loops.push_back(std::move(c));
  }

  // Simplify (with the boundary loops held fixed, so no curve crosses them) and declutter.
  for (const Curve& c : curves) rep.points_before += static_cast<Index>(c.points.size());
  std::vector<Curve> all = loops;
  all.insert(all.end(), curves.begin(), curves.end());
  geometry::SimplifyOptions sopt;
  sopt.max_edge = cfg["cleanup"]["edge_length_mm"].get<double>();
  sopt.tolerance = cfg["cleanup"]["tolerance_mm"].get<double>();
  geometry::SimplifyStats sst;
  all = geometry::simplify_curves(all, sopt, &sst);
  rep.crossing_repairs = sst.crossing_repairs;
  const double merge = cfg["cleanup"]["merge_distance_fraction"].get<double>() * spacing;
  if (merge > 0) rep.points_removed_near_curves = geometry::remove_points_near_other_curves(all, merge);
  // Blunt sharp corners (wedge-shaped wall tips would force triangles with the tip's angle): a vertex whose
  // segments meet at less than the bound is replaced by two points on its segments. Reverted for a curve if
  // it would make a crossing.
  const double corner = cfg["cleanup"]["min_corner_angle_deg"].get<double>() * kPi / 180.0;
  std::vector<std::pair<geometry::SegmentRef, geometry::SegmentRef>> bad;
  if (corner > 0) {
    std::vector<Curve> before = all;
    std::vector<char> changed(all.size(), 0);
    for (std::size_t ci = loops.size(); ci < all.size(); ++ci) {
      Curve& c = all[ci];
      const std::size_t n = c.points.size();
      if (n < 3) continue;
      std::vector<Vec2> out;
      std::vector<char> fx;
      for (std::size_t i = 0; i < n; ++i) {
        const bool interior = c.closed || (i > 0 && i + 1 < n);
        const bool fixed_pt = !c.fixed.empty() && c.fixed[i];
        if (interior && !fixed_pt) {
          const Vec2 a = c.points[(i + n - 1) % n], b = c.points[i], d = c.points[(i + 1) % n];
          const Vec2 u = a - b, v = d - b;
          const double ang = std::atan2(std::abs(u.x() * v.y() - u.y() * v.x()), u.dot(v));
          if (ang < corner && u.norm() > 0 && v.norm() > 0) {
            const double r = std::min({0.4 * u.norm(), 0.4 * v.norm(), 0.1 * spacing});
            out.push_back(b + r * u.normalized());
            out.push_back(b + r * v.normalized());
            fx.push_back(0);
            fx.push_back(0);
            changed[ci] = 1;
            continue;
          }
        }
        out.push_back(c.points[i]);
        fx.push_back(fixed_pt ? 1 : 0);
      }
      c.points = std::move(out);
      if (!c.fixed.empty()) c.fixed = std::move(fx);
    }
    // Revert every blunted curve taking part in a crossing (what is left crossed before, caught below).
    bad = geometry::find_crossings(all);
    if (!bad.empty()) {
      for (const auto& pr : bad) {
        for (const auto& sref : {pr.first, pr.second}) {
          const std::size_t ci = static_cast<std::size_t>(sref.curve);
          if (changed[ci]) {
            all[ci] = before[ci];
            changed[ci] = 0;
          }
        }
      }
      bad = geometry::find_crossings(all);
    }
    for (char ch : changed) rep.corners_blunted += ch;
  } else {
    bad = geometry::find_crossings(all);
  }
  if (!bad.empty()) {
    const auto& sref = bad.front().first;
    const Vec2 p = all[static_cast<std::size_t>(sref.curve)].points[static_cast<std::size_t>(sref.segment)];
    throw_internal(src + ": cleaned wall curves cross near (" + std::to_string(p.x()) + ", " + std::to_string(p.y()) + ")");
  }
  for (std::size_t i = loops.size(); i < all.size(); ++i) rep.points_after += static_cast<Index>(all[i].points.size());
  t_cleanup += tp.seconds();
  tp = Stopwatch();

  // --- 5. regions and sealed channels --------------------------------------------------------------------
  phase("regions");
  auto sdf_at = [&](const Vec2& p) {
    const geometry::Location L = stripe_loc.locate(p);
    return sdf(L.face, L.bary);
  };
  auto to_layout = [&](const std::vector<Curve>& cs) {
    sheet::Layout lay;
    lay.source = src;
    lay.spacing_mm = spacing;
    for (std::size_t i = 0; i < cs.size(); ++i) {
      sheet::Polyline pl;
      pl.points = cs[i].points;
      pl.closed = cs[i].closed;
      (i < loops.size() ? lay.boundary : lay.walls).push_back(std::move(pl));
    }
    return lay;
  };
  enum class RKind { Wall, Tube, Hole };
  struct Classified {
    sheet::LayoutSegmentation seg;
    std::vector<RKind> kind;
  };
  auto classify = [&](const sheet::Layout& lay) {
    Classified c;
    c.seg = sheet::segment_layout(lay);
    c.kind.resize(c.seg.regions.size());
    for (std::size_t r = 0; r < c.seg.regions.size(); ++r) {
      const auto& R = c.seg.regions[r];
      if (R.hole) {
        c.kind[r] = RKind::Hole;
        continue;
      }
      double vote = 0;
      for (std::size_t t = 0; t < R.centroids.size(); ++t) vote += R.areas[t] * (sdf_at(R.centroids[t]) < 0 ? 1.0 : -1.0);
      c.kind[r] = vote > 0 ? RKind::Wall : RKind::Tube;
    }
    return c;
  };
  const bool break_loops = cfg["loops"]["break"].get<bool>();
  const double gap = cfg["loops"]["gap_width_fraction"].get<double>() * spacing;
  const double min_channel_area = cfg["loops"]["min_channel_area_fraction"].get<double>() * spacing * spacing;
  const double min_channel_width = cfg["loops"]["min_channel_width_fraction"].get<double>() * spacing;
  auto too_small = [&](const sheet::LayoutRegion& R) {
    return R.area < min_channel_area || 2 * R.area < min_channel_width * R.perimeter;
  };
  std::vector<Vec2> extra_fused;
  Classified cl = classify(to_layout(all));
  const int max_rounds = 4 * static_cast<int>(cl.seg.regions.size()) + 4;
  for (int round = 0; break_loops && round < max_rounds; ++round) {
    const auto& regions = cl.seg.regions;
    const std::size_t nr = regions.size();
    // Fed channels: tube regions touching the boundary.
    std::vector<char> fed(nr, 0), sealed(nr, 0);
    for (std::size_t r = 0; r < nr; ++r) {
      if (cl.kind[r] != RKind::Tube) continue;
      fed[r] = regions[r].touches_boundary;
      sealed[r] = !fed[r] && !too_small(regions[r]);
    }
    // Interface points per (region pair).
    struct Cand {
      double d;
      Vec2 a, b;
      bool to_boundary;
    };
    bool any_sealed = false;
    // For each wall region: its interface points with sealed channels, fed channels and the boundary.
    std::vector<std::vector<Vec2>> pts_sealed(nr), pts_fed(nr), pts_bnd(nr);
    for (const auto& li : cl.seg.interfaces) {
      for (int side = 0; side < 2; ++side) {
        const int w = side == 0 ? li.a : li.b, o = side == 0 ? li.b : li.a;
        if (w < 0 || cl.kind[static_cast<std::size_t>(w)] != RKind::Wall) continue;
        std::vector<Vec2>* dst = nullptr;
        if (li.boundary) {
          dst = &pts_bnd[static_cast<std::size_t>(w)];
        } else if (o >= 0 && sealed[static_cast<std::size_t>(o)]) {
          dst = &pts_sealed[static_cast<std::size_t>(w)];
        } else if (o >= 0 && fed[static_cast<std::size_t>(o)]) {
          dst = &pts_fed[static_cast<std::size_t>(w)];
        }
        if (!dst) continue;
        dst->push_back(li.p);  // curve vertices only: a point inside a segment would make the crossing test flaky
        dst->push_back(li.q);
      }
    }
    for (std::size_t r = 0; r < nr; ++r) any_sealed = any_sealed || sealed[r];
    if (!any_sealed) break;
    // Candidates: for every interface point of a sealed channel, the nearest point across the same wall
    // on a fed channel or the boundary; tried shortest first until one runs inside the wall and crosses
    // no curve.
    std::vector<Cand> cands;
    for (std::size_t w = 0; w < nr; ++w) {
      if (pts_sealed[w].empty()) continue;
      for (const Vec2& a : pts_sealed[w]) {
        Cand c{std::numeric_limits<double>::infinity(), a, a, false};
        for (int target = 0; target < 2; ++target) {
          for (const Vec2& b : target == 0 ? pts_fed[w] : pts_bnd[w]) {
            const double d = (a - b).norm();
            if (d < c.d && d > 1e-9) c = {d, a, b, target == 1};
          }
        }
        if (std::isfinite(c.d)) cands.push_back(c);
      }
    }
    std::sort(cands.begin(), cands.end(), [](const Cand& x, const Cand& y) { return x.d < y.d; });
    // The curve (among all[from, to)) passing closest to p.
    auto locate_on = [&](const Vec2& p, std::size_t from, std::size_t to) {
      std::pair<std::size_t, geometry::PolylinePoint> found{from, {}};
      found.second.distance = std::numeric_limits<double>::infinity();
      for (std::size_t i = from; i < to; ++i) {
        const geometry::PolylinePoint q = geometry::closest_point(all[i], p);
        if (q.distance < found.second.distance) found = {i, q};
      }
      return found;
    };
    // Cuts the gap of candidate c: removes +-gap/2 around a from its curve and around b from its curve (or,
    // for the boundary, inserts the two gap ends into the loop), and joins the cut ends on either side of
    // ab by straight connectors. Returns false (and changes nothing) when the gap cannot be cut cleanly:
    // both ends on one curve, or a crossing.
    std::vector<Curve> next_all;
    auto make_gap = [&](const Cand& c) {
      const std::size_t nl = loops.size();
      const auto [ca, pa] = locate_on(c.a, nl, all.size());
      const auto [cb, pb] = c.to_boundary ? locate_on(c.b, 0, nl) : locate_on(c.b, nl, all.size());
      if (!c.to_boundary && ca == cb) return false;
      const double L_a = geometry::curve_length(all[ca]), L_b = geometry::curve_length(all[cb]);
      double half = 0.5 * gap;
      if (all[ca].closed) {
        half = std::min(half, 0.25 * L_a);
      } else {
        half = std::min({half, 0.45 * pa.arclength, 0.45 * (L_a - pa.arclength)});
      }
      if (!c.to_boundary) {
        if (all[cb].closed) {
          half = std::min(half, 0.25 * L_b);
        } else {
          half = std::min({half, 0.45 * pb.arclength, 0.45 * (L_b - pb.arclength)});
        }
      }
      if (!(half > 1e-6 * spacing)) return false;
      const std::vector<Curve> pieces_a = cut_interval(all[ca], pa.arclength - half, pa.arclength + half);
      if (pieces_a.size() != (all[ca].closed ? 1u : 2u)) return false;
      // The gap ends on a's side: the new ends of its pieces (exact).
      const Vec2 a_lo = pieces_a.front().points.back();  // closed: one piece from a_hi round to a_lo
      const Vec2 a_hi = pieces_a.back().points.front();
      std::vector<Curve> out;
      Vec2 b_lo, b_hi;
      if (c.to_boundary) {
        for (std::size_t i = 0; i < nl; ++i) out.push_back(all[i]);
        Curve& L = out[cb];
        Vec2 ends[2];
        const double sb[2] = {pb.arclength - half, pb.arclength + half};
        for (int e = 0; e < 2; ++e) {
          const Vec2 q = geometry::point_at_arclength(L, sb[e]);
          const geometry::PolylinePoint at = geometry::closest_point(L, q);
          const std::size_t i0 = static_cast<std::size_t>(at.segment), i1 = (i0 + 1) % L.points.size();
          if ((L.points[i0] - q).norm() <= 1e-9 * spacing) {
            ends[e] = L.points[i0];  // an existing vertex
          } else if ((L.points[i1] - q).norm() <= 1e-9 * spacing) {
            ends[e] = L.points[i1];
          } else {
            ends[e] = at.point;
            L.points.insert(L.points.begin() + static_cast<long>(i0) + 1, at.point);
            if (!L.fixed.empty()) L.fixed.insert(L.fixed.begin() + static_cast<long>(i0) + 1, 1);
          }
        }
        b_lo = ends[0];
        b_hi = ends[1];
        for (std::size_t i = nl; i < all.size(); ++i) {
          if (i != ca) out.push_back(all[i]);
        }
      } else {
        const std::vector<Curve> pieces_b = cut_interval(all[cb], pb.arclength - half, pb.arclength + half);
        if (pieces_b.size() != (all[cb].closed ? 1u : 2u)) return false;
        b_lo = pieces_b.front().points.back();
        b_hi = pieces_b.back().points.front();
        for (std::size_t i = 0; i < all.size(); ++i) {
          if (i != ca && i != cb) out.push_back(all[i]);
        }
        out.insert(out.end(), pieces_b.begin(), pieces_b.end());
      }
      out.insert(out.end(), pieces_a.begin(), pieces_a.end());
      const Vec2 d = c.b - c.a;
      auto side = [&](const Vec2& p) { return d.x() * (p - c.a).y() - d.y() * (p - c.a).x(); };
      const bool same = (side(a_lo) > 0) == (side(b_lo) > 0);
      Curve c1, c2;
      c1.points = {a_lo, same ? b_lo : b_hi};
      c2.points = {a_hi, same ? b_hi : b_lo};
      out.push_back(c1);
      out.push_back(c2);
      if (!geometry::find_crossings(out).empty()) return false;
      next_all = std::move(out);
      return true;
    };
    bool cut = false;
    for (const Cand& c : cands) {
      if (sdf_at(0.5 * (c.a + c.b)) >= 0 || crosses_curves(c.a, c.b, all)) continue;
      if (!make_gap(c)) continue;
      all = std::move(next_all);
      rep.gaps.push_back({0.5 * (c.a.x() + c.b.x()), 0.5 * (c.a.y() + c.b.y())});
      ++rep.loops_broken;
      cut = true;
      break;
    }
    if (!cut) {
      // No sealed channel has a clean way out through one wall: fuse them.
      for (std::size_t r = 0; r < nr; ++r) {
        if (sealed[r]) {
          extra_fused.push_back(regions[r].seed);
          ++rep.channels_fused;
        }
      }
      break;
    }
    cl = classify(to_layout(all));
    if (round + 1 == max_rounds) spdlog::warn("{}: loop breaking stopped after {} gaps; some channels may stay sealed", src, rep.loops_broken);
  }

  layout = to_layout(all);
  for (std::size_t r = 0; r < cl.seg.regions.size(); ++r) {
    const auto& R = cl.seg.regions[r];
    if (cl.kind[r] == RKind::Wall) {
      layout.fused_seeds.push_back(R.seed);
      ++rep.wall_regions;
    } else if (cl.kind[r] == RKind::Tube) {
      if (too_small(R)) {
        layout.fused_seeds.push_back(R.seed);
        ++rep.channels_fused;
      } else {
        ++rep.channels;
      }
    }
  }
  for (const Vec2& p : extra_fused) {
    if (std::find(layout.fused_seeds.begin(), layout.fused_seeds.end(), p) == layout.fused_seeds.end()) layout.fused_seeds.push_back(p);
  }
  rep.walls = static_cast<int>(layout.walls.size());
  t_regions += tp.seconds();
  tp = Stopwatch();

  // --- 6. mesh and lift ------------------------------------------------------------------------------------
  phase("mesh");
  sheet::MeshingOptions mo;
  mo.max_area_mm2 = cfg["meshing"]["max_area_mm2"].get<double>() > 0 ? cfg["meshing"]["max_area_mm2"].get<double>() : spacing * spacing / 50.0;
  mo.min_angle_deg = cfg["meshing"]["min_angle_deg"].get<double>();
  mo.wall_interior_vertices = cfg["meshing"]["wall_interior_vertices"].get<bool>();
  mo.wall_min_angle = cfg["meshing"]["wall_min_angle"].get<bool>();
  mo.spurious_edge_min_rel_length = cfg["meshing"]["spurious_edge_min_rel_length"].get<double>();
  res.sheet = sheet::mesh_layout(layout, mo);
  t_mesh += tp.seconds();
  if (pass >= sheet_rounds) break;
  Stopwatch te;
  phase("equalize");
  equalizer.sheet_round(res.sheet);
  t_equalize += te.seconds();
  }
  rep.t_equalize = t_equalize;
  rep.t_contours = t_contours;
  rep.t_cleanup = t_cleanup;
  rep.t_regions = t_regions;
  rep.t_mesh = t_mesh;
  const double t_before_mesh = rep.t_fields + rep.t_stripes + rep.t_equalize + rep.t_contours + rep.t_cleanup + rep.t_regions;

  phase("lift");
  {
    geometry::TriangleLocator flat_loc(in.uv, F);
    res.lifted.resize(res.sheet.num_vertices(), 3);
    for (Index v = 0; v < res.sheet.num_vertices(); ++v) {
      const geometry::Location L = flat_loc.locate(res.sheet.V.row(v));
      Vec3 p = Vec3::Zero();
      for (int k = 0; k < 3; ++k) p += L.bary[k] * in.target_V.row(F(L.face, k)).transpose();
      res.lifted.row(v) = p.transpose();
    }
  }
  rep.t_lift = sw.seconds() - t_before_mesh - rep.t_mesh;

  // --- 7. checks -------------------------------------------------------------------------------------------
  phase("checks");
  {
    const sheet::SheetMesh& S = res.sheet;
    rep.sheet_vertices = S.num_vertices();
    rep.sheet_faces = S.num_faces();
    double min_t = 180, min_w = 180, area = 0, wall_area = 0;
    for (Index f = 0; f < S.num_faces(); ++f) {
      const Vec2 p[3] = {S.V.row(S.F(f, 0)), S.V.row(S.F(f, 1)), S.V.row(S.F(f, 2))};
      double amin = 180;
      for (int k = 0; k < 3; ++k) {
        const Vec2 u = p[(k + 1) % 3] - p[k], v = p[(k + 2) % 3] - p[k];
        amin = std::min(amin, std::atan2(std::abs(u.x() * v.y() - u.y() * v.x()), u.dot(v)) * 180 / kPi);
      }
      const double A = tri_area(p[0], p[1], p[2]);
      area += A;
      if (S.is_wall_face(f)) {
        ++rep.wall_faces;
        wall_area += A;
        if (amin < min_w) {
          min_w = amin;
          const Vec2 c = (p[0] + p[1] + p[2]) / 3.0;
          rep.min_angle_wall_at = {c.x(), c.y()};
        }
      } else {
        min_t = std::min(min_t, amin);
      }
    }
    rep.min_angle_tube_deg = min_t;
    rep.min_angle_wall_deg = min_w;
    rep.wall_area_fraction = area > 0 ? wall_area / area : 0;
    // Channels: components of tube faces through shared edges; fed when one of them has a boundary edge.
    const mesh::MeshEdges E = mesh::mesh_edges(S.F);
    std::vector<char> on_boundary(static_cast<std::size_t>(S.num_faces()), 0);  // face has a boundary edge
    for (Index e = 0; e < E.size(); ++e) {
      if (E.is_boundary(e)) on_boundary[static_cast<std::size_t>(E.faces[e][0])] = 1;
    }
    std::vector<int> comp(static_cast<std::size_t>(S.num_faces()), -1);
    std::vector<std::vector<int>> face_nb(static_cast<std::size_t>(S.num_faces()));
    for (Index e = 0; e < E.size(); ++e) {
      const auto& fs = E.faces[e];
      if (fs.size() == 2 && !S.is_wall_face(fs[0]) && !S.is_wall_face(fs[1])) {
        face_nb[static_cast<std::size_t>(fs[0])].push_back(fs[1]);
        face_nb[static_cast<std::size_t>(fs[1])].push_back(fs[0]);
      }
    }
    for (Index f0 = 0; f0 < S.num_faces(); ++f0) {
      if (S.is_wall_face(f0) || comp[static_cast<std::size_t>(f0)] >= 0) continue;
      const int id = rep.sheet_channels++;
      bool fed_c = false;
      std::vector<Index> stack{f0};
      comp[static_cast<std::size_t>(f0)] = id;
      while (!stack.empty()) {
        const Index f = stack.back();
        stack.pop_back();
        fed_c = fed_c || on_boundary[static_cast<std::size_t>(f)];
        for (int g : face_nb[static_cast<std::size_t>(f)]) {
          if (comp[static_cast<std::size_t>(g)] < 0) {
            comp[static_cast<std::size_t>(g)] = id;
            stack.push_back(g);
          }
        }
      }
      rep.sheet_channels_fed += fed_c;
    }
    // Wall fraction against what sigma_0 asks for, computed exactly from the triangles (no sampling, so no
    // aliasing with straight walls): per square cell of cell_spacings x spacing, by clipping the sheet
    // triangles (area, wall area) and the stripe-mesh triangles (integral of the asked fraction c / 2 pi,
    // linear on each, so area x value at the clipped centroid) against the cells; and in Gaussian windows
    // (standard deviation window_spacings x spacing, centred on a grid of one spacing) by the centroid
    // rule on the same triangles (edges of a few mm against a window of 30 mm: error ~(h / s)^2 / 2).
    const double cell = cfg["check"]["cell_spacings"].get<double>() * spacing;
    const double cover = cfg["check"]["min_cell_coverage"].get<double>();
    Eigen::AlignedBox2d box;
    for (Index v = 0; v < S.num_vertices(); ++v) box.extend(Vec2(S.V.row(v)));
    const long nx = static_cast<long>(box.sizes().x() / cell) + 1, ny = static_cast<long>(box.sizes().y() / cell) + 1;
    const std::size_t ncell = static_cast<std::size_t>(nx * ny);
    std::vector<double> a_all(ncell, 0), a_wall(ncell, 0), a_ask(ncell, 0);
    auto tally = [](double dev, int& n, int& within, double& max_dev, double& sum) {
      ++n;
      within += dev <= 0.1;
      max_dev = std::max(max_dev, dev);
      sum += dev;
    };
    // Clip triangle (a, b, c) against every cell its box touches; add area (and area x linear value).
    auto clip_add = [&](const Vec2 (&t)[3], const double (&val)[3], std::vector<double>& area_out, std::vector<double>* int_out) {
      Eigen::AlignedBox2d tb;
      for (const Vec2& p : t) tb.extend(p);
      const long i0 = std::clamp(static_cast<long>(std::floor((tb.min().x() - box.min().x()) / cell)), 0L, nx - 1);
      const long i1 = std::clamp(static_cast<long>(std::floor((tb.max().x() - box.min().x()) / cell)), 0L, nx - 1);
      const long j0 = std::clamp(static_cast<long>(std::floor((tb.min().y() - box.min().y()) / cell)), 0L, ny - 1);
      const long j1 = std::clamp(static_cast<long>(std::floor((tb.max().y() - box.min().y()) / cell)), 0L, ny - 1);
      // Barycentric value of the linear field at a point of the triangle.
      const double det = (t[1] - t[0]).x() * (t[2] - t[0]).y() - (t[1] - t[0]).y() * (t[2] - t[0]).x();
      auto value_at = [&](const Vec2& p) {
        if (det == 0) return (val[0] + val[1] + val[2]) / 3;
        const double l1 = ((p - t[0]).x() * (t[2] - t[0]).y() - (p - t[0]).y() * (t[2] - t[0]).x()) / det;
        const double l2 = ((t[1] - t[0]).x() * (p - t[0]).y() - (t[1] - t[0]).y() * (p - t[0]).x()) / det;
        return (1 - l1 - l2) * val[0] + l1 * val[1] + l2 * val[2];
      };
      for (long j = j0; j <= j1; ++j)
        for (long i = i0; i <= i1; ++i) {
          const double x0 = box.min().x() + static_cast<double>(i) * cell, y0 = box.min().y() + static_cast<double>(j) * cell;
          // Cells at the grid's edge extend to infinity outwards, so nothing is lost.
          const double lo[2] = {i == 0 ? -1e300 : x0, j == 0 ? -1e300 : y0};
          const double hi[2] = {i == nx - 1 ? 1e300 : x0 + cell, j == ny - 1 ? 1e300 : y0 + cell};
          std::vector<Vec2> poly(t, t + 3), next;
          for (int axis = 0; axis < 2 && !poly.empty(); ++axis)
            for (int side = 0; side < 2 && !poly.empty(); ++side) {
              const double bound = side == 0 ? lo[axis] : hi[axis];
              auto inside = [&](const Vec2& p) { return side == 0 ? p[axis] >= bound : p[axis] <= bound; };
              next.clear();
              for (std::size_t k = 0; k < poly.size(); ++k) {
                const Vec2& P = poly[k];
                const Vec2& Q = poly[(k + 1) % poly.size()];
                const bool ip = inside(P), iq = inside(Q);
                if (ip) next.push_back(P);
                if (ip != iq) next.push_back(P + (Q - P) * ((bound - P[axis]) / (Q[axis] - P[axis])));
              }
              poly.swap(next);
            }
          if (poly.size() < 3) continue;
          double A = 0;
          Vec2 C = Vec2::Zero();
          for (std::size_t k = 1; k + 1 < poly.size(); ++k) {
            const double ak = std::abs(tri_area(poly[0], poly[k], poly[k + 1]));
            A += ak;
            C += ak * (poly[0] + poly[k] + poly[k + 1]) / 3.0;
          }
          if (!(A > 0)) continue;
          const std::size_t c = static_cast<std::size_t>(j * nx + i);
          area_out[c] += A;
          if (int_out) (*int_out)[c] += A * value_at(C / A);
        }
    };
    const double zero3[3] = {0, 0, 0};
    for (Index f = 0; f < S.num_faces(); ++f) {
      const Vec2 t[3] = {S.V.row(S.F(f, 0)), S.V.row(S.F(f, 1)), S.V.row(S.F(f, 2))};
      clip_add(t, zero3, a_all, nullptr);
      if (S.is_wall_face(f)) clip_add(t, zero3, a_wall, nullptr);
    }
    std::vector<double> st_area(ncell, 0);
    double ask_total = 0, st_total = 0;
    for (Index f = 0; f < sm.F.rows(); ++f) {
      const Vec2 t[3] = {sm.V.row(sm.F(f, 0)), sm.V.row(sm.F(f, 1)), sm.V.row(sm.F(f, 2))};
      const double val[3] = {cw_asked[sm.F(f, 0)] / (2 * kPi), cw_asked[sm.F(f, 1)] / (2 * kPi), cw_asked[sm.F(f, 2)] / (2 * kPi)};
      clip_add(t, val, st_area, &a_ask);
      const double A = std::abs(tri_area(t[0], t[1], t[2]));
      st_total += A;
      ask_total += A * (val[0] + val[1] + val[2]) / 3;
    }
    rep.wall_fraction_asked = st_total > 0 ? ask_total / st_total : 0;
    double sum_dev = 0;
    for (std::size_t c = 0; c < ncell; ++c) {
      if (a_all[c] < cover * cell * cell || !(st_area[c] > 0) || !(a_ask[c] > 0)) continue;
      const double got = a_wall[c] / a_all[c], want = a_ask[c] / st_area[c];
      const double dev = std::abs(got - want) / want;
      spdlog::trace("wall-fraction cell {}: sheet {:.4f}, asked {:.4f}", c, got, want);
      if (dev > 0.1) {
        spdlog::debug("wall-fraction cell at ({:.1f}, {:.1f}): walls {:.4f} of the area, sigma_0 asks {:.4f} ({:+.1f} %)",
                      box.min().x() + (static_cast<double>(c % static_cast<std::size_t>(nx)) + 0.5) * cell,
                      box.min().y() + (static_cast<double>(c / static_cast<std::size_t>(nx)) + 0.5) * cell, got, want,
                      100 * (got - want) / want);
      }
      tally(dev, rep.fraction_cells, rep.fraction_cells_within_10pct, rep.fraction_max_rel_dev, sum_dev);
    }
    rep.fraction_mean_rel_dev = rep.fraction_cells > 0 ? sum_dev / rep.fraction_cells : 0;

    // Gaussian windows. A hard cell holding a non-integer number of periods of parallel walls measures the
    // alignment as much as the walls (2.86 periods in a 60 mm cell: between -25 % and +6 % of the true
    // fraction, by where the walls fall); the Gaussian's response at the stripe period,
    // exp(-2 pi^2 s^2 / spacing^2), is ~1e-19 for s = 1.5 spacings, so the window measures the walls.
    const double ws = cfg["check"]["window_spacings"].get<double>() * spacing;
    const long gx = static_cast<long>(box.sizes().x() / spacing) + 1, gy = static_cast<long>(box.sizes().y() / spacing) + 1;
    std::vector<Vec2> sc, wc, tc;      // centroids: sheet faces, wall faces, stripe faces
    std::vector<double> sa, wa, ta, tv;  // their areas; stripe faces' asked fraction
    for (Index f = 0; f < S.num_faces(); ++f) {
      const Vec2 t[3] = {S.V.row(S.F(f, 0)), S.V.row(S.F(f, 1)), S.V.row(S.F(f, 2))};
      const double A = std::abs(tri_area(t[0], t[1], t[2]));
      sc.push_back((t[0] + t[1] + t[2]) / 3.0);
      sa.push_back(A);
      if (S.is_wall_face(f)) {
        wc.push_back(sc.back());
        wa.push_back(A);
      }
    }
    for (Index f = 0; f < sm.F.rows(); ++f) {
      const Vec2 t[3] = {sm.V.row(sm.F(f, 0)), sm.V.row(sm.F(f, 1)), sm.V.row(sm.F(f, 2))};
      tc.push_back((t[0] + t[1] + t[2]) / 3.0);
      ta.push_back(std::abs(tri_area(t[0], t[1], t[2])));
      tv.push_back((cw_asked[sm.F(f, 0)] + cw_asked[sm.F(f, 1)] + cw_asked[sm.F(f, 2)]) / (6 * kPi));
    }
    std::vector<std::array<double, 4>> win(static_cast<std::size_t>(gx * gy));  // w sheet, w wall, w stripe, w asked
#pragma omp parallel for schedule(dynamic, 1)
    for (long c = 0; c < gx * gy; ++c) {
      const Vec2 ctr = box.min() + spacing * Vec2(static_cast<double>(c % gx), static_cast<double>(c / gx));
      const double r2 = 9 * ws * ws, k2 = 1 / (2 * ws * ws);
      std::array<double, 4> a{0, 0, 0, 0};
      for (std::size_t k = 0; k < sc.size(); ++k) {
        const double d2 = (sc[k] - ctr).squaredNorm();
        if (d2 < r2) a[0] += std::exp(-d2 * k2) * sa[k];
      }
      for (std::size_t k = 0; k < wc.size(); ++k) {
        const double d2 = (wc[k] - ctr).squaredNorm();
        if (d2 < r2) a[1] += std::exp(-d2 * k2) * wa[k];
      }
      for (std::size_t k = 0; k < tc.size(); ++k) {
        const double d2 = (tc[k] - ctr).squaredNorm();
        if (d2 >= r2) continue;
        const double w = std::exp(-d2 * k2) * ta[k];
        a[2] += w;
        a[3] += w * tv[k];
      }
      win[static_cast<std::size_t>(c)] = a;
    }
    const double full = 2 * kPi * ws * ws * (1 - std::exp(-4.5));  // the window's weight inside 3 s
    double sum_wdev = 0;
    for (std::size_t c = 0; c < win.size(); ++c) {
      const auto& a = win[c];
      if (a[0] < cover * full || !(a[2] > 0) || !(a[3] > 0)) continue;
      const double got = a[1] / a[0], want = a[3] / a[2];
      const double dev = std::abs(got - want) / want;
      if (dev > 0.1) {
        spdlog::debug("wall-fraction window at ({:.1f}, {:.1f}): walls {:.4f}, sigma_0 asks {:.4f} ({:+.1f} %)",
                      box.min().x() + spacing * static_cast<double>(c % static_cast<std::size_t>(gx)),
                      box.min().y() + spacing * static_cast<double>(c / static_cast<std::size_t>(gx)), got, want,
                      100 * (got - want) / want);
      }
      tally(dev, rep.fraction_windows, rep.fraction_windows_within_10pct, rep.fraction_window_max_rel_dev, sum_wdev);
    }
    rep.fraction_window_mean_rel_dev = rep.fraction_windows > 0 ? sum_wdev / rep.fraction_windows : 0;
  }
  rep.t_checks = sw.seconds() - t_before_mesh - rep.t_mesh - rep.t_lift;
  res.layout = std::move(layout);
  return res;
}

}  // namespace inflatable::trace
