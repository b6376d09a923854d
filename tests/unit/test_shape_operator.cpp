#include <catch2/catch.hpp>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "../support/sample_paths.hpp"
#include "../support/surface_meshes.hpp"
#include "../support/thread_count.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/geometry/shape_operator.hpp"
#include "inflatable/mesh/obj_io.hpp"

using inflatable::Error;
using inflatable::ErrorKind;
using inflatable::Index;
using inflatable::Mat2;
using inflatable::Mat3;
using inflatable::Mat32;
using inflatable::MatX3;
using inflatable::MatX3i;
using inflatable::Vec2;
using inflatable::Vec3;
namespace geo = inflatable::geometry;
namespace t = inflatable::testing;

namespace {

Vec3 row(const MatX3& M, Index i) { return M.row(i).transpose(); }

// Checks the structural invariants every result must satisfy.
void check_structure(const MatX3& V, const geo::VertexCurvature& c) {
  REQUIRE(c.k1.size() == V.rows());
  REQUIRE(c.fit_points.size() == static_cast<std::size_t>(V.rows()));
  CHECK(c.k1.allFinite());
  CHECK(c.k2.allFinite());
  CHECK(c.d1.allFinite());
  CHECK(c.d2.allFinite());
  CHECK(c.normal.allFinite());
  for (Index v = 0; v < V.rows(); ++v) {
    CHECK(c.k1[v] >= c.k2[v]);
    CHECK(row(c.d1, v).norm() == Approx(1.0).epsilon(1e-12));
    CHECK(row(c.d2, v).norm() == Approx(1.0).epsilon(1e-12));
    CHECK(row(c.normal, v).norm() == Approx(1.0).epsilon(1e-12));
    CHECK(std::abs(row(c.d1, v).dot(row(c.d2, v))) < 1e-12);
  }
}

std::vector<Index> cylinder_interior_vertices(const MatX3& V, double zmin, double zmax) {
  std::vector<Index> out;
  for (Index v = 0; v < V.rows(); ++v) {
    if (V(v, 2) >= zmin && V(v, 2) <= zmax) out.push_back(v);
  }
  return out;
}

}  // namespace

TEST_CASE("height_field_curvature uses the full fundamental forms (tilted sphere and cylinder)",
          "[geometry][curvature]") {
  SECTION("sphere through the origin, centre (x0, y0, z0) above it: umbilic with k = 1/R") {
    const double x0 = 0.9, y0 = -1.3, z0 = 1.1;
    const double R = std::sqrt(x0 * x0 + y0 * y0 + z0 * z0);
    // z = z0 - sqrt(R^2 - (x - x0)^2 - (y - y0)^2): Taylor coefficients at the origin.
    const double d = -x0 / z0, e = -y0 / z0;
    const double zxx = 1.0 / z0 + x0 * x0 / (z0 * z0 * z0), zyy = 1.0 / z0 + y0 * y0 / (z0 * z0 * z0);
    const double zxy = x0 * y0 / (z0 * z0 * z0);
    const geo::HeightFieldCurvature h = geo::height_field_curvature(zxx / 2, zxy, zyy / 2, d, e);
    CHECK(h.k1 == Approx(1.0 / R).epsilon(1e-12));
    CHECK(h.k2 == Approx(1.0 / R).epsilon(1e-12));
    // The normal points to the centre.
    CHECK((h.normal - Vec3(x0, y0, z0) / R).norm() < 1e-12);
    // A Hessian-only estimate would be badly off here (the tilt is large).
    CHECK(std::abs(zxx - 1.0 / R) > 0.3 / R);
  }
  SECTION("cylinder of radius R whose axis is horizontal along (-sin phi, cos phi, 0)") {
    const double R = 2.5, phi = 0.6, u0 = 1.1;
    const double z0 = std::sqrt(R * R - u0 * u0);
    // z = g(x cos phi + y sin phi), g(u) = z0 - sqrt(R^2 - (u - u0)^2), g(0) = 0.
    const double g1 = -u0 / z0, g2 = 1.0 / z0 + u0 * u0 / (z0 * z0 * z0);
    const double cp = std::cos(phi), sp = std::sin(phi);
    const geo::HeightFieldCurvature h =
        geo::height_field_curvature(g2 * cp * cp / 2, g2 * cp * sp, g2 * sp * sp / 2, g1 * cp, g1 * sp);
    CHECK(h.k1 == Approx(1.0 / R).epsilon(1e-12));
    CHECK(std::abs(h.k2) < 1e-12);
    CHECK(std::abs(h.d1.dot(Vec3(cp, sp, g1).normalized())) == Approx(1.0).epsilon(1e-12));
    CHECK(std::abs(h.d2.dot(Vec3(-sp, cp, 0.0))) == Approx(1.0).epsilon(1e-12));
    CHECK((h.normal.cross(h.d1) - h.d2).norm() < 1e-12);
  }
  SECTION("flat and sign") {
    const geo::HeightFieldCurvature flat = geo::height_field_curvature(0, 0, 0, 0.3, -0.2);
    CHECK(flat.k1 == 0.0);
    CHECK(flat.k2 == 0.0);
    // A bowl opening towards +z (bends toward the normal) is positive.
    const geo::HeightFieldCurvature bowl = geo::height_field_curvature(0.5, 0, 0.25, 0, 0);
    CHECK(bowl.k1 == Approx(1.0));
    CHECK(bowl.k2 == Approx(0.5));
    CHECK(std::abs(bowl.d1.x()) == Approx(1.0));
  }
}

