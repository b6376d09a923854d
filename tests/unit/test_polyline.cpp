#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <vector>

#include "inflatable/core/error.hpp"
#include "inflatable/geometry/polyline.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::Index;
using inflatable::Vec2;
using inflatable::geometry::closest_point;
using inflatable::geometry::Curve;
using inflatable::geometry::curve_length;
using inflatable::geometry::find_crossings;
using inflatable::geometry::point_at_arclength;
using inflatable::geometry::point_segment_distance;
using inflatable::geometry::remove_points_near_other_curves;
using inflatable::geometry::resample_uniform;
using inflatable::geometry::simplify_curves;
using inflatable::geometry::SimplifyOptions;
using inflatable::geometry::SimplifyStats;

namespace {

Curve circle(double r, int n, double phase = 0, Vec2 center = Vec2::Zero()) {
  Curve c;
  c.closed = true;
  for (int i = 0; i < n; ++i) {
    const double t = phase + 2 * M_PI * i / n;
    c.points.push_back(center + r * Vec2(std::cos(t), std::sin(t)));
  }
  return c;
}

Curve open_curve(std::vector<Vec2> pts) {
  Curve c;
  c.points = std::move(pts);
  return c;
}

// Deterministic pseudo-noise in [-1, 1].
double noise(int i) { return std::sin(12.9898 * i + 78.233 * std::sin(0.731 * i)); }

double max_edge_length(const Curve& c) {
  double m = 0;
  const std::size_t n = c.points.size();
  const std::size_t ns = c.closed ? n : n - 1;
  for (std::size_t s = 0; s < ns; ++s) m = std::max(m, (c.points[(s + 1) % n] - c.points[s]).norm());
  return m;
}

double max_deviation(const Curve& input, const Curve& output) {
  double m = 0;
  for (const Vec2& p : input.points) m = std::max(m, closest_point(output, p).distance);
  return m;
}

std::vector<double> edge_lengths(const Curve& c) {
  std::vector<double> e;
  const std::size_t n = c.points.size();
  const std::size_t ns = c.closed ? n : n - 1;
  for (std::size_t s = 0; s < ns; ++s) e.push_back((c.points[(s + 1) % n] - c.points[s]).norm());
  return e;
}

// Exact integer reference: coordinates in [0, 32) are integer multiples of 2^-53, so scaled by 2^53 they are
// integers below 2^58 and their orientation determinants fit in 128 bits.
__extension__ typedef __int128 i128;
struct I2 {
  std::int64_t x, y;
};
I2 to_int(const Vec2& p) {
  return {static_cast<std::int64_t>(std::ldexp(p.x(), 53)), static_cast<std::int64_t>(std::ldexp(p.y(), 53))};
}
i128 int_orient(const I2& a, const I2& b, const I2& c) {
  return static_cast<i128>(b.x - a.x) * (c.y - a.y) - static_cast<i128>(b.y - a.y) * (c.x - a.x);
}
int sgn(i128 v) { return (v > 0) - (v < 0); }
bool int_in_box(const I2& p, const I2& a, const I2& b) {
  return std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y &&
         p.y <= std::max(a.y, b.y);
}
bool int_intersect(const I2& a, const I2& b, const I2& c, const I2& d) {
  const int o1 = sgn(int_orient(a, b, c)), o2 = sgn(int_orient(a, b, d)), o3 = sgn(int_orient(c, d, a)),
            o4 = sgn(int_orient(c, d, b));
  if (o1 * o2 < 0 && o3 * o4 < 0) return true;
  return (o1 == 0 && int_in_box(c, a, b)) || (o2 == 0 && int_in_box(d, a, b)) || (o3 == 0 && int_in_box(a, c, d)) ||
         (o4 == 0 && int_in_box(b, c, d));
}
int naive_orient(const Vec2& a, const Vec2& b, const Vec2& c) {
  const double v = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
  return (v > 0) - (v < 0);
}

}  // namespace

