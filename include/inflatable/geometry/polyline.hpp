// Planar polylines (fusing lines in the sheet, mm) and the tools that turn dense zero-set contours into clean
// fabrication curves: simplification with a distance tolerance and a maximal edge length that never creates
// crossings, uniform resampling, crossing detection, removal of points crowding other curves, and
// closest-point / arclength queries.
//
// Conventions. Segment k of a curve joins points[k] and points[k + 1]; a closed curve has one more segment,
// points[n - 1] -> points[0]. Two segments "conflict" when they intersect (properly, by touching or by
// overlapping) or, with a tolerance, come within it of each other. Segments that share an endpoint exactly
// (bitwise equal coordinates, e.g. two contours ending on the same boundary point) may touch there: such a
// pair conflicts only if an endpoint of one that is not shared lies on (within the tolerance of) the other,
// i.e. the two overlap beyond the shared point. Adjacent segments of one curve are never compared.
// Orientation tests are exact (floating-point filter with an exact expansion fallback).
#pragma once
#include <utility>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::geometry {

struct Curve {               // a polyline
  std::vector<Vec2> points;  // closed: first point not repeated
  bool closed = false;
  std::vector<char> fixed;  // empty or one flag per point: points that must survive simplification
};                          // (endpoints of open curves always survive)

double curve_length(const Curve& c);

struct SimplifyOptions {
  double max_edge = 4.0;    // no output segment longer than this (mm)
  double tolerance = 0.05;  // max distance of every input point to the output polyline (mm)
  double min_edge = 0.0;    // merge consecutive output points closer than this unless fixed (0 = off); a merge
                            // may move the output up to min_edge further from the input than `tolerance`
};
struct SimplifyStats {
  Index points_in = 0, points_out = 0;
  int crossing_repairs = 0;      // segments split to remove a conflict
  int unresolved_conflicts = 0;  // conflicting pairs left because both segments were input segments already
};                               // (the input itself crosses or comes within 1e-9 without sharing a point)

// Simplifies every curve: Douglas-Peucker splits on the farthest input point while it is farther than
// `tolerance`, then splits of segments longer than `max_edge` at input points (or evenly, on one input
// segment). Endpoints and fixed points are kept; a closed curve is anchored at points[0] and the point
// farthest from it and keeps at least 3 points (if it has 3). Afterwards any output segment that conflicts
// (tolerance 1e-9) with another one is split at its farthest dropped input point, repeatedly, until no
// conflict is left; only points where the input curves already coincide may be shared. Output points are
// exact copies of input points except the even splits of long input segments. Throws Error(Internal) on
// max_edge <= 0, tolerance < 0 or a `fixed` vector of the wrong size.
std::vector<Curve> simplify_curves(const std::vector<Curve>& curves, const SimplifyOptions& opt,
                                   SimplifyStats* stats = nullptr);

// Resamples to (nearly) uniform arclength: each piece between consecutive fixed points (the whole curve if
// none) gets max(1, round(piece length / target_edge)) equal-arclength segments; a curve without fixed
// points gets max(closed ? 3 : 1, round(length / target_edge)). Endpoints and fixed points are kept (a
// closed curve with fixed points starts at its first fixed point). Throws Error(Internal) on
// target_edge <= 0 or an empty curve.
Curve resample_uniform(const Curve& c, double target_edge);

// Pairs of conflicting segments (see the conventions above) with touch_tolerance as tolerance: crossings,
// overlaps and touches between different curves and between non-adjacent segments of one curve. Each pair
// is reported once, the smaller (curve, segment) first, sorted.
struct SegmentRef {
  Index curve;
  Index segment;
};
std::vector<std::pair<SegmentRef, SegmentRef>> find_crossings(const std::vector<Curve>& curves,
                                                              double touch_tolerance = 0.0);

// Removes points closer than `distance` to a segment of another curve, or of the same curve when that
// segment is more than 2 * distance away along the curve, as long as the new segment conflicts with no other
// segment (tolerance 1e-9), endpoints of open curves and fixed points stay and closed curves keep at least 3
// points. Repeats until nothing more can be removed; returns the number of removed points.
Index remove_points_near_other_curves(std::vector<Curve>& curves, double distance);

double point_segment_distance(const Vec2& p, const Vec2& a, const Vec2& b);

struct PolylinePoint {
  Vec2 point = Vec2::Zero();
  Index segment = -1;    // -1 for a one-point curve
  double t = 0;          // parameter on the segment, 0..1
  double arclength = 0;  // from points[0]
  double distance = 0;   // |point - query|
};
// Closest point of the curve to p (first one on ties). Throws Error(Internal) on an empty curve.
PolylinePoint closest_point(const Curve& c, const Vec2& p);

// Point at arclength s from points[0]: clamped to the ends of an open curve, wrapped for a closed one.
// Throws Error(Internal) on an empty curve.
Vec2 point_at_arclength(const Curve& c, double s);

}  // namespace inflatable::geometry