TEST_CASE("principal_curvatures on a sphere: k1 = k2 = -1/R with outward normals", "[geometry][curvature]") {
  const double R = 3.0;
  const t::TriMesh m = t::icosphere(4, R);
  const geo::VertexCurvature c = geo::principal_curvatures(m.V, m.F);
  check_structure(m.V, c);
  double worst = 0.0;
  for (Index v = 0; v < m.V.rows(); ++v) {
    CHECK(c.fit_points[static_cast<std::size_t>(v)] >= 8);
    CHECK(row(c.normal, v).dot(row(m.V, v).normalized()) > 0.9999);
    CHECK(std::abs(row(c.d1, v).dot(row(c.normal, v))) < 1e-2);
    worst = std::max({worst, std::abs(c.k1[v] * R + 1.0), std::abs(c.k2[v] * R + 1.0)});
  }
  INFO("worst relative error " << worst);
  // The unweighted fit over the ball of radius r = 5 mean edges (~0.37 R here) overestimates |k| by
  // about 0.19 (r / R)^2; it converges quadratically in r.
  CHECK(worst < 0.035);
  CHECK(worst > 0.01);

  geo::CurvatureOptions half;
  half.radius_factor = 2.5;
  const geo::VertexCurvature ch = geo::principal_curvatures(m.V, m.F, half);
  double worst_half = 0.0;
  for (Index v = 0; v < m.V.rows(); ++v) {
    worst_half = std::max({worst_half, std::abs(ch.k1[v] * R + 1.0), std::abs(ch.k2[v] * R + 1.0)});
  }
  INFO("radius factor 2.5: worst relative error " << worst_half);
  CHECK(worst_half < 0.35 * worst);

  // A radius below one edge length: the ball holds no neighbour, whole rings are added up to min_points.
  geo::CurvatureOptions tiny;
  tiny.radius_factor = 0.2;
  const geo::VertexCurvature ct = geo::principal_curvatures(m.V, m.F, tiny);
  check_structure(m.V, ct);
  for (Index v = 0; v < m.V.rows(); ++v) {
    CHECK(ct.fit_points[static_cast<std::size_t>(v)] >= 8);
    CHECK(ct.fit_points[static_cast<std::size_t>(v)] <= 20);  // one-ring (5 or 6) + two-ring
    CHECK(std::abs(ct.k1[v] * R + 1.0) < 0.01);
    CHECK(std::abs(ct.k2[v] * R + 1.0) < 0.01);
  }

  // Inward orientation: the surface bends toward the normal, +1/R.
  const geo::VertexCurvature ci = geo::principal_curvatures(m.V, t::flipped(m).F);
  for (Index v = 0; v < m.V.rows(); ++v) {
    CHECK(ci.k1[v] == Approx(-c.k2[v]).epsilon(1e-9));
    CHECK(ci.k2[v] == Approx(-c.k1[v]).epsilon(1e-9));
  }
}