TEST_CASE("simplify_curves: dense circle within tolerance and max_edge", "[polyline]") {
  const Curve in = circle(10, 2000);
  SimplifyOptions o;  // tolerance 0.05, max_edge 4
  SimplifyStats st;
  const std::vector<Curve> out = simplify_curves({in}, o, &st);
  REQUIRE(out.size() == 1);
  const Curve& c = out[0];
  CHECK(c.closed);
  CHECK(c.points.size() >= 3);
  CHECK(c.points.size() < 100);  // 2000 -> a few dozen (a chord with sagitta 0.05 is ~2 mm long)
  CHECK(c.points[0] == in.points[0]);
  CHECK(max_deviation(in, c) <= 0.05);
  CHECK(max_edge_length(c) <= 4 + 1e-12);
  CHECK(st.points_in == 2000);
  CHECK(st.points_out == static_cast<Index>(c.points.size()));
  CHECK(st.crossing_repairs == 0);
  CHECK(find_crossings(out).empty());

  SECTION("a coarse tolerance is limited by max_edge") {
    o.tolerance = 1.0;
    const Curve c2 = simplify_curves({in}, o)[0];
    CHECK(max_edge_length(c2) <= 4 + 1e-12);
    CHECK(max_deviation(in, c2) <= 1.0);
    CHECK(c2.points.size() < c.points.size());
  }
  SECTION("a closed curve keeps 3 points even when it is a sliver") {
    Curve sliver;
    sliver.closed = true;
    for (int i = 0; i < 50; ++i) sliver.points.emplace_back(0.1 * i, 0.001 * std::sin(0.3 * i));
    const Curve s = simplify_curves({sliver}, o)[0];
    CHECK(s.points.size() >= 3);
    CHECK(max_edge_length(s) <= 4 + 1e-12);
  }
  SECTION("long input segments are split evenly") {
    const Curve line = open_curve({Vec2(0, 0), Vec2(10, 0), Vec2(10, 1)});
    const Curve s = simplify_curves({line}, o)[0];
    CHECK(s.points.size() == 5);  // 10 mm -> 3 pieces, then the 1 mm segment
    CHECK(max_edge_length(s) <= 4 + 1e-12);
    CHECK(s.points.back() == Vec2(10, 1));
  }
  SECTION("bad options and fixed flags are rejected") {
    o.max_edge = 0;
    try {
      simplify_curves({in}, o);
      FAIL("no error for max_edge = 0");
    } catch (const Error& e) {
      CHECK(e.kind() == ErrorKind::Internal);
    }
    Curve bad = in;
    bad.fixed.assign(3, 1);
    CHECK_THROWS_AS(simplify_curves({bad}, SimplifyOptions{}), Error);
  }
}

