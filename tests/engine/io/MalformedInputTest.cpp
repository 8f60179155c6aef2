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
