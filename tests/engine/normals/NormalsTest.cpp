// PCA normals and their orientation by propagation: accuracy on analytic shapes, degenerate
// neighbourhoods, outward and upward signs, independence of the thread count.
#include "vdbrecon/engine/Normals.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <random>
#include <string>
#include <utility>

#include "../Clouds.h"
#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/Normals.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/engine/Reconstruct.h"

using namespace vdbrecon;
using namespace vdbrecon::test;

TEST(Normals, PcaNormalsOnASphereAreWithinTwoDegrees) {
    PointCloud c = spherePoints(200'000, 1.0, 0.0, 8);
    const PointCloud exact = c;
    EXPECT_EQ(estimateNormals(c), 0u);
    double sum = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        const Vec3f &a = c.normals[i], &b = exact.normals[i];
        const double d = std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);  // unoriented
        sum += std::acos(std::min(1.0, d)) * 180.0 / std::numbers::pi;
    }
    EXPECT_LE(sum / static_cast<double>(c.size()), 2.0);
}

TEST(Normals, EachNormalIsItsNeighbourhoodsLeastPrincipalAxis) {
    // Against an independent solver (Eigen's iterative QR on the covariance, where the
    // estimator has its own closed form): neighbourhoods flat (normal to each axis), curved,
    // noisy, anisotropic and far from the origin.
    std::mt19937 rng(11);
    std::normal_distribution<float> g(0.0f, 1.0f);
    PointCloud c;
    for (int i = 0; i < 3000; ++i) c.positions.push_back({g(rng), g(rng), 0.0f});  // planes
    for (int i = 0; i < 3000; ++i) c.positions.push_back({-40.0f, g(rng), g(rng)});
    for (int i = 0; i < 3000; ++i) c.positions.push_back({g(rng), -40.0f, g(rng)});
    for (int i = 0; i < 3000; ++i)  // noisy, tilted
        c.positions.push_back({10 + g(rng), g(rng), 0.3f * g(rng) + 0.01f * g(rng)});
    for (int i = 0; i < 3000; ++i)  // blobs, axes 1 : 0.6 : 0.5
        c.positions.push_back({20 + g(rng), 0.6f * g(rng), 0.5f * g(rng)});
    for (int i = 0; i < 3000; ++i)  // a thin slab far out
        c.positions.push_back({1e4f + g(rng), 1e4f + g(rng), 1e4f + 1e-3f * g(rng)});
    const PointCloud sphere = spherePoints(3000, 1.0, 0.0, 4);
    for (const Vec3f& p : sphere.positions) c.positions.push_back({p[0] - 20, p[1], p[2]});
    const NeighbourGraph graph = findNeighbours(c, 16);
    estimateNormals(c, graph);
    std::size_t checked = 0, wrong = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        const std::uint32_t* row = &graph.index[i * graph.k];
        auto offset = [&](std::uint32_t j) {
            const Vec3f &p = c.positions[j], &q = c.positions[i];
            return Eigen::Vector3d(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
        };
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (std::size_t j = 0; j < graph.k; ++j) mean += offset(row[j]);
        mean /= double(graph.k);
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (std::size_t j = 0; j < graph.k; ++j) {
            const Eigen::Vector3d d = offset(row[j]) - mean;
            cov += d * d.transpose();
        }
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
        const Eigen::Vector3d values = eig.eigenvalues();
        // Only where the least axis is defined: a gap to the next eigenvalue.
        if (!(values[1] > 1.01 * values[0] + 1e-12 * values[2])) continue;
        ++checked;
        const Eigen::Vector3d n = eig.eigenvectors().col(0);
        const Vec3f& m = c.normals[i];
        const double dot = std::abs(n[0] * m[0] + n[1] * m[1] + n[2] * m[2]);
        wrong += !(dot > 1.0 - 1e-6);
    }
    EXPECT_GT(checked, c.size() * 9 / 10);
    EXPECT_EQ(wrong, 0u);
}

TEST(Normals, CollinearNeighbourhoodsAreFlaggedNotGuessed) {
    PointCloud line;
    for (int i = 0; i < 100; ++i) line.positions.push_back({i * 0.1f, 0.0f, 0.0f});
    EXPECT_EQ(estimateNormals(line), 100u);
    for (const Vec3f& n : line.normals) EXPECT_EQ(n, (Vec3f{0, 0, 0}));
}

