// Convex hulls against shapes whose hull is known.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/mesh/Hull.h"
#include "vdbrecon/mesh/MeshCheck.h"

namespace vdbrecon {
namespace {

TEST(ConvexHull, SampledCubeGivesTwelveOutwardTrianglesAndItsVolume) {
    // A grid over each face of a 2 x 3 x 4 box, edges and corners included, plus random
    // interior points: the hull is the box.
    std::vector<Vec3f> pts;
    const float size[3] = {2, 3, 4};
    for (int axis = 0; axis < 3; ++axis) {
        for (int side = 0; side < 2; ++side) {
            for (int i = 0; i <= 20; ++i) {
                for (int j = 0; j <= 20; ++j) {
                    Vec3f p;
                    p[axis] = side * size[axis];
                    p[(axis + 1) % 3] = size[(axis + 1) % 3] * i / 20.0f;
                    p[(axis + 2) % 3] = size[(axis + 2) % 3] * j / 20.0f;
                    pts.push_back(p);
                }
            }
        }
    }
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<float> u(0.1f, 0.9f);
    for (int i = 0; i < 1000; ++i) pts.push_back({2 * u(rng), 3 * u(rng), 4 * u(rng)});
    const TriangleMesh hull = convexHull(pts, {6.0e5, 5.0e6, 0.0});
    EXPECT_EQ(hull.triangleCount(), 12u);
    EXPECT_EQ(hull.vertexCount(), 8u);
    const MeshCheck c = checkMesh(hull);
    EXPECT_TRUE(c.closed() && c.manifold() && c.oriented());
    EXPECT_EQ(c.eulerCharacteristic, 2);
    EXPECT_NEAR(enclosedVolume(hull), 24.0, 0.01 * 24.0);
    EXPECT_GT(enclosedVolume(hull), 0.0);  // outward
}

TEST(ConvexHull, SphereSamplesApproachTheBallVolume) {
    std::mt19937_64 rng(8);
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<Vec3f> pts;
    for (int i = 0; i < 20000; ++i) {
        const double x = g(rng), y = g(rng), z = g(rng), r = std::hypot(x, y, z);
        pts.push_back({float(x / r), float(y / r), float(z / r)});
    }
    const TriangleMesh hull = convexHull(pts, {0, 0, 0});
    const MeshCheck c = checkMesh(hull);
    EXPECT_TRUE(c.closed() && c.oriented());
    EXPECT_EQ(hull.vertexCount(), pts.size());  // every sample is extreme
    EXPECT_NEAR(enclosedVolume(hull), 4.0 / 3.0 * std::numbers::pi, 0.01 * 4.0);
}

TEST(ConvexHull, FlatOrTooFewPointsAreInputErrors) {
    std::vector<Vec3f> flat;
    for (int i = 0; i < 100; ++i) flat.push_back({float(i % 10), float(i / 10), 0.0f});
    EXPECT_THROW(convexHull(flat, {0, 0, 0}), InputError);
    EXPECT_THROW(convexHull(std::vector<Vec3f>{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {0, 0, 0}),
                 InputError);
}

}  // namespace
}  // namespace vdbrecon