TEST_CASE("simplify_curves: near-coincident circles are repaired instead of crossing", "[polyline]") {
  const SimplifyOptions o;
  // A chord of r = 10 with sagitta <= tolerance dips at most 0.05 inside its circle, so two circles 0.06 apart
  // cannot cross; at 0.04 apart they do when the outer circle's vertices sit halfway between the inner ones
  // (the start of the outer circle is rotated by half the ~0.196 rad vertex spacing).
  const Curve inner = circle(10, 2000), outer = circle(10.04, 2000, M_PI / 32);
  const std::vector<Curve> independent{simplify_curves({inner}, o)[0], simplify_curves({outer}, o)[0]};
  REQUIRE(!find_crossings(independent).empty());

  SimplifyStats st;
  const std::vector<Curve> out = simplify_curves({inner, outer}, o, &st);
  CHECK(find_crossings(out).empty());
  CHECK(find_crossings(out, 1e-9).empty());
  CHECK(st.crossing_repairs > 0);
  CHECK(st.unresolved_conflicts == 0);
  CHECK(max_deviation(inner, out[0]) <= 0.05);
  CHECK(max_deviation(outer, out[1]) <= 0.05);
  CHECK(max_edge_length(out[0]) <= 4 + 1e-12);
  CHECK(max_edge_length(out[1]) <= 4 + 1e-12);

  SECTION("the 0.06 gap of the brief needs no repair") {
    const std::vector<Curve> far = simplify_curves({inner, circle(10.06, 2000, M_PI / 32)}, o, &st);
    CHECK(find_crossings(far).empty());
    CHECK(st.crossing_repairs == 0);
  }
  SECTION("a bundle of circles 0.02 apart stays clean") {
    std::vector<Curve> bundle;
    for (int k = 0; k < 8; ++k) bundle.push_back(circle(10 + 0.02 * k, 1500 + 7 * k, 0.37 * k));
    const std::vector<Curve> b = simplify_curves(bundle, o, &st);
    CHECK(find_crossings(b, 1e-9).empty());
    CHECK(st.crossing_repairs > 0);
    for (std::size_t k = 0; k < b.size(); ++k) CHECK(max_deviation(bundle[k], b[k]) <= 0.05);
  }
  SECTION("curves sharing an input endpoint may keep it") {
    // Two open contours ending on the same boundary point, at a small angle.
    std::vector<Vec2> p, q;
    for (int i = 0; i <= 300; ++i) {
      const double x = 0.03 * i;
      p.emplace_back(x, 0.002 * x * x);
      q.emplace_back(x, -0.002 * x * x);
    }
    const std::vector<Curve> s = simplify_curves({open_curve(p), open_curve(q)}, o, &st);
    CHECK(s[0].points.front() == s[1].points.front());
    CHECK(find_crossings(s, 1e-9).empty());
    CHECK(st.unresolved_conflicts == 0);

    // A fan of 21 nearly tangent contours leaving one boundary point, and one ending there.
    std::vector<Curve> fan;
    for (int k = -10; k <= 10; ++k) {
      std::vector<Vec2> f;
      const double dx = 0.03 + 0.0007 * (k + 10);  // different lengths: the vertices do not line up
      for (int i = 0; i <= 400; ++i) f.emplace_back(dx * i, 0.0005 * k * dx * i * dx * i);
      fan.push_back(open_curve(f));
    }
    std::vector<Vec2> back;
    for (int i = 400; i >= 0; --i) back.emplace_back(-0.03 * i, 0.001 * std::sin(0.03 * i));
    fan.push_back(open_curve(back));
    REQUIRE(find_crossings(fan, 1e-9).empty());
    const std::vector<Curve> sf = simplify_curves(fan, o, &st);
    CHECK(find_crossings(sf, 1e-9).empty());
    CHECK(st.crossing_repairs > 0);
    CHECK(st.unresolved_conflicts == 0);
    for (const Curve& c : sf) CHECK((c.points.front() == Vec2(0, 0) || c.points.back() == Vec2(0, 0)));
  }
}

TEST_CASE("simplify_curves: open noisy curve keeps endpoints and fixed points", "[polyline]") {
  Curve in;
  for (int i = 0; i <= 1000; ++i) in.points.emplace_back(0.1 * i, i == 0 || i == 1000 ? 0.0 : 0.02 * noise(i));
  in.points.back() = Vec2(100, 0);
  in.fixed.assign(in.points.size(), 0);
  for (int i : {137, 500, 501, 777}) in.fixed[static_cast<std::size_t>(i)] = 1;
  SimplifyOptions o;
  o.tolerance = 0.05;
  const Curve out = simplify_curves({in}, o)[0];
  CHECK_FALSE(out.closed);
  CHECK(out.points.front() == Vec2(0, 0));
  CHECK(out.points.back() == Vec2(100, 0));
  REQUIRE(out.fixed.size() == out.points.size());
  for (int i : {137, 500, 501, 777}) {
    const Vec2 p = in.points[static_cast<std::size_t>(i)];
    const auto it = std::find(out.points.begin(), out.points.end(), p);
    REQUIRE(it != out.points.end());
    CHECK(out.fixed[static_cast<std::size_t>(it - out.points.begin())] == 1);
  }
  CHECK(std::count(out.fixed.begin(), out.fixed.end(), 1) == 4);
  CHECK(max_deviation(in, out) <= 0.05);
  CHECK(max_edge_length(out) <= 4 + 1e-12);
  CHECK(out.points.size() < 60);

  SECTION("min_edge merges the short edge next to a fixed point, not the fixed point") {
    o.min_edge = 0.5;
    const Curve m = simplify_curves({in}, o)[0];
    CHECK(m.points.front() == Vec2(0, 0));
    CHECK(m.points.back() == Vec2(100, 0));
    CHECK(std::count(m.fixed.begin(), m.fixed.end(), 1) == 4);
    CHECK(max_edge_length(m) <= 4 + 1e-12);
    const std::vector<double> e = edge_lengths(m);
    int short_edges = 0;
    for (std::size_t s = 0; s < e.size(); ++s)
      if (e[s] < 0.5 && !(m.fixed[s] && m.fixed[s + 1])) ++short_edges;
    CHECK(short_edges == 0);
    CHECK(max_deviation(in, m) <= 0.05 + 0.5);
  }
}