TEST_CASE("principal_curvatures on a jittered sphere stays within a few percent", "[geometry][curvature]") {
  // Tangential jitter tilts the area-weighted normals against the true ones; the shape operator of the
  // fitted quadric (with its first-order terms) still gives 1/R.
  const double R = 2.0;
  t::TriMesh m = t::icosphere(4, R);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (Index v = 0; v < m.V.rows(); ++v) {
    const Vec3 p = row(m.V, v) + 0.02 * R * Vec3(u(rng), u(rng), u(rng));
    m.V.row(v) = (R * p.normalized()).transpose();
  }
  const geo::VertexCurvature c = geo::principal_curvatures(m.V, m.F);
  check_structure(m.V, c);
  double worst = 0.0, tilt = 0.0;
  for (Index v = 0; v < m.V.rows(); ++v) {
    worst = std::max({worst, std::abs(c.k1[v] * R + 1.0), std::abs(c.k2[v] * R + 1.0)});
    tilt = std::max(tilt, std::acos(std::min(1.0, row(c.normal, v).dot(row(m.V, v).normalized()))));
  }
  INFO("worst relative error " << worst << ", largest normal tilt " << tilt << " rad");
  CHECK(tilt > 0.01);
  CHECK(worst < 0.05);
}

TEST_CASE("principal_curvatures on a cylinder: 1/R around, 0 along the axis", "[geometry][curvature]") {
  const double R = 2.0;
  const int n_theta = 96;
  const double h = 2.0 * 3.14159265358979323846 * R / n_theta;
  const int n_z = 48;
  const double L = n_z * h;
  const t::TriMesh out = t::cylinder(R, n_theta, n_z, L);
  const t::TriMesh in = t::flipped(out);
  const geo::VertexCurvature ci = geo::principal_curvatures(in.V, in.F);
  const geo::VertexCurvature co = geo::principal_curvatures(out.V, out.F);
  check_structure(in.V, ci);
  check_structure(out.V, co);
  const double margin = 6.0 * h;  // beyond the fit radius (5 mean edge lengths)
  const std::vector<Index> inner = cylinder_interior_vertices(in.V, margin, L - margin);
  REQUIRE(inner.size() > 1000);
  double worst_k = 0.0, worst_0 = 0.0, worst_dir = 0.0;
  for (Index v : inner) {
    const Vec3 around = Vec3(-in.V(v, 1), in.V(v, 0), 0.0).normalized();
    // Inward normals: k1 = +1/R around the circumference, k2 = 0 along the axis.
    worst_k = std::max(worst_k, std::abs(ci.k1[v] * R - 1.0));
    worst_0 = std::max(worst_0, std::abs(ci.k2[v] * R));
    worst_dir = std::max({worst_dir, 1.0 - std::abs(row(ci.d1, v).dot(around)), 1.0 - std::abs(ci.d2(v, 2))});
    // Outward normals: k1 = 0 along the axis, k2 = -1/R around.
    CHECK(co.k1[v] == Approx(-ci.k2[v]).margin(1e-9));
    CHECK(co.k2[v] == Approx(-ci.k1[v]).margin(1e-9));
    CHECK(std::abs(co.d2.row(v).dot(around.transpose())) > 0.999);
  }
  INFO("k1 error " << worst_k << ", k2 error " << worst_0 << ", direction error " << worst_dir);
  CHECK(worst_k < 0.03);
  CHECK(worst_0 < 0.03);
  CHECK(worst_dir < 1e-3);
}

