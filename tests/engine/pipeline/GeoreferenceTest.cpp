// Georeferenced coordinates keep millimetres through the local frame and every writer.
#include <gtest/gtest.h>

#include <cmath>

#include "../io/ReadAll.h"
#include "TestData.h"
#include "vdbrecon/base/LocalFrame.h"
#include "vdbrecon/engine/PointCloudIo.h"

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