TEST_CASE("resample_uniform: equal arclength pieces", "[polyline]") {
  SECTION("straight line, irregular input") {
    Curve line;
    double x = 0;
    for (int i = 0; x < 10; ++i) {
      line.points.emplace_back(x, 0.5 * x);
      x += 0.05 + 0.4 * std::fabs(noise(i));
    }
    line.points.emplace_back(10, 5);
    const double L = curve_length(line);
    const Curve r = resample_uniform(line, 0.7);
    const Index n = std::max<Index>(1, std::llround(L / 0.7));
    REQUIRE(static_cast<Index>(r.points.size()) == n + 1);
    CHECK(r.points.front() == line.points.front());
    CHECK(r.points.back() == line.points.back());
    for (double e : edge_lengths(r))
      CHECK(std::fabs(e - L / static_cast<double>(n)) <= 1e-9 * L / static_cast<double>(n));
    CHECK(resample_uniform(line, 100).points.size() == 2);  // max(1, round(L / 100)) = 1
  }
  SECTION("circle") {
    const Curve c = circle(10, 500, 0.1);
    const double L = curve_length(c);
    const Curve r = resample_uniform(c, 1.0);
    CHECK(r.closed);
    CHECK(static_cast<Index>(r.points.size()) == std::llround(L));
    CHECK(r.points[0] == c.points[0]);
    const std::vector<double> e = edge_lengths(r);
    const double mean = L / static_cast<double>(e.size());
    for (double x : e) CHECK(std::fabs(x - mean) <= 0.02 * mean);
    CHECK(resample_uniform(circle(0.1, 40), 1.0).points.size() == 3);  // closed: at least 3
  }
  SECTION("fixed points split the curve into pieces") {
    Curve line = open_curve({Vec2(0, 0), Vec2(3, 0), Vec2(10, 0)});
    line.fixed = {0, 1, 0};
    const Curve r = resample_uniform(line, 1.0);
    REQUIRE(r.points.size() == 11);  // 3 + 7 segments
    CHECK(r.points[3] == Vec2(3, 0));
    CHECK(r.fixed[3] == 1);
    CHECK(std::count(r.fixed.begin(), r.fixed.end(), 1) == 1);
    for (double e : edge_lengths(r)) CHECK(e == Approx(1.0).epsilon(1e-12));

    Curve ring = circle(10, 400);
    ring.fixed.assign(400, 0);
    ring.fixed[100] = 1;
    ring.fixed[120] = 1;
    const Curve rr = resample_uniform(ring, 1.0);
    REQUIRE(rr.fixed.size() == rr.points.size());
    CHECK(rr.points[0] == ring.points[100]);  // starts at the first fixed point
    CHECK(std::count(rr.fixed.begin(), rr.fixed.end(), 1) == 2);
    CHECK(std::find(rr.points.begin(), rr.points.end(), ring.points[120]) != rr.points.end());
  }
  SECTION("bad input") {
    CHECK_THROWS_AS(resample_uniform(circle(1, 10), 0), Error);
    CHECK_THROWS_AS(resample_uniform(Curve{}, 1), Error);
  }
}