TEST_CASE("principal_curvatures on planes is zero", "[geometry][curvature]") {
  const t::TriMesh flat = t::rigidly_moved(t::planar_grid(12, 9, 0.7, 0.3), t::some_rotation(), Vec3(3, -1, 2));
  const geo::VertexCurvature c = geo::principal_curvatures(flat.V, flat.F);
  check_structure(flat.V, c);
  const Vec3 n = t::some_rotation() * Vec3::UnitZ();
  for (Index v = 0; v < flat.V.rows(); ++v) {
    CHECK(std::abs(c.k1[v]) < 1e-10);
    CHECK(std::abs(c.k2[v]) < 1e-10);
    CHECK(row(c.normal, v).dot(n) == Approx(1.0).epsilon(1e-12));
    CHECK(c.fit_points[static_cast<std::size_t>(v)] >= 8);
  }
  const std::vector<Mat2> S = geo::per_face_shape_operator(flat.V, flat.F, c);
  for (const Mat2& s : S) CHECK(s.cwiseAbs().maxCoeff() < 1e-10);
}

TEST_CASE("principal_curvatures and S_T are invariant under rigid motions", "[geometry][curvature]") {
  const t::TriMesh m = t::height_field(16, 0.25, 0.3, [](double x, double y) {
    return 0.3 * x * x - 0.1 * x * y + 0.05 * y * y + 0.02 * x * x * x;
  });
  const Mat3 Q = t::some_rotation();
  const t::TriMesh moved = t::rigidly_moved(m, Q, Vec3(10.0, -4.0, 7.5));
  const geo::VertexCurvature a = geo::principal_curvatures(m.V, m.F);
  const geo::VertexCurvature b = geo::principal_curvatures(moved.V, moved.F);
  check_structure(m.V, a);
  const double scale = std::max(a.k1.cwiseAbs().maxCoeff(), a.k2.cwiseAbs().maxCoeff());
  REQUIRE(scale > 0.1);
  for (Index v = 0; v < m.V.rows(); ++v) {
    CHECK(b.fit_points[static_cast<std::size_t>(v)] == a.fit_points[static_cast<std::size_t>(v)]);
    CHECK(std::abs(a.k1[v] - b.k1[v]) < 1e-9 * scale);
    CHECK(std::abs(a.k2[v] - b.k2[v]) < 1e-9 * scale);
    CHECK((Q * row(a.normal, v) - row(b.normal, v)).norm() < 1e-9);
    if (a.k1[v] - a.k2[v] > 1e-3 * scale) {
      CHECK(std::abs((Q * row(a.d1, v)).dot(row(b.d1, v))) > 1.0 - 1e-9);
      CHECK(std::abs((Q * row(a.d2, v)).dot(row(b.d2, v))) > 1.0 - 1e-9);
    }
  }
  const std::vector<Mat2> Sa = geo::per_face_shape_operator(m.V, m.F, a);
  const std::vector<Mat2> Sb = geo::per_face_shape_operator(moved.V, moved.F, b);
  for (std::size_t f = 0; f < Sa.size(); ++f) CHECK((Sa[f] - Sb[f]).cwiseAbs().maxCoeff() < 1e-9 * scale);
}

TEST_CASE("principal_curvatures does not depend on the thread count", "[geometry][curvature]") {
  const t::TriMesh m = t::height_field(20, 0.2, 0.3, [](double x, double y) { return 0.2 * x * x - 0.3 * x * y; });
  const geo::VertexCurvature a = geo::principal_curvatures(m.V, m.F);
  const geo::VertexCurvature b = [&] {
    inflatable::testing::ThreadCount one(1);
    return geo::principal_curvatures(m.V, m.F);
  }();
  CHECK(a.k1 == b.k1);
  CHECK(a.k2 == b.k2);
  CHECK(a.d1 == b.d1);
  CHECK(a.d2 == b.d2);
  CHECK(a.fit_points == b.fit_points);
}

