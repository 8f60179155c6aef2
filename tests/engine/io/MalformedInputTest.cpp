// Every reader refuses malformed input with an InputError that names the file and the
// problem (the command-line tests check the exit code and the absence of output).
#include <gtest/gtest.h>

#include "MalformedCases.h"
#include "ReadAll.h"
#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/PointCloudIo.h"

using namespace vdbrecon;

TEST(MalformedInput, EveryCaseIsAnInputErrorNamingFileAndProblem) {
    test::TempDir dir;
    const auto cases = test::makeMalformedCases(dir.path());
    ASSERT_GE(cases.size(), 15u);
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        try {
            test::readAll(c.file);
            ADD_FAILURE() << c.name << " was accepted";
        } catch (const InputError& e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find(c.file.string()), std::string::npos) << msg;
            EXPECT_NE(msg.find(c.phrase), std::string::npos) << msg;
        }
    }
}

TEST(MalformedInput, SkipInvalidDropsAndCountsNonFinitePoints) {
    test::TempDir dir;
    test::writeBytes(dir / "nan.xyz", "1 2 3\nnan 5 6\n7 8 inf\n10 11 12\n");
    ReadOptions options;
    options.skipInvalid = true;
    Report report;
    const PointCloud cloud = readPointCloud(dir / "nan.xyz", options, report);
    EXPECT_EQ(cloud.size(), 2u);
    EXPECT_EQ(report.count("points_skipped_invalid"), 2);
    EXPECT_EQ(report.warnings().size(), 1u);
}

TEST(MalformedInput, ZeroPointFilesAreValid) {
    test::TempDir dir;
    test::writePly(dir / "zero.ply", {});
    test::writeLas(dir / "zero.las", {});
    test::writePcd(dir / "zero.pcd", {});
    test::writeBytes(dir / "zero.xyz", "# nothing here\n");
    for (const char* name : {"zero.ply", "zero.las", "zero.pcd", "zero.xyz"}) {
        const auto r = test::readAll(dir / name);
        EXPECT_EQ(r.points.size(), 0u) << name;
    }
}

TEST(MalformedInput, AttributesOutOfRangeOrNaNBecomeDefinedValues) {
    // Integer attributes read from numbers: clamped to the type, NaN to 0 (labels: -1, none).
    test::TempDir dir;
    test::writeBytes(dir / "a.ply",
                     "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\n"
                     "property double y\nproperty double z\nproperty double intensity\n"
                     "property double classification\nproperty double label\nend_header\n"
                     "0 0 0 nan nan nan\n1 0 0 1e300 -5 1e10\n2 0 0 -1e300 1e300 -1e10\n"
                     "3 0 0 12.4 7 42\n");
    test::writeBytes(dir / "a.xyz",
                     "x y z intensity classification label\n"
                     "0 0 0 nan nan nan\n1 0 0 1e300 -5 1e10\n"
                     "2 0 0 -1e300 1e300 -1e10\n3 0 0 12.4 7 42\n");
    for (const char* name : {"a.ply", "a.xyz"}) {
        SCOPED_TRACE(name);
        Report report;
        const PointCloud c = readPointCloud(dir / name, {}, report);
        ASSERT_EQ(c.size(), 4u);
        ASSERT_EQ(c.labels.size(), 4u);
        ASSERT_EQ(c.intensities.size(), 4u);
        ASSERT_EQ(c.classifications.size(), 4u);
        EXPECT_EQ(c.intensities[0], 0);
        EXPECT_EQ(c.intensities[1], 65535);
        EXPECT_EQ(c.intensities[2], 0);
        EXPECT_EQ(c.intensities[3], 12);
        EXPECT_EQ(c.classifications[0], 0);
        EXPECT_EQ(c.classifications[1], 0);
        EXPECT_EQ(c.classifications[2], 255);
        EXPECT_EQ(c.classifications[3], 7);
        EXPECT_EQ(c.labels[0], -1);
        EXPECT_EQ(c.labels[1], 2147483647);
        EXPECT_EQ(c.labels[2], -2147483647 - 1);
        EXPECT_EQ(c.labels[3], 42);
    }
}

TEST(MalformedInput, CoordinatesBeyondFloatOffsetsAreRefused) {
    test::TempDir dir;
    test::writeBytes(dir / "far.xyz", "0 0 0\n1e300 0 0\n");
    Report report;
    try {
        readPointCloud(dir / "far.xyz", {}, report);
        ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("far.xyz"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("too far apart"), std::string::npos) << e.what();
    }
}

TEST(MalformedInput, VertexCountsWhoseByteCountWrapsAreTruncatedFiles) {
    // 2^62 records of 12 bytes: the byte count wraps to 0 in 64 bits.
    test::TempDir dir;
    for (const char* count :
         {"4611686018427387904", "1537228672809129302", "18446744073709551615"}) {
        SCOPED_TRACE(count);
        test::writeBytes(dir / "huge.ply", std::string("ply\nformat binary_little_endian 1.0\n") +
                                               "element vertex " + count +
                                               "\nproperty float x\nproperty float y\n"
                                               "property float z\nend_header\n" +
                                               std::string(24, '\0'));
        Report report;
        try {
            readPointCloud(dir / "huge.ply", {}, report);
            ADD_FAILURE() << "accepted";
        } catch (const InputError& e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find("huge.ply"), std::string::npos) << msg;
            EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
            EXPECT_EQ(msg.find("e+"), std::string::npos) << msg;  // a whole byte count
        }
    }
}
