// Oriented points to level set to mesh: accuracy, topology, sheets, offsets, an oracle,
// determinism.
#include "vdbrecon/engine/ReconstructVolume.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>

#include "TestData.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/Normals.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/Error.h"
#include "vdbrecon/volume/Splat.h"

using namespace vdbrecon;

namespace {

// Uniform samples on a sphere of radius r around the origin with exact outward normals and
// optional Gaussian noise along the normal.
PointCloud spherePoints(std::size_t n, double r, double noise, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> g(0.0, 1.0);
    PointCloud c;
    for (std::size_t i = 0; i < n; ++i) {
        const double z = 2 * u(rng) - 1, a = 2 * std::numbers::pi * u(rng);
        const double s = std::sqrt(1 - z * z);
        const Vec3d d{s * std::cos(a), s * std::sin(a), z};
        const double rr = r + noise * g(rng);
        c.positions.push_back({float(rr * d[0]), float(rr * d[1]), float(rr * d[2])});
        c.normals.push_back({float(d[0]), float(d[1]), float(d[2])});
    }
    return c;
}

struct SphereError {
    double mean = 0, worst = 0;
};
SphereError sphereError(const TriangleMesh& m, double r, const Vec3d& center = {0, 0, 0}) {
    SphereError e;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        const double d = std::abs(std::hypot(w[0] - center[0], w[1] - center[1], w[2] - center[2]) - r);
        e.mean += d;
        e.worst = std::max(e.worst, d);
    }
    e.mean /= static_cast<double>(std::max<std::size_t>(1, m.vertexCount()));
    return e;
}

ReconstructSettings voxel(double v) {
    ReconstructSettings s;
    s.voxelSize = v;
    return s;
}

}  // namespace

namespace {

// Fraction of normals agreeing in sign with the reference normals.
double agreement(const PointCloud& c, const PointCloud& ref) {
    std::size_t same = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        const Vec3f &a = c.normals[i], &b = ref.normals[i];
        same += a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > 0;
    }
    return static_cast<double>(same) / static_cast<double>(c.size());
}

PointCloud torusPoints(std::size_t n, double major, double minor, std::uint64_t seed) {
    // Area-uniform: accept the tube angle with probability (R + r cos v) / (R + r).
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    PointCloud c;
    while (c.size() < n) {
        const double a = 2 * std::numbers::pi * u(rng), v = 2 * std::numbers::pi * u(rng);
        if (u(rng) * (major + minor) > major + minor * std::cos(v)) continue;
        const double ring = major + minor * std::cos(v);
        c.positions.push_back({float(ring * std::cos(a)), float(ring * std::sin(a)), float(minor * std::sin(v))});
        c.normals.push_back({float(std::cos(v) * std::cos(a)), float(std::cos(v) * std::sin(a)), float(std::sin(v))});
    }
    return c;
}

}  // namespace

