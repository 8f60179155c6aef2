// The point-to-triangle queries behind `vdbrecon check` and simplification's error bound
// (mesh/src/TriangleGrid.h), against brute force over every triangle.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "TriangleGrid.h"

namespace vdbrecon::detail {
namespace {

using Tri = std::array<std::uint32_t, 3>;

// Small triangles in a few clusters of a large box, so that most cells are empty and some
// queries lie far from every triangle.
struct Soup {
    std::vector<D3> points;
    std::vector<Tri> tris;
};

Soup clusteredSoup(std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> box(-50.0, 50.0), offset(-3.0, 3.0), corner(-0.6, 0.6);
    Soup s;
    for (int cluster = 0; cluster < 6; ++cluster) {
        const D3 centre{box(rng), box(rng), box(rng)};
        for (int t = 0; t < 60; ++t) {
            const D3 at = centre + D3{offset(rng), offset(rng), offset(rng)};
            const auto first = static_cast<std::uint32_t>(s.points.size());
            for (int c = 0; c < 3; ++c)
                s.points.push_back(at + D3{corner(rng), corner(rng), corner(rng)});
            s.tris.push_back({first, first + 1, first + 2});
        }
    }
    return s;
}

double bruteDistance(const Soup& s, const D3& p) {
    double best = std::numeric_limits<double>::infinity();
    for (const Tri& t : s.tris) {
        const D3 q = closestOnTriangle(p, s.points[t[0]], s.points[t[1]], s.points[t[2]]);
        best = std::min(best, length(p - q));
    }
    return best;
}

TEST(TriangleGrid, ClosestPointIsNoFartherThanAnySampleOfTheTriangle) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    constexpr int kSteps = 200;
    for (int trial = 0; trial < 200; ++trial) {
        const D3 a{u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng)}, c{u(rng), u(rng), u(rng)};
        const D3 p{2 * u(rng), 2 * u(rng), 2 * u(rng)};
        const double exact = length(p - closestOnTriangle(p, a, b, c));
        double sampled = std::numeric_limits<double>::infinity();
        for (int i = 0; i <= kSteps; ++i) {
            for (int j = 0; i + j <= kSteps; ++j) {
                const D3 q = a + (b - a) * (double(i) / kSteps) + (c - a) * (double(j) / kSteps);
                sampled = std::min(sampled, length(p - q));
            }
        }
        // No sample is nearer than the closest point, and some sample is within a lattice
        // step of it.
        const double step = std::max({length(b - a), length(c - a)}) / kSteps;
        EXPECT_LE(exact, sampled + 1e-12) << trial;
        EXPECT_LE(sampled, exact + 2 * step) << trial;
    }
}

TEST(TriangleGrid, DistanceIsTheNearestTrianglesOverAll) {
    const Soup s = clusteredSoup(11);
    const TriangleGrid grid(s.points, s.tris);
    std::mt19937 rng(12);
    std::uniform_real_distribution<double> box(-60.0, 60.0);
    for (int q = 0; q < 2000; ++q) {
        const D3 p{box(rng), box(rng), box(rng)};
        std::size_t nearest = s.tris.size();
        const double d = grid.distance(p, &nearest);
        ASSERT_LT(nearest, s.tris.size());
        EXPECT_DOUBLE_EQ(d, bruteDistance(s, p)) << q;
        const Tri& t = s.tris[nearest];
        EXPECT_DOUBLE_EQ(
            length(p - closestOnTriangle(p, s.points[t[0]], s.points[t[1]], s.points[t[2]])), d);
    }
}

// Radii from a fraction of a cell to many cells (the shells of within() are clipped to the
// radius' box), for points near the triangles and far from them.
TEST(SparseTriangleGrid, WithinAgreesWithBruteForceForSmallAndLargeRadii) {
    const Soup s = clusteredSoup(21);
    const SparseTriangleGrid grid(s.points, s.tris);
    std::mt19937 rng(22);
    std::uniform_real_distribution<double> box(-60.0, 60.0), nearby(-2.0, 2.0);
    std::uniform_int_distribution<std::size_t> pick(0, s.points.size() - 1);
    const std::array<double, 7> radii = {0.05, 0.3, 1.0, 2.5, 8.0, 20.0, 60.0};
    std::size_t yes = 0, no = 0;
    for (int q = 0; q < 3000; ++q) {
        const D3 p = q % 2 ? D3{box(rng), box(rng), box(rng)}
                           : s.points[pick(rng)] + D3{nearby(rng), nearby(rng), nearby(rng)};
        const double d = bruteDistance(s, p);
        for (const double r : radii) {
            std::size_t found = s.tris.size();
            const bool within = grid.within(p, r, &found);
            ASSERT_EQ(within, d <= r) << "query " << q << " radius " << r << " distance " << d;
            if (!within) {
                ++no;
                continue;
            }
            ++yes;
            ASSERT_LT(found, s.tris.size());
            EXPECT_TRUE(grid.near(p, r, found));
        }
    }
    // Both answers were exercised.
    EXPECT_GT(yes, 1000u);
    EXPECT_GT(no, 1000u);
}

}  // namespace
}  // namespace vdbrecon::detail
