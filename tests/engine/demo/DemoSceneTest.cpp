#include "vdbrecon/engine/DemoScene.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/PointCloudIo.h"

using namespace vdbrecon;

TEST(DemoScene, SameSeedSamePointsOtherSeedOtherPoints) {
    DemoSceneSettings s;
    s.pointCount = 5000;
    const PointCloud a = generateDemoScene(s), b = generateDemoScene(s);
    EXPECT_EQ(a.positions, b.positions);
    s.seed = 2;
    EXPECT_NE(generateDemoScene(s).positions, a.positions);
}

TEST(DemoScene, PointsLieOnTheirLabelledSurfacesWithUnitNormals) {
    DemoSceneSettings s;
    s.pointCount = 20000;
    s.noise = 0.0;
    const PointCloud c = generateDemoScene(s);
    ASSERT_EQ(c.size(), 20000u);
    ASSERT_TRUE(c.consistent());
    EXPECT_EQ(c.origin, s.origin);
    int sphere = 0, ground = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        const Vec3f& p = c.positions[i];
        const Vec3f& n = c.normals[i];
        EXPECT_NEAR(n[0] * n[0] + n[1] * n[1] + n[2] * n[2], 1.0f, 1e-5f);
        if (c.labels[i] == 5) {
            ++sphere;
            const double r = std::hypot(p[0] - 45.0, p[1] - 42.0, p[2] - 4.0);
            EXPECT_NEAR(r, 4.0, 1e-4);
        } else if (c.labels[i] == 0) {
            ++ground;
            EXPECT_EQ(p[2], 0.0f);
        }
        for (int a = 0; a < 2; ++a) {
            EXPECT_GE(p[a], 0.0f);
            EXPECT_LE(p[a], 60.0f);
        }
    }
    // Areas: visible ground 2,780 m², roofs 820, walls 3,624, sphere 201; 7,425 m² in all.
    EXPECT_NEAR(sphere / 20000.0, 201.06 / 7425.06, 0.004);
    EXPECT_NEAR(ground / 20000.0, 2780.0 / 7425.06, 0.012);
}

namespace vdbrecon {
namespace {

TEST(DemoCity, StreamsBlocksOnAGridWithExactlyThePointsAsked) {
    test::TempDir dir;
    DemoCitySettings s;
    s.pointCount = 90'001;
    s.pointsPerBlock = 20'000;  // 5 blocks on a 3 x 3 grid
    EXPECT_EQ(writeDemoCity(dir / "a.ply", s), 5u);
    std::uint64_t calls = 0;
    writeDemoCity(dir / "b.ply", s, [&](std::uint64_t done, std::uint64_t all) {
        EXPECT_EQ(done, ++calls);
        EXPECT_EQ(all, 5u);
    });
    EXPECT_EQ(calls, 5u);
    EXPECT_EQ(test::readBytes(dir / "a.ply"), test::readBytes(dir / "b.ply"));  // deterministic
    Report report;
    const PointCloud c = readPointCloud(dir / "a.ply", {}, report);
    ASSERT_EQ(c.size(), 90'001u);
    const BBoxd box = c.bounds();
    EXPECT_NEAR(box.min[0], 632000.0, 0.1);
    EXPECT_NEAR(box.max[0], 632180.0, 0.1);   // three blocks along x
    EXPECT_NEAR(box.max[1], 4908120.0, 0.1);  // two rows
    // The header states the points' exact world bounds (so tiled runs need not scan).
    auto reader = openPointReader(dir / "a.ply");
    ASSERT_TRUE(reader->info().declaredBounds.has_value());
    BBoxd exact;
    PointBatch batch;
    while (reader->read(batch, 4096) > 0) {
        for (const Vec3d& p : batch.positions) exact.expand(p);
    }
    EXPECT_EQ(reader->info().declaredBounds->min, exact.min);
    EXPECT_EQ(reader->info().declaredBounds->max, exact.max);
    // Ground points face up in every block, mirrored ones included.
    for (std::size_t i = 0; i < c.size(); ++i) {
        if (c.labels[i] == 0) {
            ASSERT_GT(c.normals[i][2], 0.99f) << i;
        }
    }
    s.pointsPerBlock = 0;
    EXPECT_THROW(writeDemoCity(dir / "c.ply", s), InputError);
    EXPECT_FALSE(std::filesystem::exists(dir / "c.ply"));
}

}  // namespace
}  // namespace vdbrecon