TEST_CASE("find_crossings: crossings, overlaps, self-crossings and allowed contacts", "[polyline]") {
  const Curve h = open_curve({Vec2(0, 0), Vec2(10, 0)});
  SECTION("proper crossing") {
    const auto x = find_crossings({h, open_curve({Vec2(5, -1), Vec2(5, 1)})});
    REQUIRE(x.size() == 1);
    CHECK(x[0].first.curve == 0);
    CHECK(x[0].second.curve == 1);
  }
  SECTION("collinear overlap and touching") {
    CHECK(find_crossings({h, open_curve({Vec2(8, 0), Vec2(12, 0)})}).size() == 1);
    CHECK(find_crossings({h, open_curve({Vec2(5, 0), Vec2(5, 3)})}).size() == 1);   // T-touch
    CHECK(find_crossings({h, open_curve({Vec2(10, 0), Vec2(5, 0)})}).size() == 1);  // shared end, overlapping
  }
  SECTION("self-crossing, not adjacent segments") {
    const Curve z = open_curve({Vec2(0, 0), Vec2(4, 0), Vec2(4, 2), Vec2(2, 2), Vec2(2, -1)});
    const auto x = find_crossings({z});
    REQUIRE(x.size() == 1);
    CHECK(x[0].first.segment == 0);
    CHECK(x[0].second.segment == 3);
    const Curve l = open_curve({Vec2(0, 0), Vec2(4, 0), Vec2(4, 2)});
    CHECK(find_crossings({l}).empty());
    CHECK(find_crossings({circle(1, 50)}).empty());
    CHECK(find_crossings({circle(1, 50)}, 1e-9).empty());
  }
  SECTION("curves sharing an endpoint are not reported") {
    const Vec2 p(0.1, 0.3);  // not exactly representable: collinearity must not be guessed
    const auto x = find_crossings(
        {open_curve({Vec2(1.7, 2.9), p}), open_curve({p, Vec2(0.3, 0.9)}), open_curve({p, Vec2(-3.3, 0.1)})});
    CHECK(x.empty());
    CHECK(find_crossings({open_curve({Vec2(1.7, 2.9), p}), open_curve({p, Vec2(0.3, 0.9)})}, 1e-3).empty());
  }
  SECTION("nearly collinear configurations are decided exactly") {
    // Kettner et al.'s grid of points p = (0.5 + i u, 0.5 + j u), u = 2^-53, next to the line through
    // q = (12, 12) and r = (24, 24). Segment p-r and the segment from q straight down intersect iff q is on or
    // above the line pr; naive double orientation gets this wrong for part of the grid.
    const double u = std::ldexp(1.0, -53);
    const Vec2 q(12, 12), r(24, 24), s(12, -5);
    int naive_wrong = 0, hits = 0;
    for (int i = 0; i < 64; ++i)
      for (int j = 0; j < 64; ++j) {
        const Vec2 p(0.5 + i * u, 0.5 + j * u);
        const bool exact = int_intersect(to_int(p), to_int(r), to_int(q), to_int(s));
        const bool got = !find_crossings({open_curve({p, r}), open_curve({q, s})}).empty();
        CHECK(got == exact);
        hits += exact;
        naive_wrong += naive_orient(p, q, r) != sgn(int_orient(to_int(p), to_int(q), to_int(r)));
      }
    CHECK(hits > 0);
    CHECK(hits < 64 * 64);
    WARN("naive double orientation wrong for " << naive_wrong << " of 4096 grid points (exact predicate: 0)");
  }
  SECTION("touch tolerance") {
    const std::vector<Curve> near{h, open_curve({Vec2(5, 0.01), Vec2(5, 1)})};
    CHECK(find_crossings(near).empty());
    CHECK(find_crossings(near, 0.02).size() == 1);
  }
}