namespace {

// The plane z = 0 over [0, 9) x [0, 6) sampled as strips 0.6 apart along y, each three rows
// 0.15 apart along x and 0.02 apart across, tilted 60 degrees about x out of the plane, as a
// depth camera's quantised depth samples a floor: a strip's points lie in its own plane, not
// the surface's.
PointCloud tiltedStrips() {
    PointCloud c;
    const double tilt = 60.0 * std::numbers::pi / 180.0;
    for (int line = 0; line < 10; ++line) {
        for (int row = -1; row <= 1; ++row) {
            for (int i = 0; i < 60; ++i) {
                const double t = 0.02 * row;
                c.positions.push_back({static_cast<float>(0.15 * i + 0.05 * row),
                                       static_cast<float>(0.6 * line + t * std::cos(tilt)),
                                       static_cast<float>(t * std::sin(tilt))});
            }
        }
    }
    return c;
}

// The squared distance as the estimator computes it: float, summed over x, y, z.
float distance2(const PointCloud& c, std::size_t a, std::size_t b) {
    float d = 0.0f;
    for (int axis = 0; axis < 3; ++axis) {
        const float diff = c.positions[a][axis] - c.positions[b][axis];
        d += diff * diff;
    }
    return d;
}

// The angle, in degrees, between an unoriented normal and +z (90 for a zero normal).
double angleToZ(const Vec3f& n) {
    return std::acos(std::min(1.0, double(std::abs(n[2])))) * 180.0 / std::numbers::pi;
}

}  // namespace

TEST(Normals, StripsOfSamplesTakeTheSurfacesNormalFromAWiderBall) {
    // Each point's 16 nearest lie in its strip: their normal is the strip's, 60 degrees off.
    // Its ball of 2.5 times the 16th neighbour's distance reaches the next strips.
    PointCloud narrow = tiltedStrips(), wide = narrow;
    NormalSettings off;
    off.wideRadius = 0.0;
    estimateNormals(narrow, off);
    NormalSettings on;
    on.wideRadius = 2.0;
    EXPECT_EQ(estimateNormals(wide, on), 0u);
    std::size_t tiltedWithout = 0, offWith = 0;
    double worst = 0.0;
    for (std::size_t i = 0; i < wide.size(); ++i) {
        tiltedWithout += angleToZ(narrow.normals[i]) > 45.0;
        // Away from the ends of the strips, where the ball is lopsided.
        const Vec3f& p = wide.positions[i];
        if (p[0] < 1.5f || p[0] > 7.5f || p[1] < 0.9f || p[1] > 4.5f) continue;
        worst = std::max(worst, angleToZ(wide.normals[i]));
        offWith += angleToZ(wide.normals[i]) > 5.0;
    }
    EXPECT_GT(tiltedWithout, narrow.size() * 9 / 10);
    EXPECT_EQ(offWith, 0u) << "worst " << worst << " degrees";
    // A cap below the strips' spacing leaves the balls on their strips: no disc, no change.
    PointCloud capped = tiltedStrips();
    on.wideRadius = 0.3;
    estimateNormals(capped, on);
    EXPECT_TRUE(capped.normals == narrow.normals);
}

