// Planar segmentation against a generated scene with known planes.
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/ReconstructVolume.h"
#include "vdbrecon/engine/Segment.h"
#include "vdbrecon/mesh/MeshCheck.h"

namespace vdbrecon {
namespace {

constexpr int kSphere = -2, kOutlier = -3;

// Ground, boxes (4 walls and a roof each), and as clutter a sphere on the ground and uniform
// outliers; exact normals plus noise along them. truth[i]: the plane (0 ground, then 5 per box),
// kSphere or kOutlier.
struct Scene {
    PointCloud cloud;
    std::vector<int> truth;
    int planes = 0;
};

Scene makeScene(double spacing, double noise, std::uint64_t seed, bool clutter = true) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> g(0.0, noise);
    Scene s;
    s.cloud.origin = {5.0e5, 4.2e6, 80.0};
    auto add = [&](double x, double y, double z, double nx, double ny, double nz, int label) {
        const double e = g(rng);
        s.cloud.positions.push_back({float(x + e * nx), float(y + e * ny), float(z + e * nz)});
        s.cloud.normals.push_back({float(nx), float(ny), float(nz)});
        s.truth.push_back(label);
    };
    const double density = 1.0 / (spacing * spacing);
    struct Box {
        double x, y, w, d, h;
    };
    const Box boxes[] = {{5, 5, 8, 6, 6}, {20, 4, 5, 5, 12}, {8, 22, 12, 7, 4}, {26, 24, 6, 9, 9}};
    auto inBox = [&](double x, double y) {
        for (const Box& b : boxes) {
            if (x >= b.x && x <= b.x + b.w && y >= b.y && y <= b.y + b.d) return true;
        }
        return false;
    };
    // Ground 40 x 40, minus the boxes' footprints and the sphere's contact point region.
    const auto groundPoints = static_cast<std::size_t>(1600 * density);
    for (std::size_t i = 0; i < groundPoints; ++i) {
        const double x = 40 * u(rng), y = 40 * u(rng);
        if (!inBox(x, y)) add(x, y, 0, 0, 0, 1, 0);
    }
    s.planes = 1;
    for (const Box& b : boxes) {
        // Walls: -x, +x, -y, +y; then the roof.
        const double wallsArea[4] = {b.d * b.h, b.d * b.h, b.w * b.h, b.w * b.h};
        for (int w = 0; w < 4; ++w) {
            const auto count = static_cast<std::size_t>(wallsArea[w] * density);
            for (std::size_t i = 0; i < count; ++i) {
                const double t = u(rng), z = b.h * u(rng);
                if (w < 2) {
                    add(w == 0 ? b.x : b.x + b.w, b.y + t * b.d, z, w == 0 ? -1 : 1, 0, 0,
                        s.planes + w);
                } else {
                    add(b.x + t * b.w, w == 2 ? b.y : b.y + b.d, z, 0, w == 2 ? -1 : 1, 0,
                        s.planes + w);
                }
            }
        }
        const auto roof = static_cast<std::size_t>(b.w * b.d * density);
        for (std::size_t i = 0; i < roof; ++i)
            add(b.x + b.w * u(rng), b.y + b.d * u(rng), b.h, 0, 0, 1, s.planes + 4);
        s.planes += 5;
    }
    // A sphere of radius 2 resting on the ground.
    const double r = 2.0, cx = 32, cy = 8;
    const auto spherePoints =
        clutter ? static_cast<std::size_t>(4 * std::numbers::pi * r * r * density) : 0;
    for (std::size_t i = 0; i < spherePoints; ++i) {
        const double z = 2 * u(rng) - 1, a = 2 * std::numbers::pi * u(rng),
                     q = std::sqrt(1 - z * z);
        add(cx + r * q * std::cos(a), cy + r * q * std::sin(a), r + r * z, q * std::cos(a),
            q * std::sin(a), z, kSphere);
    }
    // Outliers: 0.5 % of the points, anywhere in the scene's box, random normals.
    const std::size_t outliers = clutter ? s.cloud.size() / 200 : 0;
    for (std::size_t i = 0; i < outliers; ++i) {
        const double z = 2 * u(rng) - 1, a = 2 * std::numbers::pi * u(rng),
                     q = std::sqrt(1 - z * z);
        add(40 * u(rng), 40 * u(rng), 14 * u(rng), q * std::cos(a), q * std::sin(a), z, kOutlier);
    }
    return s;
}

TEST(Segment, EveryPlaneOfTheSceneIsOneClusterAndTheRestStaysUnclustered) {
    const Scene scene = makeScene(0.1, 0.005, 21);
    const Segmentation seg = segmentPlanes(scene.cloud);
    ASSERT_EQ(seg.labels.size(), scene.cloud.size());
    // Per true plane: the cluster holding most of its points.
    std::map<std::pair<int, int>, std::size_t> overlap;  // (plane, cluster) -> points
    std::map<int, std::size_t> planeSize, clusterSize;
    std::size_t sphereClustered = 0, sphereTotal = 0, outlierClustered = 0, outlierTotal = 0;
    for (std::size_t i = 0; i < seg.labels.size(); ++i) {
        const int t = scene.truth[i], c = seg.labels[i];
        if (c >= 0) ++clusterSize[c];
        if (t == kSphere) {
            ++sphereTotal;
            sphereClustered += c >= 0;
        } else if (t == kOutlier) {
            ++outlierTotal;
            outlierClustered += c >= 0;
        } else {
            ++planeSize[t];
            if (c >= 0) ++overlap[{t, c}];
        }
    }
    std::map<int, int> clusterOfPlane;
    for (int p = 0; p < scene.planes; ++p) {
        std::size_t best = 0;
        int pick = -1;
        for (const auto& [key, count] : overlap) {
            if (key.first == p && count > best) {
                best = count;
                pick = key.second;
            }
        }
        ASSERT_GE(pick, 1) << "plane " << p << " has no cluster";
        const double recall = double(best) / double(planeSize[p]);
        const double precision = double(best) / double(clusterSize[pick]);
        EXPECT_GE(recall, 0.98) << "plane " << p;
        EXPECT_GE(precision, 0.98) << "plane " << p;
        clusterOfPlane[p] = pick;
    }
    // Exactly one cluster per plane: no two planes share one, and no cluster is left over
    // beyond the planes.
    std::map<int, int> planesOfCluster;
    for (const auto& [p, c] : clusterOfPlane) ++planesOfCluster[c];
    for (const auto& [c, n] : planesOfCluster) EXPECT_EQ(n, 1) << "cluster " << c;
    EXPECT_EQ(seg.clusters.size(), static_cast<std::size_t>(scene.planes));
    EXPECT_LE(double(sphereClustered) / double(sphereTotal), 0.02);
    EXPECT_LE(double(outlierClustered) / double(outlierTotal), 0.02);
    // Clusters carry their plane: the ground's is z = 80 in world coordinates, facing up.
    const PlaneCluster& ground = seg.clusters[static_cast<std::size_t>(clusterOfPlane[0] - 1)];
    EXPECT_EQ(ground.id, clusterOfPlane[0]);
    EXPECT_NEAR(ground.normal[2], 1.0, 1e-4);
    // (The offset itself is large and tilts with the normal: check a point of the plane.)
    const Vec3d onGround{5.0e5 + 20, 4.2e6 + 20, 80.0};
    EXPECT_NEAR(ground.normal[0] * onGround[0] + ground.normal[1] * onGround[1] +
                    ground.normal[2] * onGround[2],
                ground.offset, 1e-3);
    EXPECT_NEAR(ground.centroid[2], 80.0, 1e-3);
    EXPECT_LE(ground.rms, 0.01);
    // Ids are by size: the ground, the largest plane, is cluster 1.
    EXPECT_EQ(clusterOfPlane[0], 1);
}

TEST(Segment, PerClusterMeshesMeetWhereTheirPlanesDo) {
    // Walls meet roofs and the ground: the union of the per-cluster meshes must cover the
    // single-grid mesh of the same points to within a voxel. Each cluster's sheet runs on past
    // its data's edge by up to the band, so the sheets cross where their planes meet, and the
    // single grid keeps box edges and corners sharp (measured: 0.45 voxel at most; 1.36 when
    // it averaged the planes at a crease). The clutter is left out: a sphere resting on the
    // ground makes a fillet with it in the single grid, up to the band away from both.
    const Scene scene = makeScene(0.15, 0.005, 24, false);
    ReconstructSettings single;
    single.voxelSize = 0.15;
    Report report;
    const Reconstruction whole = reconstructCloud(scene.cloud, single, report);
    ReconstructSettings parts = single;
    parts.segment = true;
    const Reconstruction split = reconstructCloud(scene.cloud, parts, report);
    // One grid per plane of the scene, named and carrying its plane; triangles carry their
    // cluster id.
    ASSERT_EQ(split.grids.size(), static_cast<std::size_t>(scene.planes));
    EXPECT_EQ(split.grids.front()->getName(), "segment_0001");
    EXPECT_EQ(split.grids.front()->metaValue<std::int32_t>("segment_id"), 1);
    EXPECT_NEAR(split.grids.front()->metaValue<openvdb::Vec3d>("plane_normal")[2], 1.0, 1e-3);
    ASSERT_EQ(split.mesh.segments.size(), split.mesh.triangleCount());
    EXPECT_EQ(*std::min_element(split.mesh.segments.begin(), split.mesh.segments.end()), 1);
    EXPECT_EQ(*std::max_element(split.mesh.segments.begin(), split.mesh.segments.end()),
              scene.planes);
    const MeshDistance d = compareMeshes(whole.mesh, split.mesh, single.voxelSize);
    EXPECT_GE(d.precision, 0.999);
    EXPECT_LE(d.meshToReference, 0.6 * single.voxelSize);
}

TEST(Segment, TheResidualGetsItsOwnGrid) {
    const Scene scene = makeScene(0.25, 0.005, 25);
    ReconstructSettings s;
    s.voxelSize = 0.25;
    s.segment = true;
    Report report;
    const Reconstruction r = reconstructCloud(scene.cloud, s, report);
    ASSERT_EQ(r.grids.back()->getName(), "residual");
    EXPECT_EQ(r.grids.back()->metaValue<std::int32_t>("segment_id"), -1);
    EXPECT_EQ(r.grids.back()->metaValue<std::int64_t>("point_count"), report.count("unclustered"));
    EXPECT_EQ(*std::min_element(r.mesh.segments.begin(), r.mesh.segments.end()), -1);
    EXPECT_EQ(report.count("grids"), report.count("clusters") + 1);
}

TEST(Segment, LabelsDoNotDependOnThreads) {
    const Scene scene = makeScene(0.2, 0.01, 22);
    SegmentSettings serial;
    serial.threaded = false;
    const Segmentation a = segmentPlanes(scene.cloud, serial);
    Segmentation b;
    tbb::task_arena(2).execute([&] { b = segmentPlanes(scene.cloud); });
    EXPECT_EQ(a.labels, b.labels);
    ASSERT_EQ(a.clusters.size(), b.clusters.size());
    for (std::size_t i = 0; i < a.clusters.size(); ++i)
        EXPECT_EQ(a.clusters[i].normal, b.clusters[i].normal);
}

TEST(Segment, ASphereAloneHasNoPlanes) {
    // Curved everywhere: every normal group is a cap whose normals turn with position.
    Scene s;
    std::mt19937_64 rng(23);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < 60'000; ++i) {
        const double z = 2 * u(rng) - 1, a = 2 * std::numbers::pi * u(rng),
                     q = std::sqrt(1 - z * z);
        s.cloud.positions.push_back(
            {float(5 * q * std::cos(a)), float(5 * q * std::sin(a)), float(5 * z)});
        s.cloud.normals.push_back({float(q * std::cos(a)), float(q * std::sin(a)), float(z)});
    }
    const Segmentation seg = segmentPlanes(s.cloud);
    EXPECT_EQ(seg.clusters.size(), 0u);
    EXPECT_EQ(seg.unclustered, s.cloud.size());
}

TEST(Segment, BadSettingsAndMissingNormalsAreInputErrors) {
    PointCloud c;
    c.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    EXPECT_THROW(segmentPlanes(c), InputError);
    c.normals.assign(3, {0, 0, 1});
    SegmentSettings s;
    s.angleDegrees = 0;
    EXPECT_THROW(segmentPlanes(c, s), InputError);
    s = {};
    s.minPoints = 2;
    EXPECT_THROW(segmentPlanes(c, s), InputError);
    EXPECT_EQ(segmentPlanes(c).unclustered, 3u);  // too few points for any cluster
}

}  // namespace
}  // namespace vdbrecon
