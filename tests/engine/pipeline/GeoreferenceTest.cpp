// Georeferenced coordinates keep millimetres through the local frame and every writer.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <string>

#include "../io/ReadAll.h"
#include "MeshCompare.h"
#include "TestData.h"
#include "vdbrecon/base/LocalFrame.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/engine/Reconstruct.h"
#include "vdbrecon/engine/ReconstructVolume.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/VdbIo.h"

using namespace vdbrecon;

namespace {

double worstError(const PointCloud& cloud, const std::vector<test::TestPoint>& pts) {
    double worst = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
        const Vec3d w = cloud.world(i);
        for (int a = 0; a < 3; ++a) worst = std::max(worst, std::abs(w[a] - pts[i].position[a]));
    }
    return worst;
}

}  // namespace

TEST(Georeference, UtmCoordinatesKeepMillimetresThroughEveryFormat) {
    test::TempDir dir;
    const Vec3d utm{6.3e5, 4.9e6, 2.3e3};
    const auto pts = test::randomPoints(4000, 21, utm, 800.0);
    test::PlyOptions ply;
    ply.doubleCoordinates = true;
    test::writePly(dir / "geo.ply", pts, ply);
    test::writeText(dir / "geo.xyz", pts);
    test::LasOptions las;
    las.offset = {630000, 4900000, 2000};
    test::writeLas(dir / "geo.las", pts, las);
    for (const char* name : {"geo.ply", "geo.xyz", "geo.las"}) {
        Report report;
        const PointCloud cloud = readPointCloud(dir / name, {}, report);
        ASSERT_EQ(cloud.size(), pts.size()) << name;
        EXPECT_FALSE(isZeroOrigin(cloud.origin)) << name;
        EXPECT_LT(cloud.maxLocalMagnitude(), kFloatSafeMagnitude) << name;
        // Float offsets up to 800 m round by at most 3e-5 m; LAS also quantizes to its 1 mm
        // scale (at most 0.5 mm).
        const double bound = std::string(name) == "geo.las" ? 0.5e-3 + 1e-4 : 1e-4;
        EXPECT_LT(worstError(cloud, pts), bound) << name;

        // And back out through the PLY writer (double coordinates) and in again.
        writePointCloudPly(cloud, dir / "again.ply");
        const PointCloud again = readPointCloud(dir / "again.ply", {}, report);
        EXPECT_LT(worstError(again, pts), bound) << name;
        EXPECT_TRUE(report.warnings().empty()) << name;
    }
}

TEST(Georeference, NaiveFloatStorageWouldFailTheSameBound) {
    // The local frame is what makes the bound hold: float at 4.9e6 has a 0.5 m spacing.
    const double y = 4.9e6 + 0.123;
    EXPECT_GT(std::abs(static_cast<double>(static_cast<float>(y)) - y), 1e-3);
}

TEST(Georeference, CloudsBeyondTheFloatRangeAreWarnedAbout) {
    test::TempDir dir;
    auto pts = test::randomPoints(10, 22, {0, 0, 0}, 1.0);
    pts[5].position = {20000.0, 0.0, 0.0};  // 20 km from the first point
    test::writeText(dir / "wide.xyz", pts);
    Report report;
    readPointCloud(dir / "wide.xyz", {}, report);
    ASSERT_EQ(report.warnings().size(), 1u);
    EXPECT_NE(report.warnings()[0].find("precision"), std::string::npos);
}

// The lattice is anchored to world coordinates (latticeAnchor), not to the origin a reader
// picks: a sphere at a UTM offset, read from a file (whose origin is its first point rounded
// down to whole metres, which the voxel does not divide), gives the mesh of the same cloud
// with its origin set at the offset; and two halves of it, read from two files, get grids on
// one lattice.
TEST(Georeference, FilesOfOneSurveyShareTheWorldLatticeWhateverTheirOrigin) {
    test::TempDir dir;
    const Vec3d utm{630000.0, 4900000.0, 2300.0};
    const double voxel = 0.6;
    std::mt19937_64 rng(19);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    PointCloud direct;
    direct.origin = utm;
    std::vector<test::TestPoint> pts = test::randomPoints(30'000, 19);
    for (test::TestPoint& p : pts) {
        const double z = 2 * u(rng) - 1, a = 2 * std::numbers::pi * u(rng);
        const double s = std::sqrt(1 - z * z);
        const Vec3d d{s * std::cos(a), s * std::sin(a), z};
        const Vec3f local{float(13.7 + 20.0 * d[0]), float(-7.2 + 20.0 * d[1]),
                          float(5.3 + 20.0 * d[2])};
        direct.positions.push_back(local);
        p.normal = {float(d[0]), float(d[1]), float(d[2])};
        direct.normals.push_back(p.normal);
        for (int k = 0; k < 3; ++k) p.position[k] = utm[k] + double(local[k]);
    }
    test::PlyOptions ply;
    ply.doubleCoordinates = true;
    test::writePly(dir / "sphere.ply", pts, ply);
    ReconstructSettings s;
    s.voxelSize = voxel;
    ReconstructOutputs out;
    out.mesh = dir / "sphere_mesh.ply";
    Report report;
    reconstructToFiles(dir / "sphere.ply", s, out, report);
    const PointCloud read = readPointCloud(dir / "sphere.ply", {}, report);
    ASSERT_NE(read.origin, utm);  // the file's own origin
    ASSERT_NE(std::fmod(read.origin[1] - utm[1], voxel), 0.0);
    const TriangleMesh a = reconstructCloud(direct, s, report).mesh;
    const TriangleMesh b = readMesh(out.mesh);
    ASSERT_GT(a.triangleCount(), 10'000u);
    ASSERT_EQ(a.vertexCount(), b.vertexCount());
    ASSERT_EQ(a.triangles, b.triangles);
    double worst = 0;
    for (std::size_t i = 0; i < a.vertexCount(); ++i) {
        for (int k = 0; k < 3; ++k)
            worst = std::max(worst, std::abs(b.world(i)[k] - a.world(i)[k]));
    }
    EXPECT_LT(worst, 1e-3);
    // Two halves in two files: each grid's index (0, 0, 0) lies on the world lattice.
    std::vector<test::TestPoint> west, east;
    for (const test::TestPoint& p : pts) (p.position[0] < utm[0] + 13.7 ? west : east).push_back(p);
    test::writePly(dir / "west.ply", west, ply);
    test::writePly(dir / "east.ply", east, ply);
    for (const char* side : {"west", "east"}) {
        ReconstructOutputs vdb;
        vdb.vdb = dir / (std::string(side) + ".vdb");
        Report r;
        reconstructToFiles(dir / (std::string(side) + ".ply"), s, vdb, r);
        const openvdb::GridPtrVec grids = readVdbFile(vdb.vdb);
        ASSERT_EQ(grids.size(), 1u);
        const openvdb::Vec3d zero = grids[0]->indexToWorld(openvdb::Vec3d(0.0));
        for (int k = 0; k < 3; ++k)
            EXPECT_NEAR(std::remainder(zero[k], voxel), 0.0, 1e-6) << side << " axis " << k;
    }
}