TEST_CASE("remove_points_near_other_curves", "[polyline]") {
  SECTION("a point close to another curve goes, without crossings") {
    std::vector<Curve> cs{open_curve({Vec2(0, 0), Vec2(4, 0), Vec2(5, 0.9), Vec2(6, 0), Vec2(10, 0)}),
                          open_curve({Vec2(0, 1), Vec2(10, 1)})};
    CHECK(remove_points_near_other_curves(cs, 0.2) == 1);
    REQUIRE(cs[0].points.size() == 4);
    CHECK(std::find(cs[0].points.begin(), cs[0].points.end(), Vec2(5, 0.9)) == cs[0].points.end());
    CHECK(cs[0].points.front() == Vec2(0, 0));
    CHECK(cs[0].points.back() == Vec2(10, 0));
    CHECK(cs[1].points.size() == 2);
    CHECK(find_crossings(cs).empty());
  }
  SECTION("a removal that would cross is refused") {
    // Curve 0 arches over the tip of curve 1; dropping the arch point would cut through curve 1.
    std::vector<Curve> cs{open_curve({Vec2(4, 0), Vec2(5, 0.5), Vec2(6, 0)}), open_curve({Vec2(5, -1), Vec2(5, 0.4)})};
    CHECK(remove_points_near_other_curves(cs, 0.2) == 0);
    CHECK(cs[0].points.size() == 3);
    CHECK(find_crossings(cs).empty());
  }
  SECTION("fixed points and small closed curves stay") {
    Curve a = open_curve({Vec2(0, 0), Vec2(5, 0.95), Vec2(10, 0)});
    a.fixed = {0, 1, 0};
    Curve tri;
    tri.closed = true;
    tri.points = {Vec2(4, 1.05), Vec2(6, 1.05), Vec2(5, 3)};
    std::vector<Curve> cs{a, tri};
    CHECK(remove_points_near_other_curves(cs, 0.2) == 0);
    CHECK(cs[0].points.size() == 3);
    CHECK(cs[1].points.size() == 3);
  }
  SECTION("dense parallel contours and a hairpin") {
    std::vector<Curve> cs(2);
    for (int i = 0; i <= 100; ++i) {
      cs[0].points.emplace_back(0.1 * i, 0.02 * noise(i));
      cs[1].points.emplace_back(0.1 * i + 0.05, 0.15 + 0.02 * noise(i + 500));
    }
    Curve hairpin;  // out along y = 3, back along y = 3.1
    for (int i = 0; i <= 50; ++i) hairpin.points.emplace_back(0.2 * i, 3.0);
    for (int i = 50; i >= 0; --i) hairpin.points.emplace_back(0.2 * i, 3.1 + 0.01 * noise(i));
    cs.push_back(hairpin);
    const std::vector<Curve> before = cs;
    REQUIRE(find_crossings(cs).empty());
    const Index removed = remove_points_near_other_curves(cs, 0.2);
    CHECK(removed > 50);
    CHECK(find_crossings(cs).empty());
    CHECK(find_crossings(cs, 1e-9).empty());
    for (std::size_t k = 0; k < cs.size(); ++k) {
      CHECK(cs[k].points.front() == before[k].points.front());
      CHECK(cs[k].points.back() == before[k].points.back());
    }
    CHECK(cs[2].points.size() < before[2].points.size());
  }
}

