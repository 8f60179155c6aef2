#include "vdbrecon/engine/PointReader.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "ReadAll.h"
#include "TestData.h"
#include "io/FormatReaders.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/PointCloudIo.h"

using namespace vdbrecon;
using test::TestPoint;

namespace {

void expectPositions(const test::ReadResult& r, const std::vector<TestPoint>& pts,
                     double tolerance) {
    ASSERT_EQ(r.points.size(), pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
        for (int a = 0; a < 3; ++a) {
            ASSERT_NEAR(r.points.positions[i][a], pts[i].position[a], tolerance)
                << "point " << i << " axis " << a;
        }
    }
}

void expectNormals(const test::ReadResult& r, const std::vector<TestPoint>& pts) {
    ASSERT_EQ(r.points.normals.size(), pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) ASSERT_EQ(r.points.normals[i], pts[i].normal);
}

void expectColors(const test::ReadResult& r, const std::vector<TestPoint>& pts) {
    ASSERT_EQ(r.points.colors.size(), pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) ASSERT_EQ(r.points.colors[i], pts[i].color);
}

double floatTolerance(const std::vector<TestPoint>& pts) {
    double m = 0;
    for (const auto& p : pts) {
        for (double c : p.position) m = std::max(m, std::abs(c));
    }
    return m * 1e-7;
}

}  // namespace

class PlyRoundTrip : public ::testing::TestWithParam<std::tuple<const char*, bool, bool>> {};

TEST_P(PlyRoundTrip, EveryEncodingAndLayoutReadsBackEqual) {
    const auto [encoding, doubles, scrambled] = GetParam();
    test::TempDir dir;
    const auto pts = test::randomPoints(2000, 11);
    test::PlyOptions o;
    o.encoding = encoding;
    o.doubleCoordinates = doubles;
    o.scrambled = scrambled;
    o.extraElements = scrambled;
    test::writePly(dir / "p.ply", pts, o);
    const auto r = test::readAll(dir / "p.ply");
    EXPECT_EQ(r.info.format, PointFormat::Ply);
    EXPECT_EQ(r.info.declaredPoints, pts.size());
    expectPositions(r, pts, doubles ? 0.0 : floatTolerance(pts));
    expectNormals(r, pts);
    expectColors(r, pts);
    ASSERT_EQ(r.points.intensities.size(), pts.size());
    ASSERT_EQ(r.points.labels.size(), pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
        ASSERT_EQ(r.points.intensities[i], pts[i].intensity);
        ASSERT_EQ(r.points.labels[i], pts[i].label);
    }
}

INSTANTIATE_TEST_SUITE_P(Encodings, PlyRoundTrip,
                         ::testing::Combine(::testing::Values("ascii", "binary_little_endian",
                                                              "binary_big_endian"),
                                            ::testing::Bool(), ::testing::Bool()));