TEST(Reconstruct, SphereSamplesGiveOneClosedAccurateSurface) {
    Report report;
    const Reconstruction r = reconstructCloud(spherePoints(200'000, 1.0, 0.0, 1), voxel(0.01), report);
    const MeshCheck c = checkMesh(r.mesh);
    EXPECT_TRUE(c.closed() && c.manifold() && c.oriented());
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 2);
    const SphereError e = sphereError(r.mesh, 1.0);
    EXPECT_LE(e.mean, 0.05 * 0.01);
    EXPECT_LE(e.worst, 0.3 * 0.01);
    EXPECT_EQ(r.grid->getGridClass(), openvdb::GRID_LEVEL_SET);
}

TEST(Reconstruct, NoisySphereStaysWithinAThirdOfAVoxel) {
    Report report;
    const TriangleMesh m = reconstructMesh(spherePoints(200'000, 1.0, 0.005, 2), voxel(0.01), report);
    EXPECT_TRUE(checkMesh(m).closed());
    EXPECT_LE(sphereError(m, 1.0).mean, 0.3 * 0.01);
}

TEST(Reconstruct, OpenSheetIsOneSheetEndingAtTheDataEdge) {
    // A 1 x 1 plane patch: one sheet (Euler characteristic 1, a disc), no second wall, no
    // face farther than the band from the data.
    PointCloud c;
    for (int i = 0; i <= 200; ++i) {
        for (int j = 0; j <= 200; ++j) {
            c.positions.push_back({i * 0.005f, j * 0.005f, 0.0f});
            c.normals.push_back({0, 0, 1});
        }
    }
    Report report;
    const TriangleMesh m = reconstructMesh(c, voxel(0.01), report);
    const MeshCheck k = checkMesh(m);
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 1);
    EXPECT_TRUE(k.manifold() && k.oriented());
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        EXPECT_NEAR(w[2], 0.0, 1e-5);
        EXPECT_GE(w[0], -0.03 - 1e-6);
        EXPECT_LE(w[0], 1.03 + 1e-6);
    }
    // The sheet covers the data and runs on past its edge by less than the band.
    EXPECT_GE(k.area, 1.0);
    EXPECT_LE(k.area, (1.0 + 2 * 0.03) * (1.0 + 2 * 0.03));
}

TEST(Reconstruct, HalfSphereIsOneSheetEndingAtItsRim) {
    // The upper half of a unit sphere, exact outward normals: one open sheet (a disc, χ = 1),
    // no inner wall, and no face farther than the band from the data. The distance to the
    // data is the distance to the analytic half sphere (the samples are denser than a voxel).
    PointCloud c = spherePoints(120'000, 1.0, 0.0, 13);
    PointCloud upper;
    for (std::size_t i = 0; i < c.size(); ++i) {
        if (c.positions[i][2] < 0) continue;
        upper.positions.push_back(c.positions[i]);
        upper.normals.push_back(c.normals[i]);
    }
    const double h = 0.01, W = 3 * h;
    Report report;
    const TriangleMesh m = reconstructMesh(upper, voxel(h), report);
    const MeshCheck k = checkMesh(m);
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 1);
    EXPECT_TRUE(k.manifold() && k.oriented());
    EXPECT_GT(k.boundaryEdges, 0u);
    double worst = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d v = m.world(i);
        const double rho = std::hypot(v[0], v[1]);
        const double d = v[2] >= 0 ? std::abs(std::hypot(rho, v[2]) - 1.0) : std::hypot(rho - 1.0, v[2]);
        worst = std::max(worst, d);
        // Above the rim's band the sheet is the sphere itself: a second wall would sit about
        // a band inside it.
        if (v[2] > W + h) {
            ASSERT_NEAR(std::hypot(rho, v[2]), 1.0, 0.3 * h) << i;
        }
    }
    EXPECT_LE(worst, W + 0.5 * h);
    // The boundary follows the data's edge: every boundary vertex lies within a band of the rim.
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
    for (const auto& t : m.triangles) {
        for (int e = 0; e < 3; ++e) ++edges[std::minmax(t[e], t[(e + 1) % 3])];
    }
    for (const auto& [e, count] : edges) {
        if (count != 1) continue;
        const Vec3d v = m.world(e.first);
        EXPECT_LE(std::hypot(std::hypot(v[0], v[1]) - 1.0, v[2]), W + 0.5 * h);
    }
}

TEST(Reconstruct, TorusIsOneClosedSurfaceOfGenusOne) {
    const double major = 1.0, minor = 0.35, h = 0.01;
    const PointCloud c = torusPoints(200'000, major, minor, 14);
    Report report;
    const TriangleMesh m = reconstructMesh(c, voxel(h), report);
    const MeshCheck k = checkMesh(m);
    EXPECT_TRUE(k.closed() && k.manifold() && k.oriented());
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 0);
    double mean = 0, worst = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d v = m.world(i);
        const double d = std::abs(std::hypot(std::hypot(v[0], v[1]) - major, v[2]) - minor);
        mean += d;
        worst = std::max(worst, d);
    }
    mean /= static_cast<double>(m.vertexCount());
    EXPECT_LE(mean, 0.05 * h);
    EXPECT_LE(worst, 0.3 * h);
}