TEST(Normals, WiderBallsAreTheExactBallsOfABruteForceSearch) {
    // Strips, an evenly sampled noisy disc (where strips of 16 happen by chance), a line and
    // a few lone points, over 4096 points so that the grid search runs; by both entry points
    // (the search's own cells, and cells of the balls' size). The oracle: Eigen's solver on
    // every point within the radius, found by brute force.
    PointCloud c = tiltedStrips();
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::normal_distribution<float> g(0.0f, 1.0f);
    for (int i = 0; i < 3000; ++i) {
        const float r = 1.5f * std::sqrt(u(rng)), a = 6.2831853f * u(rng);
        c.positions.push_back({10 + r * std::cos(a), r * std::sin(a), 0.005f * g(rng)});
    }
    for (int i = 0; i < 100; ++i) c.positions.push_back({-5.0f, 0.05f * i, 1.0f});
    for (int i = 0; i < 5; ++i) c.positions.push_back({-20.0f - 3 * i, 20.0f, 0.0f});
    NormalSettings settings;
    settings.wideRadius = 0.8;
    PointCloud shared = c, own = c;
    const NeighbourGraph graph = findNeighbours(c, settings.neighbours);
    estimateNormals(shared, settings);
    estimateNormals(own, graph, settings);
    const std::size_t n = c.size(), k = graph.k;
    auto d2 = [&](std::size_t a, std::size_t b) { return distance2(c, a, b); };
    // Eigen's eigenvalues and least eigenvector of the points, about their mean.
    auto principal = [&](const std::vector<std::uint32_t>& members, Eigen::Vector3d& values,
                         Eigen::Vector3d& least) {
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        auto at = [&](std::uint32_t j) {
            const Vec3f& p = c.positions[j];
            return Eigen::Vector3d(p[0], p[1], p[2]);
        };
        for (const std::uint32_t j : members) mean += at(j);
        mean /= double(members.size());
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (const std::uint32_t j : members) cov += (at(j) - mean) * (at(j) - mean).transpose();
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
        values = eig.eigenvalues();
        least = eig.eigenvectors().col(0);
    };
    auto same = [](const Eigen::Vector3d& e, const Vec3f& m) {
        return std::abs(e[0] * m[0] + e[1] * m[1] + e[2] * m[2]) > 1.0 - 1e-5;
    };
    std::size_t balls = 0, discs = 0, checked = 0, wrong = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const std::uint32_t* row = &graph.index[i * k];
        std::vector<std::uint32_t> list(row, row + k);
        Eigen::Vector3d values, least;
        principal(list, values, least);
        // Clear of the thresholds: 0.4 for a strip, 0.1 for a disc.
        const double strip = values[1] / values[2];
        if (std::abs(strip - 0.4) < 0.01) continue;
        if (!(strip < 0.4)) continue;
        ++balls;
        const auto radius = static_cast<float>(
            std::min(2.5 * std::sqrt(double(d2(i, row[k - 1]))), settings.wideRadius));
        const float r2 = radius * radius;
        std::vector<std::uint32_t> ball;
        bool edge = false;
        for (std::size_t j = 0; j < n; ++j) {
            const float d = d2(i, j);
            if (d <= r2) ball.push_back(static_cast<std::uint32_t>(j));
            edge = edge || std::abs(d - r2) < 1e-4f * r2;
        }
        if (edge) continue;
        principal(ball, values, least);
        const double disc = values[1] / values[2];
        if (std::abs(disc - 0.1) < 0.005 || !(values[1] > 1.01 * values[0])) continue;
        ++checked;
        if (disc >= 0.1) {
            ++discs;
            wrong += !same(least, shared.normals[i]) || !same(least, own.normals[i]);
        } else {
            // The 16 nearest's normal stays.
            principal(list, values, least);
            const bool none = values[1] < 1e-6 * values[2];
            wrong +=
                none ? !(shared.normals[i] == Vec3f{0, 0, 0} && own.normals[i] == shared.normals[i])
                     : !same(least, shared.normals[i]) || !same(least, own.normals[i]);
        }
    }
    EXPECT_GT(balls, n / 3);
    EXPECT_GT(discs, n / 4);
    EXPECT_GT(checked, balls * 9 / 10);
    EXPECT_EQ(wrong, 0u);
}

TEST(Normals, PropagationOrientsSphereAndTorusOutwardEverywhere) {
    for (int shape = 0; shape < 2; ++shape) {
        const PointCloud exact =
            shape == 0 ? spherePoints(100'000, 1.0, 0.0, 9) : torusPoints(100'000, 1.0, 0.35, 10);
        PointCloud c = exact;
        ASSERT_EQ(estimateNormals(c), 0u);
        propagateOrientation(c);
        EXPECT_EQ(agreement(c, exact), 1.0) << (shape == 0 ? "sphere" : "torus");
    }
}

TEST(Normals, PropagationOnACityBlockPointsToOpenAir) {
    DemoSceneSettings s;
    s.pointCount = 100'000;
    s.noise = 0.0;
    const PointCloud exact = generateDemoScene(s);
    PointCloud c = exact;
    estimateNormals(c);
    propagateOrientation(c);
    // Ground and buildings (labels 0-4). The scene's sphere (label 5) rests tangentially on
    // the ground, where no local rule tells one surface from the other; it is left out.
    std::size_t same = 0, counted = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        if (exact.labels[i] == 5) continue;
        const Vec3f &a = c.normals[i], &b = exact.normals[i];
        same += a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > 0;
        ++counted;
    }
    EXPECT_GE(static_cast<double>(same) / static_cast<double>(counted), 0.999);
}

