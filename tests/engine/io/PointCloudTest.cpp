// PointCloud helpers: spatial order.
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/Cleanup.h"
#include "vdbrecon/engine/PointCloud.h"

namespace vdbrecon {
namespace {

PointCloud randomCloud(std::size_t n, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(-50.0f, 50.0f);
    PointCloud c;
    for (std::size_t i = 0; i < n; ++i) {
        c.positions.push_back({u(rng), u(rng), u(rng)});
        c.normals.push_back({0.0f, 0.0f, static_cast<float>(i)});  // tags the point
        c.labels.push_back(static_cast<std::int32_t>(i));
    }
    return c;
}

double meanStep(const PointCloud& c) {
    double sum = 0;
    for (std::size_t i = 1; i < c.size(); ++i) {
        const Vec3f &a = c.positions[i - 1], &b = c.positions[i];
        sum += std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    }
    return sum / static_cast<double>(c.size() - 1);
}

TEST(SpatialOrder, IsAPermutationThatMovesEveryAttributeAndShortensSteps) {
    const PointCloud before = randomCloud(100'000, 3);
    PointCloud after = before;
    const std::vector<std::uint32_t> order = sortSpatially(after);
    std::vector<std::uint32_t> sorted = order;
    std::sort(sorted.begin(), sorted.end());
    std::vector<std::uint32_t> identity(before.size());
    std::iota(identity.begin(), identity.end(), 0u);
    ASSERT_EQ(sorted, identity);
    for (std::size_t i = 0; i < after.size(); ++i) {
        ASSERT_EQ(after.positions[i], before.positions[order[i]]);
        ASSERT_EQ(after.normals[i][2], static_cast<float>(order[i]));
        ASSERT_EQ(after.labels[i], static_cast<std::int32_t>(order[i]));
    }
    // Random order: consecutive points are about half the box apart; along a Morton curve
    // they are about a cell of the points' own spacing apart (100 / 100000^(1/3) = 2.2).
    EXPECT_GT(meanStep(before), 40.0);
    EXPECT_LT(meanStep(after), 5.0);
}

TEST(SpatialOrder, IsTheMortonCurvesOrderTiesInTheCurrentOrder) {
    // Brute force: each point's cell (2^21 a side over the bounding cube) and its Morton
    // index, bit by bit; the order must be by (index, old position). Clustered points with
    // repeats, so that cells hold several points and ties occur.
    std::mt19937_64 rng(11);
    std::normal_distribution<float> g(0.0f, 1.0f);
    PointCloud c;
    for (int i = 0; i < 200'000; ++i) {
        const float s = i % 3 == 0 ? 0.001f : 20.0f;
        c.positions.push_back({s * g(rng), s * g(rng), 0.01f * s * g(rng)});
        if (i % 7 == 0) c.positions.push_back(c.positions.back());
    }
    Vec3f lo = c.positions[0], hi = lo;
    for (const Vec3f& p : c.positions) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
        }
    }
    const double extent =
        std::max({double(hi[0]) - lo[0], double(hi[1]) - lo[1], double(hi[2]) - lo[2]});
    auto mortonOf = [&](const Vec3f& p) {
        std::uint64_t key = 0;
        for (int a = 0; a < 3; ++a) {
            const auto cell = static_cast<std::uint64_t>((double(p[a]) - lo[a]) *
                                                         (double((1u << 21) - 1) / extent));
            for (int bit = 0; bit < 21; ++bit) key |= ((cell >> bit) & 1u) << (3 * bit + a);
        }
        return key;
    };
    const PointCloud before = c;
    const std::vector<std::uint32_t> order = sortSpatially(c);
    ASSERT_EQ(order.size(), before.size());
    std::size_t wrong = 0;
    for (std::size_t i = 1; i < order.size(); ++i) {
        const std::uint64_t a = mortonOf(before.positions[order[i - 1]]),
                            b = mortonOf(before.positions[order[i]]);
        wrong += a > b || (a == b && order[i - 1] > order[i]);
    }
    EXPECT_EQ(wrong, 0u);
}

TEST(SpatialOrder, DoesNotDependOnThreads) {
    PointCloud one = randomCloud(50'000, 4), two = one;
    std::vector<std::uint32_t> a, b;
    tbb::task_arena(1).execute([&] { a = sortSpatially(one); });
    tbb::task_arena(2).execute([&] { b = sortSpatially(two); });
    EXPECT_EQ(a, b);
    // Coincident points keep their order.
    PointCloud same;
    same.positions.assign(10, {1.0f, 2.0f, 3.0f});
    const std::vector<std::uint32_t> keep = sortSpatially(same);
    for (std::uint32_t i = 0; i < 10; ++i) EXPECT_EQ(keep[i], i);
}

TEST(Cleanup, StatisticalOutliersGoAndTheSurfaceStays) {
    // A 100 x 100 grid plane (spacing 0.1) and 100 points scattered above it.
    PointCloud c;
    for (int i = 0; i < 100; ++i) {
        for (int j = 0; j < 100; ++j) {
            c.positions.push_back({i * 0.1f, j * 0.1f, 0.0f});
            c.labels.push_back(0);
        }
    }
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<float> u(0.0f, 10.0f);
    for (int i = 0; i < 100; ++i) {
        c.positions.push_back({u(rng), u(rng), 1.0f + u(rng)});
        c.labels.push_back(1);
    }
    const std::size_t removed = removeStatisticalOutliers(c, 16, 2.0);
    const auto outliersLeft =
        static_cast<std::size_t>(std::count(c.labels.begin(), c.labels.end(), 1));
    const std::size_t planeLeft = c.size() - outliersLeft;
    EXPECT_LE(outliersLeft, 1u);
    EXPECT_GE(planeLeft, 9900u);
    EXPECT_EQ(removed, 10'100u - c.size());
    EXPECT_TRUE(c.consistent());
    EXPECT_THROW(removeStatisticalOutliers(c, 1, 2.0), InputError);
}

TEST(Cleanup, VoxelDownsamplingKeepsOneMeasuredPointPerCell) {
    // 8 x 8 x 8 cells of size 1, 27 points each on a 3 x 3 x 3 pattern around the centre.
    PointCloud c;
    for (int x = 0; x < 8; ++x)
        for (int y = 0; y < 8; ++y)
            for (int z = 0; z < 8; ++z)
                for (int d = 0; d < 27; ++d) {
                    c.positions.push_back({x + 0.5f + 0.2f * (d % 3 - 1),
                                           y + 0.5f + 0.2f * (d / 3 % 3 - 1),
                                           z + 0.5f + 0.2f * (d / 9 - 1)});
                    c.normals.push_back({0, 0, float(d)});
                }
    const std::size_t removed = voxelDownsample(c, 1.0);
    EXPECT_EQ(c.size(), 512u);
    EXPECT_EQ(removed, 512u * 26);
    // The kept point of each cell is its centre sample (d = 13), with its own normal.
    for (std::size_t i = 0; i < c.size(); ++i) {
        EXPECT_EQ(c.normals[i][2], 13.0f);
        EXPECT_NEAR(c.positions[i][0] - std::floor(c.positions[i][0]), 0.5, 1e-6);
    }
    EXPECT_THROW(voxelDownsample(c, 0.0), InputError);
}

}  // namespace
}  // namespace vdbrecon