TEST(PlyPoints, BinaryBlocksReadInFileOrderAndDropNonFinitePointsInPlace) {
    test::TempDir dir;
    auto pts = test::randomPoints(50'000, 12);
    // Scattered bad points, and a run longer than a small batch.
    auto bad = [](std::size_t i) { return i % 997 == 996 || (i >= 10'000 && i < 12'500); };
    for (std::size_t i = 0; i < pts.size(); ++i) {
        if (bad(i))
            pts[i].position[i % 3] = i % 2 ? std::numeric_limits<double>::quiet_NaN() : HUGE_VAL;
    }
    std::vector<TestPoint> good;
    for (std::size_t i = 0; i < pts.size(); ++i) {
        if (!bad(i)) good.push_back(pts[i]);
    }
    for (const char* encoding : {"binary_little_endian", "binary_big_endian"}) {
        test::PlyOptions o;
        o.encoding = encoding;
        o.doubleCoordinates = true;
        test::writePly(dir / "p.ply", pts, o);
        ReadOptions skip;
        skip.skipInvalid = true;
        tbb::task_arena four(4);
        for (const std::size_t batch : {std::size_t{20'000}, std::size_t{1'000}}) {
            test::ReadResult r;
            four.execute([&] { r = test::readAll(dir / "p.ply", skip, batch); });
            EXPECT_EQ(r.skippedInvalid, pts.size() - good.size());
            expectPositions(r, good, 0.0);
            expectNormals(r, good);
            expectColors(r, good);
            ASSERT_EQ(r.points.labels.size(), good.size());
            for (std::size_t i = 0; i < good.size(); ++i)
                ASSERT_EQ(r.points.labels[i], good[i].label) << i;
        }
        try {
            four.execute([&] { test::readAll(dir / "p.ply", {}, 20'000); });
            ADD_FAILURE() << "a non-finite point must be refused";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("point 996 "), std::string::npos) << e.what();
        }
    }
}

TEST(PointCloudPly, WriterOutputReadsBackWithEveryAttribute) {
    test::TempDir dir;
    const auto pts = test::randomPoints(5000, 12, {0, 0, 0}, 100.0);
    PointCloud cloud;
    for (const auto& p : pts) {
        cloud.positions.push_back(
            {float(p.position[0]), float(p.position[1]), float(p.position[2])});
        cloud.normals.push_back(p.normal);
        cloud.colors.push_back(p.color);
        cloud.intensities.push_back(p.intensity);
        cloud.classifications.push_back(p.classification);
        cloud.labels.push_back(p.label);
    }
    writePointCloudPly(cloud, dir / "c.ply");
    Report report;
    const PointCloud back = readPointCloud(dir / "c.ply", {}, report);
    EXPECT_EQ(back.positions, cloud.positions);  // float in, float out: bit-exact
    EXPECT_EQ(back.normals, cloud.normals);
    EXPECT_EQ(back.colors, cloud.colors);
    EXPECT_EQ(back.intensities, cloud.intensities);
    EXPECT_EQ(back.classifications, cloud.classifications);
    EXPECT_EQ(back.labels, cloud.labels);
    EXPECT_EQ(report.count("points_read"), 5000);
    EXPECT_EQ(report.count("bytes_per_point"), 12 + 12 + 3 + 2 + 1 + 4);
}

struct TextCase {
    const char* file;
    test::TextOptions options;
};

class TextRoundTrip : public ::testing::TestWithParam<TextCase> {};

TEST_P(TextRoundTrip, ReadsBackEqual) {
    const TextCase& c = GetParam();
    test::TempDir dir;
    const auto pts = test::randomPoints(1500, 13, {1000, -2000, 30}, 50.0);
    test::writeText(dir / c.file, pts, c.options);
    const auto r = test::readAll(dir / c.file);
    EXPECT_EQ(r.info.format, PointFormat::Text);
    expectPositions(r, pts, 0.0);  // shortest round-trip text is exact
    if (c.options.normals) expectNormals(r, pts);
    EXPECT_EQ(r.info.attributes.normals, c.options.normals);
    if (c.options.intensityAndColor) {
        expectColors(r, pts);
        ASSERT_EQ(r.points.intensities.size(), pts.size());
    }
    if (c.options.countLine) {
        EXPECT_EQ(r.info.declaredPoints, pts.size());
    }
}

INSTANTIATE_TEST_SUITE_P(
    Layouts, TextRoundTrip,
    ::testing::Values(TextCase{"plain.xyz", {' ', false, false, false, false}},
                      TextCase{"normals.xyz", {'\t', false, false, true, false}},
                      TextCase{"header.csv", {',', true, false, true, false}},
                      TextCase{"semicolon.txt", {';', true, false, false, true}},
                      TextCase{"counted.pts", {' ', false, true, false, true}}));

TEST(TextPoints, CommentsAndBlankLinesAreSkipped) {
    test::TempDir dir;
    test::writeBytes(dir / "c.xyz", "# exported\n// X Y Z\n\n1 2 3\n  \n# mid comment\n4 5 6\n");
    const auto r = test::readAll(dir / "c.xyz");
    ASSERT_EQ(r.points.size(), 2u);
    EXPECT_EQ(r.points.positions[1], (Vec3d{4, 5, 6}));
}

class LasRoundTrip : public ::testing::TestWithParam<std::tuple<int, int>> {};

// Point formats 0-5 under every version from 1.0 to 1.4; formats 6-10 exist from 1.4 on.
std::vector<std::tuple<int, int>> lasVersionsAndFormats() {
    std::vector<std::tuple<int, int>> combos;
    for (int minor = 0; minor <= 4; ++minor) {
        for (int format = 0; format <= (minor == 4 ? 10 : 5); ++format)
            combos.emplace_back(minor, format);
    }
    return combos;
}

TEST_P(LasRoundTrip, EveryVersionAndPointFormatReadsBackEqual) {
    const auto [minor, format] = GetParam();
    test::TempDir dir;
    const auto pts = test::randomPoints(3000, 14 + format, {637000.25, 849000.5, 450.0}, 500.0);
    test::LasOptions o;
    o.versionMinor = minor;
    o.pointFormat = format;
    o.offset = {637000.0, 849000.0, 400.0};
    o.scale = {0.01, 0.01, 0.001};
    o.extraBytes = format % 2 ? 3 : 0;
    test::writeLas(dir / "p.las", pts, o);
    const auto r = test::readAll(dir / "p.las");
    EXPECT_EQ(r.info.format, PointFormat::Las);
    EXPECT_EQ(r.info.declaredPoints, pts.size());
    expectPositions(r, pts, 0.005 + 1e-9);  // half the quantization step
    ASSERT_EQ(r.points.classifications.size(), pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
        ASSERT_EQ(r.points.intensities[i], pts[i].intensity);
        ASSERT_EQ(r.points.classifications[i], pts[i].classification);
    }
    const bool rgb =
        format == 2 || format == 3 || format == 5 || format == 7 || format == 8 || format == 10;
    EXPECT_EQ(r.info.attributes.colors, rgb);
    if (rgb) expectColors(r, pts);
}

INSTANTIATE_TEST_SUITE_P(VersionsAndFormats, LasRoundTrip,
                         ::testing::ValuesIn(lasVersionsAndFormats()));

class PcdRoundTrip : public ::testing::TestWithParam<std::tuple<const char*, bool>> {};

TEST_P(PcdRoundTrip, EveryDataKindReadsBackAndSkipsNoReturnPoints) {
    const auto [data, organized] = GetParam();
    test::TempDir dir;
    const auto pts = test::randomPoints(2500, 15, {0, 0, 3}, 4.0);
    test::PcdOptions o;
    o.data = data;
    o.nanEvery = organized ? 7 : 0;
    o.width = organized ? 64 : 0;
    o.viewpoint = {0.5, -1.0, 2.0};
    test::writePcd(dir / "p.pcd", pts, o);
    const auto r = test::readAll(dir / "p.pcd");
    EXPECT_EQ(r.info.format, PointFormat::Pcd);
    expectPositions(r, pts, floatTolerance(pts));
    expectNormals(r, pts);
    expectColors(r, pts);
    ASSERT_TRUE(r.info.sensorOrigin);
    EXPECT_EQ(*r.info.sensorOrigin, (Vec3d{0.5, -1.0, 2.0}));
    EXPECT_EQ(r.skippedNoReturn + pts.size(), *r.info.declaredPoints);
    if (organized) {
        EXPECT_GT(r.skippedNoReturn, 0u);
    }
}

INSTANTIATE_TEST_SUITE_P(DataKinds, PcdRoundTrip,
                         ::testing::Combine(::testing::Values("ascii", "binary",
                                                              "binary_compressed"),
                                            ::testing::Bool()));

TEST(Lzf, DecodesWhatTheIndependentEncoderWrote) {
    std::vector<unsigned char> data;
    for (int i = 0; i < 100000; ++i)
        data.push_back(static_cast<unsigned char>((i / 7) % 13 + (i % 300 == 0)));
    const auto packed = test::lzfCompress(data);
    EXPECT_LT(packed.size(), data.size() / 4);  // back-references were used
    std::vector<unsigned char> out(data.size());
    ASSERT_TRUE(detail::lzfDecompress(packed.data(), packed.size(), out.data(), out.size()));
    EXPECT_EQ(out, data);
    // Wrong expected size and corrupt references are detected, never overrun.
    std::vector<unsigned char> small(data.size() - 1);
    EXPECT_FALSE(detail::lzfDecompress(packed.data(), packed.size(), small.data(), small.size()));
    auto corrupt = packed;
    corrupt[0] = 0xff;  // a back-reference before the start
    EXPECT_FALSE(detail::lzfDecompress(corrupt.data(), corrupt.size(), out.data(), out.size()));
}

TEST(PointFormatDetection, ContentWinsOverExtensionAndLazIsLas) {
    test::TempDir dir;
    const auto pts = test::randomPoints(10, 16);
    test::writePly(dir / "really_ply.xyz", pts);
    EXPECT_EQ(detectPointFormat(dir / "really_ply.xyz"), PointFormat::Ply);
    test::writeLas(dir / "p.las", pts);
    std::string las = test::readBytes(dir / "p.las");
    las[104] = static_cast<char>(las[104] | 0x80);  // LASzip's compressed marker
    test::writeBytes(dir / "p.laz", las);
    EXPECT_EQ(detectPointFormat(dir / "p.laz"), PointFormat::Las);
    try {
        openPointReader(dir / "p.laz");
        FAIL() << "LAZ without its VLR accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("no 'laszip encoded' VLR"), std::string::npos)
            << e.what();
    }
}

// The fuzz targets read from memory: that path must be the file path, byte for byte.
TEST(PointReaderFromMemory, EveryFormatReadsAsFromTheFileAndErrorsNameTheInput) {
    test::TempDir dir;
    const auto pts = test::randomPoints(2500, 17, {630000, 4900000, 100}, 50.0);
    test::PlyOptions ascii;
    ascii.encoding = "ascii";
    test::writePly(dir / "b.ply", pts);
    test::writePly(dir / "a.ply", pts, ascii);
    test::TextOptions ptsLayout;
    ptsLayout.countLine = true;
    ptsLayout.intensityAndColor = true;
    test::writeText(dir / "p.pts", pts, ptsLayout);
    test::writeLas(dir / "p.las", pts);
    test::PcdOptions compressed;
    compressed.data = "binary_compressed";
    test::writePcd(dir / "p.pcd", pts, compressed);
    for (const char* name : {"b.ply", "a.ply", "p.pts", "p.las", "p.pcd"}) {
        SCOPED_TRACE(name);
        const auto fromFile = test::readAll(dir / name);
        const std::string bytes = test::readBytes(dir / name);
        const auto fromMemory =
            test::readAll(std::make_unique<InputFile>(dir / name, std::span(bytes)));
        ASSERT_EQ(fromMemory.points.size(), pts.size());
        EXPECT_EQ(fromMemory.points.positions, fromFile.points.positions);
        EXPECT_EQ(fromMemory.points.normals, fromFile.points.normals);
        EXPECT_EQ(fromMemory.points.colors, fromFile.points.colors);
        EXPECT_EQ(fromMemory.points.intensities, fromFile.points.intensities);
        EXPECT_EQ(fromMemory.info.properties, fromFile.info.properties);
        // A cut input fails as the cut file does, naming the same input.
        const std::string cut = bytes.substr(0, bytes.size() - 5);
        test::writeBytes(dir / "cut", cut);
        std::string fileError, memoryError;
        try {
            test::readAll(std::make_unique<InputFile>(dir / name, std::span(cut)));
        } catch (const InputError& e) {
            memoryError = e.what();
        }
        try {
            std::filesystem::rename(dir / "cut", dir / ("cut_" + std::string(name)));
            test::readAll(dir / ("cut_" + std::string(name)));
        } catch (const InputError& e) {
            fileError = e.what();
        }
        ASSERT_FALSE(memoryError.empty());
        EXPECT_NE(memoryError.find((dir / name).string()), std::string::npos) << memoryError;
        const auto detail = [](const std::string& m) { return m.substr(m.find(": ")); };
        if (!fileError.empty()) {
            EXPECT_EQ(detail(memoryError), detail(fileError));
        }
    }
}

// A box keeps exactly the points inside it (faces included), with every attribute, in every
// reader, and counts the rest.
TEST(PointReaderBox, KeepsThePointsInsideWithTheirAttributes) {
    test::TempDir dir;
    const auto pts = test::randomPoints(5000, 41, {630000, 4900000, 100}, 50.0);
    test::PlyOptions exact;
    exact.doubleCoordinates = true;
    test::writePly(dir / "p.ply", pts, exact);
    const Vec3d& p7 = pts[7].position;  // on two of the box's faces
    const BBoxd box{{p7[0], -1e300, p7[2] - 20}, {p7[0] + 20, 4900010, p7[2]}};
    std::vector<std::size_t> inside;
    for (std::size_t i = 0; i < pts.size(); ++i) {
        const Vec3d& p = pts[i].position;
        if (p[0] >= box.min[0] && p[0] <= box.max[0] && p[1] >= box.min[1] && p[1] <= box.max[1] &&
            p[2] >= box.min[2] && p[2] <= box.max[2]) {
            inside.push_back(i);
        }
    }
    ASSERT_GT(inside.size(), 100u);
    ASSERT_LT(inside.size(), 4000u);
    ASSERT_NE(std::find(inside.begin(), inside.end(), std::size_t(7)), inside.end());
    ReadOptions options;
    options.box = box;
    for (std::size_t batch : {1, 333, 100000}) {
        auto reader = openPointReader(dir / "p.ply", options);
        PointBatch b;
        std::vector<std::size_t> got;
        std::size_t at = 0;
        while (const std::size_t n = reader->read(b, batch)) {
            ASSERT_LE(n, batch);
            ASSERT_EQ(b.normals.size(), n);
            ASSERT_EQ(b.colors.size(), n);
            ASSERT_EQ(b.labels.size(), n);
            for (std::size_t i = 0; i < n; ++i, ++at) {
                ASSERT_LT(at, inside.size());
                const TestPoint& want = pts[inside[at]];
                EXPECT_EQ(b.positions[i], want.position);
                EXPECT_EQ(b.normals[i], want.normal);
                EXPECT_EQ(b.colors[i], want.color);
                EXPECT_EQ(b.labels[i], want.label);
            }
        }
        EXPECT_EQ(at, inside.size()) << "batch " << batch;
        EXPECT_EQ(reader->skippedOutside(), pts.size() - inside.size());
    }
}
