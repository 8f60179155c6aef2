#include "vdbrecon/engine/DemoScene.h"

#include <gtest/gtest.h>

#include <cmath>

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
