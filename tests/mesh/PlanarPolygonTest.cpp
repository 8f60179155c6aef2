// Planar outlines: rasterized roofs against their true polygons; ear clipping.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <random>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/mesh/PlanarPolygon.h"

namespace vdbrecon {
namespace {

// A tilted plane through a georeferenced point: plane coordinates (s, t) map to world
// base + s * a + t * b.
struct TiltedPlane {
    Vec3d base{4.5e5, 5.1e6, 120.0};
    Vec3d a{std::cos(0.3), std::sin(0.3), 0.0};
    Vec3d b{-std::sin(0.3) * std::cos(0.4), std::cos(0.3) * std::cos(0.4), std::sin(0.4)};
    Vec3d normal() const {
        return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    }
    Vec3d at(double s, double t) const {
        return {base[0] + s * a[0] + t * b[0], base[1] + s * a[1] + t * b[1],
                base[2] + s * a[2] + t * b[2]};
    }
};

// Points at about `spacing` apart, uniform over the shape's bounding box where inside(s, t),
// as float offsets from the plane's base.
std::vector<Vec3f> sample(const TiltedPlane& plane, double w, double h, double spacing,
                          const std::function<bool(double, double)>& inside, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<Vec3f> pts;
    const auto n = static_cast<std::size_t>(w * h / (spacing * spacing));
    for (std::size_t i = 0; i < n; ++i) {
        const double s = w * u(rng), t = h * u(rng);
        if (!inside(s, t)) continue;
        const Vec3d p = plane.at(s, t);
        pts.push_back({float(p[0] - plane.base[0]), float(p[1] - plane.base[1]),
                       float(p[2] - plane.base[2])});
    }
    return pts;
}

double distance(const Vec3d& p, const Vec3d& q) {
    return std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
}

// Every true corner has an outline vertex within `tol`, and every vertex a true corner.
void expectCorners(const PlanarOutline& o, const std::vector<Point2>& ring,
                   const std::vector<Point2>& truth, const TiltedPlane& plane, double tol) {
    ASSERT_EQ(ring.size(), truth.size());
    for (const Point2& t : truth) {
        double best = INFINITY;
        for (const Point2& p : ring)
            best = std::min(best, distance(o.frame.world(p), plane.at(t[0], t[1])));
        EXPECT_LE(best, tol) << t[0] << ", " << t[1];
    }
}

double meshArea(const TriangleMesh& m, const Vec3d& n) {
    double area = 0;
    for (const auto& t : m.triangles) {
        const Vec3f &a = m.positions[t[0]], &b = m.positions[t[1]], &c = m.positions[t[2]];
        const double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]},
                     e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const double x[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                             e1[0] * e2[1] - e1[1] * e2[0]};
        const double along = x[0] * n[0] + x[1] * n[1] + x[2] * n[2];
        EXPECT_GT(along, 0.0);  // facing the plane's normal
        area += 0.5 * along;
    }
    return area;
}

OutlineSettings cells(double c) {
    OutlineSettings s;
    s.cellSize = c;
    return s;
}

TEST(PlanarPolygon, RectangularRoofHasFourCornersAndItsArea) {
    const TiltedPlane plane;
    const double spacing = 0.1, cell = 0.2;
    const auto pts = sample(
        plane, 10, 6, spacing, [](double, double) { return true; }, 1);
    const PlanarOutline o = outlinePlanarPoints(pts, plane.base, plane.normal(), cells(cell));
    ASSERT_EQ(o.polygons.size(), 1u);
    EXPECT_TRUE(o.polygons[0].holes.empty());
    // docs/segmentation.md states these bounds (measured: 8.2 mm and 0.02 %).
    expectCorners(o, o.polygons[0].outer, {{0, 0}, {10, 0}, {10, 6}, {0, 6}}, plane, 0.01);
    EXPECT_NEAR(o.area, 60.0, 0.001 * 60.0);
    EXPECT_NEAR(meshArea(o.mesh, plane.normal()), o.area, 1e-3);
    EXPECT_EQ(o.mesh.triangleCount(), 2u);
}