TEST(Normals, PropagationTurnsGroundWithAWallUpEvenWhenTheWallIsHighest) {
    // The highest points are the wall's top edge, whose normals are horizontal: the part's
    // sign must come from the whole part, not from them.
    PointCloud c;
    for (int i = 0; i < 200; ++i) {
        for (int j = 0; j < 200; ++j) c.positions.push_back({i * 0.05f, j * 0.05f, 0.0f});
    }
    for (int i = 0; i < 200; ++i) {
        for (int k = 1; k <= 60; ++k) c.positions.push_back({i * 0.05f, 5.0f, k * 0.05f});
    }
    ASSERT_EQ(estimateNormals(c), 0u);
    for (int flipFirst = 0; flipFirst < 2; ++flipFirst) {
        // Either starting sign of the PCA normals ends up the same way.
        if (flipFirst) {
            for (Vec3f& n : c.normals) n = {-n[0], -n[1], -n[2]};
        }
        PointCloud o = c;
        propagateOrientation(o);
        std::size_t up = 0;
        for (int e = 0; e < 200 * 200; ++e) up += o.normals[e][2] > 0;
        EXPECT_GE(up, std::size_t(200 * 200 * 0.99)) << flipFirst;
    }
}

TEST(Normals, EstimationAndPropagationDoNotDependOnThreads) {
    DemoSceneSettings s;
    s.pointCount = 50'000;
    PointCloud one = generateDemoScene(s), two = one;
    // With the wider balls, which about one point in six of an even sampling takes.
    NormalSettings serial;
    serial.threaded = false;
    serial.wideRadius = 8.0 * estimateSpacing(one);
    NormalSettings parallel = serial;
    parallel.threaded = true;
    estimateNormals(one, serial);
    const std::size_t flippedOne = propagateOrientation(one, serial);
    std::size_t flippedTwo = 0;
    tbb::task_arena(2).execute([&] {
        estimateNormals(two, parallel);
        flippedTwo = propagateOrientation(two, parallel);
    });
    EXPECT_EQ(flippedOne, flippedTwo);
    EXPECT_TRUE(one.normals == two.normals);
}

TEST(Normals, CloudsSmallerThanKStillGetNormals) {
    PointCloud square;
    square.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
    const NeighbourGraph g = findNeighbours(square, 16);
    EXPECT_EQ(g.k, 4u);
    EXPECT_EQ(estimateNormals(square, g), 0u);
    propagateOrientation(square, g);
    for (const Vec3f& n : square.normals) EXPECT_EQ(n, (Vec3f{0, 0, 1}));
}

namespace {

// Brute force: every other point by (squared distance as float over x, y, z, index).
void expectExactLists(const PointCloud& c, int k) {
    const NeighbourGraph g = findNeighbours(c, k);
    const std::size_t n = c.size(), kk = g.k;
    ASSERT_EQ(kk, std::min<std::size_t>(k, n));
    auto d2 = [&](std::size_t a, std::size_t b) { return distance2(c, a, b); };
    std::vector<std::pair<float, std::uint32_t>> all;
    std::vector<float> d(n), sorted(n);
    std::size_t wrong = 0;
    for (std::size_t i = 0; i < n; ++i) {
        // The (kk - 1)-th least distance of the others, then those within it, in order.
        for (std::size_t j = 0; j < n; ++j) d[j] = j == i ? INFINITY : d2(i, j);
        all.clear();
        if (kk > 1) {
            sorted = d;
            std::nth_element(sorted.begin(), sorted.begin() + (kk - 2), sorted.end());
            const float last = sorted[kk - 2];
            for (std::size_t j = 0; j < n; ++j) {
                if (d[j] <= last) all.emplace_back(d[j], static_cast<std::uint32_t>(j));
            }
            std::sort(all.begin(), all.end());
        }
        const std::uint32_t* row = &g.index[i * kk];
        bool ok = row[0] == i;
        for (std::size_t s = 1; s < kk && ok; ++s) {
            // The same distances; the same points except among ties with the last one.
            ok = d2(i, row[s]) == all[s - 1].first && row[s] != i &&
                 (all[s - 1].first == all[kk - 2].first || row[s] == all[s - 1].second);
        }
        wrong += !ok;
    }
    EXPECT_EQ(wrong, 0u);
}

}  // namespace