TEST_CASE("triangle_frame: orthonormal, first axis along x1 - x0, second = n x first", "[geometry][curvature]") {
  MatX3 V(3, 3);
  V << 1.0, 2.0, 0.5, 3.0, 2.5, 1.0, 1.5, 4.0, -1.0;
  MatX3i F(1, 3);
  F << 0, 1, 2;
  const Mat32 B = geo::triangle_frame(V, F, 0);
  CHECK((B.transpose() * B - Eigen::Matrix2d::Identity()).cwiseAbs().maxCoeff() < 1e-14);
  const Vec3 e1 = row(V, 1) - row(V, 0), e2 = row(V, 2) - row(V, 0);
  const Vec3 n = e1.cross(e2).normalized();
  CHECK((B.col(0) - e1.normalized()).norm() < 1e-14);
  CHECK((B.col(1) - n.cross(B.col(0))).norm() < 1e-14);
  CHECK((B.col(0).cross(B.col(1)) - n).norm() < 1e-14);
  const Vec2 p1 = B.transpose() * e1, p2 = B.transpose() * e2;
  CHECK(p1.y() == Approx(0.0).margin(1e-14));
  CHECK(p1.x() == Approx(e1.norm()));
  CHECK(p2.y() > 0.0);
  CHECK((B * p2 - e2).norm() < 1e-13);  // the triangle lies in the frame's plane
  CHECK(geo::triangle_frames(V, F).size() == 1);

  MatX3 Vd = V;
  Vd.row(2) = Vd.row(0) + 0.5 * (Vd.row(1) - Vd.row(0));  // collinear
  CHECK_THROWS_AS(geo::triangle_frame(Vd, F, 0), Error);
  CHECK_THROWS_AS(geo::triangle_frame(V, F, 1), Error);
}

TEST_CASE("per_face_shape_operator on a cylinder: v^T S v = 1/R around, 0 along the axis", "[geometry][curvature]") {
  const double R = 2.0;
  const int n_theta = 96, n_z = 48;
  const double h = 2.0 * 3.14159265358979323846 * R / n_theta;
  const double L = n_z * h;
  const t::TriMesh m = t::flipped(t::cylinder(R, n_theta, n_z, L));  // inward normals: +1/R
  const geo::VertexCurvature c = geo::principal_curvatures(m.V, m.F);
  const std::vector<Mat2> S = geo::per_face_shape_operator(m.V, m.F, c);
  REQUIRE(S.size() == static_cast<std::size_t>(m.F.rows()));
  const double margin = 6.0 * h;
  double worst_around = 0.0, worst_axis = 0.0, worst_mixed = 0.0;
  int checked = 0;
  for (Index f = 0; f < m.F.rows(); ++f) {
    const Vec3 centre = (row(m.V, m.F(f, 0)) + row(m.V, m.F(f, 1)) + row(m.V, m.F(f, 2))) / 3.0;
    CHECK(S[static_cast<std::size_t>(f)].allFinite());
    CHECK(S[static_cast<std::size_t>(f)](0, 1) == S[static_cast<std::size_t>(f)](1, 0));
    if (centre.z() < margin || centre.z() > L - margin) continue;
    ++checked;
    const Mat32 B = geo::triangle_frame(m.V, m.F, f);
    const Vec2 around = (B.transpose() * Vec3(-centre.y(), centre.x(), 0.0)).normalized();
    const Vec2 axis = (B.transpose() * Vec3::UnitZ()).normalized();
    const Mat2& St = S[static_cast<std::size_t>(f)];
    worst_around = std::max(worst_around, std::abs(around.dot(St * around) * R - 1.0));
    worst_axis = std::max(worst_axis, std::abs(axis.dot(St * axis) * R));
    worst_mixed = std::max(worst_mixed, std::abs(around.dot(St * axis) * R));
  }
  REQUIRE(checked > 2000);
  INFO("around " << worst_around << " axis " << worst_axis << " mixed " << worst_mixed);
  CHECK(worst_around < 0.03);
  CHECK(worst_axis < 0.03);
  CHECK(worst_mixed < 0.03);
}