TEST(Reconstruct, FillHolesClosesAPolarHoleOfTwelveVoxels) {
    // A unit sphere without its polar cap: a hole 12 voxels across.
    const double h = 0.01;
    const PointCloud all = spherePoints(150'000, 1.0, 0.0, 15);
    PointCloud holed;
    for (std::size_t i = 0; i < all.size(); ++i) {
        const Vec3f& p = all.positions[i];
        if (p[2] > 0 && std::hypot(p[0], p[1]) < 6 * h) continue;
        holed.positions.push_back(p);
        holed.normals.push_back(all.normals[i]);
    }
    Report report;
    const MeshCheck open = checkMesh(reconstructMesh(holed, voxel(h), report));
    EXPECT_GT(open.boundaryEdges, 0u);
    ReconstructSettings fill = voxel(h);
    fill.fillHolesVoxels = 12;
    const TriangleMesh m = reconstructMesh(holed, fill, report);
    const MeshCheck k = checkMesh(m);
    EXPECT_TRUE(k.closed() && k.manifold() && k.oriented());
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 2);
    // The patch follows the sphere; the rest is the fine splat's surface.
    const SphereError e = sphereError(m, 1.0);
    EXPECT_LE(e.worst, 0.5 * h);
    EXPECT_LE(e.mean, 0.05 * h);
    // A smaller setting leaves the hole open.
    fill.fillHolesVoxels = 6;
    EXPECT_GT(checkMesh(reconstructMesh(holed, fill, report)).boundaryEdges, 0u);
}

TEST(Reconstruct, GeoreferencedOffsetGivesTheSameMesh) {
    PointCloud local = spherePoints(50'000, 0.5, 0.0, 3);
    PointCloud geo = local;
    geo.origin = {6.3e5, 4.9e6, 2.3e3};
    Report report;
    const TriangleMesh a = reconstructMesh(local, voxel(0.02), report);
    const TriangleMesh b = reconstructMesh(geo, voxel(0.02), report);
    ASSERT_EQ(a.vertexCount(), b.vertexCount());
    ASSERT_EQ(a.triangles, b.triangles);
    double worst = 0;
    for (std::size_t i = 0; i < a.vertexCount(); ++i) {
        for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(b.world(i)[k] - geo.origin[k] - a.world(i)[k]));
    }
    EXPECT_LT(worst, 1e-3);
}

// The default support (R = W + 1, where activity needs the nearest point) and R = W (where a
// weight alone tells it).
TEST(Splat, EveryVoxelMatchesTheFormulaByBruteForce) {
    const PointCloud c = spherePoints(300, 0.1, 0.002, 4);
    const Vec3d origin{1.5, -2.0, 0.25};
    for (const double radiusVoxels : {0.0, 3.0}) {
        SCOPED_TRACE(radiusVoxels);
        SplatSettings s;
        s.voxelSize = 0.01;
        s.radiusVoxels = radiusVoxels;
        auto grid = splatPoints(c.positions, c.normals, origin, s);
        const double h = 0.01, W = 3 * h, R = (radiusVoxels > 0 ? radiusVoxels : 4.0) * h;
        // Every voxel of the points' bounds widened by the reach: active exactly when a point
        // lies within min(R, W) (up to rounding at the rim), with the formula's value.
        const openvdb::CoordBBox box(openvdb::Coord(-16), openvdb::Coord(16));
        auto acc = grid->getConstAccessor();
        std::size_t checked = 0;
        for (auto ijk = box.begin(); ijk; ++ijk) {
            const double x[3] = {(*ijk).x() * h, (*ijk).y() * h, (*ijk).z() * h};
            double sw = 0, swd = 0, nearest = 1e300;
            for (std::size_t i = 0; i < c.size(); ++i) {
                const double d[3] = {x[0] - c.positions[i][0], x[1] - c.positions[i][1], x[2] - c.positions[i][2]};
                const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                nearest = std::min(nearest, r2);
                if (r2 >= R * R) continue;
                const double w = std::pow(1 - r2 / (R * R), 2);
                sw += w;
                swd += w * (c.normals[i][0] * d[0] + c.normals[i][1] * d[1] + c.normals[i][2] * d[2]);
            }
            const double limit = std::min(R, W);
            if (nearest > (limit + 1e-6) * (limit + 1e-6)) {
                ASSERT_FALSE(acc.isValueOn(*ijk)) << *ijk;
                continue;
            }
            if (nearest < (limit - 1e-6) * (limit - 1e-6)) {
                ASSERT_TRUE(acc.isValueOn(*ijk)) << *ijk;
            }
            if (!acc.isValueOn(*ijk)) continue;
            ASSERT_NEAR(acc.getValue(*ijk), std::clamp(swd / sw, -W, W), 1e-6) << *ijk;
            ++checked;
        }
        EXPECT_GT(checked, 1000u);
        // And the world transform puts index (0, 0, 0) at the origin given.
        EXPECT_EQ(grid->indexToWorld(openvdb::Coord(0)), openvdb::Vec3d(1.5, -2.0, 0.25));
    }
}