TEST(Normals, NeighbourListsAreTheExactNearestOnesForAnyCloud) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    // Clouds of 4096 points and more go to the grid search first, which leaves to the tree
    // the points it cannot decide; smaller ones to the tree alone. A surface sample (the
    // grid's case), a volume, and a cloud of dense clusters with coincident points, sparse
    // points between them and one far outlier (the tree's cases), each on both sides of that
    // size.
    for (const int size : {3000, 9000}) {
        SCOPED_TRACE(size);
        PointCloud sphere = test::spherePoints(static_cast<std::size_t>(size), 1.0, 0.0, 3);
        expectExactLists(sphere, 16);
        PointCloud volume;
        for (int i = 0; i < size; ++i) volume.positions.push_back({u(rng), u(rng), u(rng)});
        expectExactLists(volume, 16);
        // Lists of 39 and 69 others: candidates past 48 and 64, where the ranks of the keys
        // (leastKeys) give way to other paths on some CPUs and for every CPU.
        expectExactLists(volume, 40);
        expectExactLists(volume, 70);
        PointCloud mixed;
        for (int c = 0; c < size / 500; ++c) {
            const Vec3f centre{u(rng), u(rng), u(rng)};
            for (int i = 0; i < 400; ++i) {
                const Vec3f p{centre[0] + 0.002f * u(rng), centre[1] + 0.002f * u(rng),
                              centre[2] + 0.002f * u(rng)};
                mixed.positions.push_back(p);
                if (i % 10 == 0) mixed.positions.push_back(p);  // coincident
            }
        }
        for (int i = 0; i < size / 10; ++i) mixed.positions.push_back({u(rng), u(rng), u(rng)});
        mixed.positions.push_back({500.0f, 0.0f, 0.0f});
        expectExactLists(mixed, 16);
        expectExactLists(mixed, 2);
        // A lattice: every distance a tie, and every point on a cell face of the grid.
        PointCloud lattice;
        const int side = size < 4096 ? 12 : 70;
        for (int x = 0; x < side; ++x) {
            for (int y = 0; y < side; ++y) lattice.positions.push_back({float(x), float(y), 0.0f});
        }
        std::shuffle(lattice.positions.begin(), lattice.positions.end(), rng);  // index != place
        expectExactLists(lattice, 9);
        expectExactLists(lattice, 40);
    }
    // Outliers at graded distances from a sampled sphere (cells of about 0.06): each is
    // decided by a block of 5, 9, 17 or 33 cells a side, or left for the last path.
    PointCloud graded = test::spherePoints(9000, 1.0, 0.0, 11);
    for (int i = 0; i < 60; ++i) {
        const float out = 1.0f + 0.1f * std::pow(1.08f, static_cast<float>(i));
        const float a = 0.37f * static_cast<float>(i), b = 0.21f * static_cast<float>(i);
        graded.positions.push_back(
            {out * std::cos(a) * std::cos(b), out * std::sin(a) * std::cos(b), out * std::sin(b)});
    }
    expectExactLists(graded, 16);
    // A dense sphere in a sparse volume: the grid leaves thousands of points, which go to
    // the tree.
    PointCloud dense = test::spherePoints(6000, 0.1, 0.0, 9);
    for (int i = 0; i < 6000; ++i)
        dense.positions.push_back({10 * u(rng), 10 * u(rng), 10 * u(rng)});
    expectExactLists(dense, 16);
    PointCloud few;
    few.positions = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}};
    expectExactLists(few, 16);
}

TEST(Normals, CoincidentPointsKeepTheirNeighbours) {
    // Every point twice, as merged scans and some exporters write them: a point's twin is as
    // near as the point itself, and must not take its place at the head of its list.
    const PointCloud once = test::spherePoints(3000, 1.0, 0.0, 5);
    PointCloud twice;
    for (const Vec3f& p : once.positions) {
        twice.positions.push_back(p);
        twice.positions.push_back(p);
    }
    EXPECT_EQ(estimateNormals(twice), 0u);
    std::size_t off = 0;
    for (std::size_t i = 0; i < twice.size(); ++i) {
        const Vec3f &p = twice.positions[i], &n = twice.normals[i];
        off += std::abs(p[0] * n[0] + p[1] * n[1] + p[2] * n[2]) < 0.99f;
    }
    EXPECT_EQ(off, 0u);
}
