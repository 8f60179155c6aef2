// Pictures of a sphere against its analytic projection; mesh and level-set views agree;
// PNG and EXR files decode.
#include <gtest/gtest.h>
#include <png.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <half.h>

#include <cmath>
#include <numbers>

#include <openvdb/tools/LevelSetSphere.h>

#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/Render.h"
#include "vdbrecon/mesh/MarchingCubes.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {
namespace {

// A unit sphere centred at a georeferenced point, seen from 5 units away.
struct Scene {
    Vec3d centre{6.3e5, 4.9e6, 100.0};
    openvdb::FloatGrid::Ptr grid;
    Camera camera;
    Scene() {
        initializeOpenVdb();
        grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0.0f),
                                                                        0.01f, 3.0f);
        grid->transform().postTranslate(openvdb::Vec3d(centre[0], centre[1], centre[2]));
        camera.eye = {centre[0], centre[1] - 5.0, centre[2]};
        camera.target = centre;
        camera.up = {0, 0, 1};
        camera.width = 400;
        camera.height = 300;
        camera.fovYDegrees = 40.0;
    }
    BBoxd bounds() const {
        BBoxd b;
        b.expand({centre[0] - 1, centre[1] - 1, centre[2] - 1});
        b.expand({centre[0] + 1, centre[1] + 1, centre[2] + 1});
        return b;
    }
};

// The sphere's silhouette is a circle of angular radius asin(r / d): its pixel area.
double discPixels(const Camera& c, double r, double d) {
    const double f = 0.5 * c.height / std::tan(0.5 * c.fovYDegrees * std::numbers::pi / 180.0);
    const double radius = f * std::tan(std::asin(r / d));
    return std::numbers::pi * radius * radius;
}

TEST(Render, LevelSetSphereHasTheProjectedDiscAndTrueDepth) {
    const Scene s;
    const Image img = renderLevelSets({s.grid}, s.camera, ColorMode::Normal, s.bounds());
    EXPECT_NEAR(static_cast<double>(img.covered()), discPixels(s.camera, 1.0, 5.0),
                0.02 * discPixels(s.camera, 1.0, 5.0));
    // The centre pixel sees the sphere's nearest point, 4 away; a corner sees nothing.
    const double centreDepth = 0.25 * (img.depth[149 * 400 + 199] + img.depth[149 * 400 + 200] +
                                       img.depth[150 * 400 + 199] + img.depth[150 * 400 + 200]);
    EXPECT_NEAR(centreDepth, 4.0, 0.01 * 4.0);
    EXPECT_TRUE(std::isinf(img.depth[0]));
    EXPECT_EQ(img.rgba[3], 0.0f);
}

TEST(Render, MeshAndLevelSetViewsOfOneSphereAgree) {
    const Scene s;
    const TriangleMesh mesh = extractSurface(*s.grid);
    const Image a = renderLevelSets({s.grid}, s.camera, ColorMode::Height, s.bounds());
    const Image b = renderMesh(mesh, s.camera, ColorMode::Height, s.bounds());
    std::size_t differ = 0;
    double depthError = 0;
    for (std::size_t i = 0; i < a.depth.size(); ++i) {
        const bool ha = a.rgba[i * 4 + 3] > 0, hb = b.rgba[i * 4 + 3] > 0;
        differ += ha != hb;
        if (ha && hb) depthError = std::max(depthError, std::abs(double(a.depth[i]) - b.depth[i]));
    }
    EXPECT_LT(static_cast<double>(differ), 0.01 * static_cast<double>(a.covered()));
    EXPECT_LT(depthError, 0.02);  // two voxels, at the silhouette's grazing rays
    EXPECT_NEAR(static_cast<double>(b.covered()), discPixels(s.camera, 1.0, 5.0),
                0.02 * discPixels(s.camera, 1.0, 5.0));
}

TEST(Render, FittedCamerasSeeTheWholeBox) {
    const Scene s;
    for (View v : {View::Iso, View::Top, View::Front, View::Side}) {
        const Camera c = fitCamera(s.bounds(), v, 320, 240);
        const Image img = renderLevelSets({s.grid}, c, ColorMode::Segment, s.bounds());
        // Something in view, and nothing touching the border (the box fits with a margin).
        EXPECT_GT(img.covered(), 1000u);
        for (int x = 0; x < 320; ++x) {
            EXPECT_EQ(img.rgba[x * 4 + 3], 0.0f);
            EXPECT_EQ(img.rgba[(239 * 320 + x) * 4 + 3], 0.0f);
        }
    }
}

TEST(Render, PngAndExrDecode) {
    test::TempDir dir;
    const Scene s;
    const Image img = renderLevelSets({s.grid}, s.camera, ColorMode::Normal, s.bounds());
    writeImage(img, dir / "s.png");
    writeImage(img, dir / "s.exr");
    EXPECT_THROW(writeImage(img, dir / "s.jpg"), InputError);

    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    ASSERT_TRUE(png_image_begin_read_from_file(&png, (dir / "s.png").c_str()));
    png.format = PNG_FORMAT_RGBA;
    std::vector<std::uint8_t> pixels(PNG_IMAGE_SIZE(png));
    ASSERT_TRUE(png_image_finish_read(&png, nullptr, pixels.data(), 0, nullptr));
    EXPECT_EQ(png.width, 400u);
    EXPECT_EQ(png.height, 300u);
    for (std::size_t i = 0; i < pixels.size(); i += 97) {
        ASSERT_NEAR(pixels[i], img.rgba[i] * 255.0f, 0.51f) << i;
    }

    Imf::InputFile exr((dir / "s.exr").c_str());
    const Imath::Box2i win = exr.header().dataWindow();
    const int w = win.max.x - win.min.x + 1, h = win.max.y - win.min.y + 1;
    ASSERT_EQ(w, 400);
    ASSERT_EQ(h, 300);
    ASSERT_NE(exr.header().channels().findChannel("Z"), nullptr);
    std::vector<half> red(static_cast<std::size_t>(w * h));
    std::vector<float> z(static_cast<std::size_t>(w * h));
    Imf::FrameBuffer fb;
    fb.insert("R", Imf::Slice(Imf::HALF, reinterpret_cast<char*>(red.data()), sizeof(half),
                              sizeof(half) * w));
    fb.insert("Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(z.data()), sizeof(float),
                              sizeof(float) * w));
    exr.setFrameBuffer(fb);
    exr.readPixels(win.min.y, win.max.y);
    for (std::size_t i = 0; i < z.size(); i += 89) {
        if (std::isinf(img.depth[i])) {
            ASSERT_TRUE(std::isinf(z[i])) << i;
        } else {
            ASSERT_EQ(z[i], img.depth[i]) << i;
        }
        ASSERT_NEAR(float(red[i]), img.rgba[i * 4], 1e-3) << i;
    }
}

}  // namespace
}  // namespace vdbrecon