TEST(PlanarPolygon, LShapedRoofHasSixCorners) {
    const TiltedPlane plane;
    const auto inside = [](double s, double t) { return !(s > 5 && t > 5); };
    const auto pts = sample(plane, 10, 10, 0.1, inside, 2);
    const PlanarOutline o = outlinePlanarPoints(pts, plane.base, plane.normal(), cells(0.2));
    ASSERT_EQ(o.polygons.size(), 1u);
    // Measured: 14.5 mm; the inner corner's edges are shorter, so their fits are looser.
    expectCorners(o, o.polygons[0].outer, {{0, 0}, {10, 0}, {10, 5}, {5, 5}, {5, 10}, {0, 10}},
                  plane, 0.02);
    EXPECT_NEAR(o.area, 75.0, 0.02 * 75.0);
    EXPECT_NEAR(meshArea(o.mesh, plane.normal()), o.area, 1e-3);
    EXPECT_EQ(o.mesh.triangleCount(), 4u);
}

TEST(PlanarPolygon, CourtyardKeepsItsHoleAndSmallGapsClose) {
    const TiltedPlane plane;
    // A 12 x 12 roof around a 4 x 4 courtyard, and a missing 0.25 m strip (a scan gap) that
    // the closing fills.
    const auto inside = [](double s, double t) {
        const bool courtyard = s > 4 && s < 8 && t > 4 && t < 8;
        const bool gap = s > 1.0 && s < 1.25 && t > 9;
        return !courtyard && !gap;
    };
    const auto pts = sample(plane, 12, 12, 0.1, inside, 3);
    const PlanarOutline o = outlinePlanarPoints(pts, plane.base, plane.normal(), cells(0.2));
    ASSERT_EQ(o.polygons.size(), 1u);
    ASSERT_EQ(o.polygons[0].holes.size(), 1u);
    // Measured: 6.5 mm outside, 27.9 mm around the courtyard (its edges are 4 m long).
    expectCorners(o, o.polygons[0].outer, {{0, 0}, {12, 0}, {12, 12}, {0, 12}}, plane, 0.01);
    expectCorners(o, o.polygons[0].holes[0], {{4, 4}, {8, 4}, {8, 8}, {4, 8}}, plane, 0.04);
    EXPECT_LT(signedArea(o.polygons[0].holes[0]), 0.0);
    EXPECT_NEAR(o.area, 128.0, 0.02 * 128.0);
    EXPECT_NEAR(meshArea(o.mesh, plane.normal()), o.area, 1e-3);
}

TEST(PlanarPolygon, SeparatePartsGiveSeparatePolygons) {
    const TiltedPlane plane;
    const auto inside = [](double s, double) { return s < 4 || s > 6; };
    const auto pts = sample(plane, 10, 5, 0.1, inside, 4);
    const PlanarOutline o = outlinePlanarPoints(pts, plane.base, plane.normal(), cells(0.2));
    ASSERT_EQ(o.polygons.size(), 2u);
    EXPECT_NEAR(o.area, 40.0, 0.02 * 40.0);
    EXPECT_THROW(outlinePlanarPoints(pts, plane.base, plane.normal(), cells(0.0)), InputError);
}

TEST(EarClipping, StarsAndHolesAreCoveredExactlyOnce) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(0.3, 1.0);
    for (int trial = 0; trial < 50; ++trial) {
        // A star-shaped ring (simple, mostly non-convex) around a small square hole.
        Polygon2 p;
        const int n = 5 + trial % 20;
        for (int i = 0; i < n; ++i) {
            const double a = 2 * std::numbers::pi * i / n, r = 3 * u(rng);
            p.outer.push_back({r * std::cos(a), r * std::sin(a)});
        }
        const bool withHole = trial % 2 == 1;
        if (withHole) p.holes.push_back({{-0.2, -0.2}, {-0.2, 0.2}, {0.2, 0.2}, {0.2, -0.2}});
        const auto tris = triangulatePolygon(p);
        std::vector<Point2> all(p.outer);
        for (const auto& h : p.holes) all.insert(all.end(), h.begin(), h.end());
        double area = 0;
        for (const auto& t : tris) {
            const double a = signedArea({all[t[0]], all[t[1]], all[t[2]]});
            EXPECT_GT(a, 0.0);
            area += a;
        }
        const double expected = signedArea(p.outer) + (withHole ? -0.16 : 0.0);
        EXPECT_NEAR(area, expected, 1e-9) << trial;
        EXPECT_EQ(tris.size(), static_cast<std::size_t>(n - 2 + (withHole ? 4 + 2 : 0))) << trial;
    }
}

}  // namespace
}  // namespace vdbrecon