TEST_CASE("principal_curvatures never returns NaN on degenerate neighbourhoods", "[geometry][curvature]") {
  SECTION("one triangle and an unreferenced vertex: zero-curvature fallback") {
    MatX3 V(4, 3);
    V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 5, 5, 5;
    MatX3i F(1, 3);
    F << 0, 1, 2;
    const geo::VertexCurvature c = geo::principal_curvatures(V, F);
    check_structure(V, c);
    for (Index v = 0; v < 4; ++v) {
      CHECK(c.fit_points[static_cast<std::size_t>(v)] == 0);
      CHECK(c.k1[v] == 0.0);
      CHECK(c.k2[v] == 0.0);
    }
    CHECK(row(c.normal, 3) == Vec3::UnitZ());
    CHECK(row(c.normal, 0) == Vec3::UnitZ());
  }
  SECTION("a bent strip: neighbours on two lines are rank-deficient for the fit") {
    // Two rows of vertices on an arc: in every local frame the points have y in {0, w}, so the y and y^2
    // columns are dependent whatever ring is added: the zero-curvature fallback for every vertex.
    const int n = 30;
    MatX3 V(2 * n, 3);
    for (int i = 0; i < n; ++i) {
      const double th = 0.05 * i;
      V.row(i) << std::cos(th), std::sin(th), 0.0;
      V.row(n + i) << std::cos(th), std::sin(th), 0.1;
    }
    MatX3i F(2 * (n - 1), 3);
    for (int i = 0; i + 1 < n; ++i) {
      F.row(2 * i) << i, i + 1, n + i + 1;
      F.row(2 * i + 1) << i, n + i + 1, n + i;
    }
    const geo::VertexCurvature c = geo::principal_curvatures(V, F);
    check_structure(V, c);
    for (Index v = 0; v < V.rows(); ++v) {
      CHECK(c.fit_points[static_cast<std::size_t>(v)] == 0);
      CHECK(c.k1[v] == 0.0);
      CHECK(c.k2[v] == 0.0);
    }
    const std::vector<Mat2> S = geo::per_face_shape_operator(V, F, c);
    for (const Mat2& s : S) CHECK(s.allFinite());
  }
  SECTION("duplicate (coincident) vertices and zero-area faces") {
    t::TriMesh m = t::planar_grid(4, 4, 1.0, 0.0);
    m.V.row(6) = m.V.row(7);  // two coincident vertices: two zero-area faces
    const geo::VertexCurvature c = geo::principal_curvatures(m.V, m.F);
    check_structure(m.V, c);
  }
}

TEST_CASE("principal_curvatures rejects invalid input", "[geometry][curvature]") {
  MatX3 V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  MatX3i F(1, 3);
  F << 0, 1, 3;
  try {
    geo::principal_curvatures(V, F);
    FAIL("no throw");
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Input);
    CHECK_THAT(e.what(), Catch::Contains("face 0: vertex index 3 out of range"));
  }
  F << 0, 1, 2;
  MatX3 Vn = V;
  Vn(1, 1) = std::nan("");
  CHECK_THROWS_AS(geo::principal_curvatures(Vn, F), Error);
  geo::CurvatureOptions bad;
  bad.radius_factor = 0.0;
  try {
    geo::principal_curvatures(V, F, bad);
    FAIL("no throw");
  } catch (const Error& e) {
    CHECK(e.kind() == ErrorKind::Config);
  }
  bad = geo::CurvatureOptions{};
  bad.min_points = 4;
  CHECK_THROWS_AS(geo::principal_curvatures(V, F, bad), Error);
  const geo::VertexCurvature c = geo::principal_curvatures(V, F);
  geo::VertexCurvature wrong = c;
  wrong.k1.resize(2);
  CHECK_THROWS_AS(geo::per_face_shape_operator(V, F, wrong), Error);
}

TEST_CASE("principal_curvatures on the lilium target: finite, every vertex fitted", "[geometry][curvature]") {
  const inflatable::mesh::ObjData obj = inflatable::mesh::read_obj(t::shared_data("lilium.obj"));
  MatX3 V(static_cast<Index>(obj.vertices.size()), 3);
  for (std::size_t i = 0; i < obj.vertices.size(); ++i) V.row(static_cast<Index>(i)) = obj.vertices[i].transpose();
  MatX3i F(static_cast<Index>(obj.faces.size()), 3);
  for (std::size_t i = 0; i < obj.faces.size(); ++i) {
    REQUIRE(obj.faces[i].size() == 3);
    F.row(static_cast<Index>(i)) << obj.faces[i][0], obj.faces[i][1], obj.faces[i][2];
  }
  const geo::VertexCurvature c = geo::principal_curvatures(V, F);
  check_structure(V, c);
  for (int p : c.fit_points) CHECK(p >= 8);
  const std::vector<Mat2> S = geo::per_face_shape_operator(V, F, c);
  for (const Mat2& s : S) CHECK(s.allFinite());
}