TEST(Reconstruct, OneAndTwoThreadsGiveIdenticalGridsAndMeshes) {
    const PointCloud c = spherePoints(60'000, 1.0, 0.003, 5);
    test::TempDir dir;
    Reconstruction a, b;
    Report report;
    tbb::task_arena one(1), two(2);
    one.execute([&] { a = reconstructCloud(c, voxel(0.02), report); });
    two.execute([&] { b = reconstructCloud(c, voxel(0.02), report); });
    writeMesh(a.mesh, dir / "a.ply");
    writeMesh(b.mesh, dir / "b.ply");
    EXPECT_EQ(test::readBytes(dir / "a.ply"), test::readBytes(dir / "b.ply"));
    ASSERT_EQ(a.grid->activeVoxelCount(), b.grid->activeVoxelCount());
    auto acc = b.grid->getConstAccessor();
    for (auto it = a.grid->cbeginValueOn(); it; ++it) {
        ASSERT_TRUE(acc.isValueOn(it.getCoord()));
        ASSERT_EQ(acc.getValue(it.getCoord()), *it);
    }
}

TEST(Reconstruct, MissingNormalsToKeepAndEmptyCloudsAreInputErrors) {
    PointCloud c = spherePoints(100, 1.0, 0.0, 6);
    c.normals.clear();
    Report report;
    ReconstructSettings keep = voxel(0.1);
    keep.orientation = Orientation::Keep;
    EXPECT_THROW(reconstructMesh(c, keep, report), InputError);
    EXPECT_THROW(reconstructMesh(PointCloud{}, voxel(0.1), report), InputError);
    ReconstructSettings sensor = voxel(0.1);
    sensor.orientation = Orientation::Sensor;
    EXPECT_THROW(reconstructMesh(spherePoints(100, 1.0, 0.0, 6), sensor, report), InputError);
}

TEST(Reconstruct, SensorAndUpOrientationFlipNormals) {
    PointCloud c = spherePoints(20'000, 1.0, 0.0, 7);
    for (auto& n : c.normals) n = {-n[0], -n[1], -n[2]};  // all inward
    ReconstructSettings s = voxel(0.03);
    s.orientation = Orientation::Sensor;
    s.sensor = Vec3d{0, 0, 0};  // a sensor inside: normals must face the centre
    Report report;
    reconstructMesh(c, s, report);
    EXPECT_EQ(report.count("normals_flipped"), 0);
    s.sensor = Vec3d{0, 0, 100};
    reconstructMesh(c, s, report);
    EXPECT_GT(report.count("normals_flipped"), 8000);
}

TEST(Reconstruct, SpacingEstimateMatchesAGrid) {
    PointCloud c;
    for (int i = 0; i < 300; ++i) {
        for (int j = 0; j < 300; ++j) c.positions.push_back({i * 0.1f, j * 0.1f, 0.0f});
    }
    EXPECT_NEAR(estimateSpacing(c), 0.1, 0.01);
}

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

TEST(Normals, CollinearNeighbourhoodsAreFlaggedNotGuessed) {
    PointCloud line;
    for (int i = 0; i < 100; ++i) line.positions.push_back({i * 0.1f, 0.0f, 0.0f});
    EXPECT_EQ(estimateNormals(line), 100u);
    for (const Vec3f& n : line.normals) EXPECT_EQ(n, (Vec3f{0, 0, 0}));
}

TEST(Reconstruct, FilesWithoutNormalsGetEstimatedOrientedNormals) {
    // Terrain-like: a gently sloped plane sampled on a grid; estimated normals, oriented up.
    PointCloud c;
    for (int i = 0; i < 150; ++i) {
        for (int j = 0; j < 150; ++j) c.positions.push_back({i * 0.02f, j * 0.02f, 0.1f * i * 0.02f});
    }
    Report report;
    const TriangleMesh m = reconstructMesh(c, voxel(0.02), report);
    EXPECT_EQ(report.count("normals_degenerate"), 0);
    const MeshCheck k = checkMesh(m);
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 1);
    // Normals up: the mesh's vertex normals have positive z.
    std::size_t up = 0;
    for (const Vec3f& n : m.normals) up += n[2] > 0;
    EXPECT_EQ(up, m.normals.size());
}


TEST(Normals, PropagationOrientsSphereAndTorusOutwardEverywhere) {
    for (int shape = 0; shape < 2; ++shape) {
        const PointCloud exact = shape == 0 ? spherePoints(100'000, 1.0, 0.0, 9) : torusPoints(100'000, 1.0, 0.35, 10);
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
    NormalSettings serial;
    serial.threaded = false;
    estimateNormals(one, serial);
    const std::size_t flippedOne = propagateOrientation(one, serial);
    std::size_t flippedTwo = 0;
    tbb::task_arena(2).execute([&] {
        estimateNormals(two);
        flippedTwo = propagateOrientation(two);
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

TEST(Reconstruct, SmoothingReducesNoise) {
    const PointCloud c = spherePoints(100'000, 1.0, 0.01, 11);  // σ = one voxel
    Report report;
    const TriangleMesh rough = reconstructMesh(c, voxel(0.01), report);
    ReconstructSettings smooth = voxel(0.01);
    smooth.smoothSteps = 3;
    const TriangleMesh smoothed = reconstructMesh(c, smooth, report);
    EXPECT_TRUE(checkMesh(smoothed).closed());
    EXPECT_LT(sphereError(smoothed, 1.0).worst, sphereError(rough, 1.0).worst);
    const auto& stages = report.stages();
    EXPECT_TRUE(std::any_of(stages.begin(), stages.end(), [](const Report::Stage& st) { return st.name == "smooth"; }));
}

TEST(Reconstruct, SphereUnionNeedsNoNormalsButGivesTwoWalls) {
    PointCloud c = spherePoints(100'000, 1.0, 0.0, 12);
    c.normals.clear();
    ReconstructSettings s = voxel(0.01);
    s.method = SplatMethod::Spheres;
    s.radiusVoxels = 3.0;
    Report report;
    const TriangleMesh m = reconstructMesh(c, s, report);
    EXPECT_TRUE(checkMesh(m).closed());
    // The shell of spheres has an outer wall about a radius outside the data and an inner
    // one about a radius inside: the double wall the oriented splat avoids.
    std::size_t outer = 0, inner = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        const double r = std::hypot(w[0], w[1], w[2]);
        outer += r > 1.0 + 0.02;
        inner += r < 1.0 - 0.02;
    }
    EXPECT_GT(outer, m.vertexCount() / 3);
    EXPECT_GT(inner, m.vertexCount() / 3);
}