TEST_CASE("closest_point and point_at_arclength", "[polyline]") {
  Curve sq;
  sq.closed = true;
  sq.points = {Vec2(0, 0), Vec2(2, 0), Vec2(2, 2), Vec2(0, 2)};
  CHECK(curve_length(sq) == 8);
  auto q = closest_point(sq, Vec2(1, -0.5));
  CHECK(q.segment == 0);
  CHECK(q.t == Approx(0.5));
  CHECK(q.arclength == Approx(1));
  CHECK(q.distance == Approx(0.5));
  CHECK((q.point - Vec2(1, 0)).norm() < 1e-15);
  q = closest_point(sq, Vec2(-0.25, 1.5));  // the closing segment
  CHECK(q.segment == 3);
  CHECK(q.arclength == Approx(6.5));
  CHECK(q.distance == Approx(0.25));
  q = closest_point(sq, Vec2(3, 3));
  CHECK(q.point == Vec2(2, 2));
  CHECK(q.arclength == Approx(4));

  CHECK((point_at_arclength(sq, 3) - Vec2(2, 1)).norm() < 1e-15);
  CHECK((point_at_arclength(sq, 7.5) - Vec2(0, 0.5)).norm() < 1e-15);
  CHECK((point_at_arclength(sq, 11) - Vec2(2, 1)).norm() < 1e-15);  // wraps
  CHECK((point_at_arclength(sq, -1) - Vec2(0, 1)).norm() < 1e-15);  // wraps backwards
  const Curve open = open_curve({Vec2(0, 0), Vec2(3, 4), Vec2(3, 5)});
  CHECK(curve_length(open) == 6);
  CHECK((point_at_arclength(open, 2.5) - Vec2(1.5, 2)).norm() < 1e-15);
  CHECK(point_at_arclength(open, 100) == Vec2(3, 5));  // clamped
  CHECK(point_at_arclength(open, -1) == Vec2(0, 0));
  CHECK(closest_point(open, Vec2(10, 4.5)).arclength == Approx(5.5));
  CHECK(point_segment_distance(Vec2(0, 1), Vec2(-1, 0), Vec2(1, 0)) == 1);
  CHECK(point_segment_distance(Vec2(4, 4), Vec2(-1, 0), Vec2(1, 0)) == 5);
  CHECK(point_segment_distance(Vec2(4, 4), Vec2(1, 0), Vec2(1, 0)) == 5);
  CHECK_THROWS_AS(closest_point(Curve{}, Vec2(0, 0)), Error);
  CHECK_THROWS_AS(point_at_arclength(Curve{}, 0), Error);
  const Curve one = open_curve({Vec2(1, 1)});
  CHECK(closest_point(one, Vec2(1, 2)).segment == -1);
  CHECK(closest_point(one, Vec2(1, 2)).distance == 1);
}

TEST_CASE("simplify_curves: timing of 40 x 1000 points and a 50k-point bundle", "[polyline]") {
  std::vector<Curve> curves;
  for (int k = 0; k < 40; ++k) {
    Curve c = circle(5 + 0.3 * k, 1000, 0.1 * k);
    for (std::size_t i = 0; i < c.points.size(); ++i) c.points[i] *= 1 + 0.004 * noise(static_cast<int>(i) + 1000 * k);
    curves.push_back(c);
  }
  SimplifyStats st;
  auto t0 = std::chrono::steady_clock::now();
  const std::vector<Curve> out = simplify_curves(curves, SimplifyOptions{}, &st);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  CHECK(find_crossings(out, 1e-9).empty());
  WARN("simplify 40 x 1000 points: " << ms << " ms, " << st.points_in << " -> " << st.points_out << " points, "
                                     << st.crossing_repairs << " repairs");
#if defined(__OPTIMIZE__) && !defined(__SANITIZE_ADDRESS__)  // timings of unoptimized/instrumented builds mean nothing
  CHECK(ms < 50);
#endif

  std::vector<Curve> bundle;  // 50 near-coincident circles, 0.02 mm apart: many repairs
  for (int k = 0; k < 50; ++k) bundle.push_back(circle(20 + 0.02 * k, 1000, 0.61 * k));
  t0 = std::chrono::steady_clock::now();
  const std::vector<Curve> b = simplify_curves(bundle, SimplifyOptions{}, &st);
  const double ms2 = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  t0 = std::chrono::steady_clock::now();
  const bool clean = find_crossings(b, 1e-9).empty();
  const double ms3 = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  CHECK(clean);
  CHECK(st.unresolved_conflicts == 0);
  WARN("simplify 50 x 1000 points 0.02 mm apart: " << ms2 << " ms, " << st.points_in << " -> " << st.points_out
                                                   << " points, " << st.crossing_repairs << " repairs; find_crossings "
                                                   << ms3 << " ms");
#if defined(__OPTIMIZE__) && !defined(__SANITIZE_ADDRESS__)
  CHECK(ms2 < 500);
#endif
}
