// The readers on files that other tools wrote (tests/data: Open3D's writers, PDAL, PCL), each
// checked against what is known independently of vdbrecon: the formulas the Open3D files were
// made from (tests/data/open3d/make_files.py), and the point counts and header bounds of
// PDAL's and PCL's published test files (their licences lie beside them).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "ReadAll.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"

using namespace vdbrecon;

namespace {

const std::filesystem::path kData = VDBRECON_TEST_DATA;

// make_files.py's lattice: point i, its normal, its colour.
Vec3d latticePoint(int i) {
    return {10 + 0.5 * (i % 4), 20 + 0.25 * (i / 4 % 4), 30 + 0.125 * (i / 16)};
}
Vec3f latticeNormal(int i) {
    static const Vec3f kAxes[6] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                   {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
    return kAxes[i % 6];
}
Rgb8 latticeColor(int i) {
    return {static_cast<std::uint8_t>((i * 4) % 256), static_cast<std::uint8_t>(255 - i * 3),
            static_cast<std::uint8_t>((i * 7) % 256)};
}

}  // namespace

TEST(OtherTools, Open3dPointFilesReadValueForValue) {
    struct File {
        const char* name;
        bool normals, colors;
    };
    for (const File& f :
         {File{"lattice_binary.ply", true, true}, File{"lattice_ascii.ply", true, true},
          File{"lattice_ascii.pcd", true, true}, File{"lattice_binary.pcd", true, true},
          File{"lattice_compressed.pcd", true, true}, File{"lattice.xyz", false, false},
          File{"lattice.xyzn", true, false}, File{"lattice.pts", false, true}}) {
        SCOPED_TRACE(f.name);
        const auto r = test::readAll(kData / "open3d" / f.name);
        ASSERT_EQ(r.points.size(), 64u);
        ASSERT_EQ(r.points.normals.size(), f.normals ? 64u : 0u);
        ASSERT_EQ(r.points.colors.size(), f.colors ? 64u : 0u);
        for (int i = 0; i < 64; ++i) {
            EXPECT_EQ(r.points.positions[i], latticePoint(i)) << i;
            if (f.normals) {
                EXPECT_EQ(r.points.normals[i], latticeNormal(i)) << i;
            }
            if (f.colors) {
                EXPECT_EQ(r.points.colors[i], latticeColor(i)) << i;
            }
        }
    }
}

TEST(OtherTools, Open3dMeshFilesAreTheClosedOutwardUnitCube) {
    for (const char* name : {"cube_binary.ply", "cube_ascii.ply", "cube.obj", "cube.stl"}) {
        SCOPED_TRACE(name);
        const TriangleMesh m = readMesh(kData / "open3d" / name);
        ASSERT_EQ(m.vertexCount(), 8u);
        ASSERT_EQ(m.triangleCount(), 12u);
        for (std::size_t v = 0; v < 8; ++v) {
            const Vec3d p = m.world(v);
            for (int a = 0; a < 3; ++a) EXPECT_TRUE(p[a] == 0.0 || p[a] == 1.0) << v;
        }
        const MeshCheck c = checkMesh(m);
        EXPECT_TRUE(c.closed() && c.manifold() && c.oriented());
        EXPECT_EQ(c.eulerCharacteristic, 2);
        // Counter-clockwise seen from outside: the divergence theorem gives +1.
        double volume = 0;
        for (const auto& t : m.triangles) {
            const Vec3d a = m.world(t[0]), b = m.world(t[1]), c3 = m.world(t[2]);
            volume += (a[0] * (b[1] * c3[2] - b[2] * c3[1]) - a[1] * (b[0] * c3[2] - b[2] * c3[0]) +
                       a[2] * (b[0] * c3[1] - b[1] * c3[0])) /
                      6.0;
        }
        EXPECT_NEAR(volume, 1.0, 1e-12);
    }
}

TEST(OtherTools, PdalLasHasItsPublishedCountAndItsHeaderBounds) {
    // PDAL 2.7.1 wrote the header's bounds from the points: the points must reach them.
    const auto r = test::readAll(kData / "pdal" / "4_6_crop.las");
    ASSERT_EQ(r.points.size(), 23'875u);
    ASSERT_TRUE(r.info.declaredBounds.has_value());
    const BBoxd& header = *r.info.declaredBounds;
    BBoxd data;
    for (const Vec3d& p : r.points.positions) data.expand(p);
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(data.min[a], header.min[a], 0.005) << a;  // half the 0.01 scale
        EXPECT_NEAR(data.max[a], header.max[a], 0.005) << a;
    }
    EXPECT_EQ(r.points.colors.size(), r.points.size());
    EXPECT_EQ(r.points.classifications.size(), r.points.size());
}

TEST(OtherTools, PclKinectScanSkipsItsNoReturnPixels) {
    // 640 x 480 pixels, of which 254,456 hold a return (the data's published count).
    const auto r = test::readAll(kData / "pcl" / "office1.pcd");
    EXPECT_EQ(r.info.declaredPoints, 307'200u);
    EXPECT_EQ(r.points.size(), 254'456u);
    EXPECT_EQ(r.skippedNoReturn, 307'200u - 254'456u);
    ASSERT_TRUE(r.info.sensorOrigin.has_value());
    EXPECT_EQ(*r.info.sensorOrigin, (Vec3d{0, 0, 0}));
    for (const Vec3d& p : r.points.positions) {
        ASSERT_TRUE(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]));
        ASSERT_GT(p[2], 0.0);  // in front of the camera
    }
}
