#include "vdbrecon/base/AtomicFile.h"

#include <gtest/gtest.h>

#include "TestData.h"
#include "vdbrecon/base/Error.h"

using namespace vdbrecon;

TEST(AtomicFile, CommitMakesTheFileAppearWithItsContent) {
    test::TempDir dir;
    {
        AtomicFile f(dir / "out.txt");
        f.stream() << "hello";
        EXPECT_FALSE(std::filesystem::exists(dir / "out.txt"));  // not before commit
        f.commit();
    }
    EXPECT_EQ(test::readBytes(dir / "out.txt"), "hello");
    EXPECT_EQ(dir.list(), std::vector<std::string>{"out.txt"});
}

TEST(AtomicFile, AbandonedWriteLeavesNothingBehind) {
    test::TempDir dir;
    try {
        AtomicFile f(dir / "out.txt");
        f.stream() << "partial";
        throw std::runtime_error("writer failed");
    } catch (const std::runtime_error&) {
    }
    EXPECT_TRUE(dir.list().empty());
}

TEST(AtomicFile, AbandonedRewriteKeepsTheOldFile) {
    test::TempDir dir;
    test::writeBytes(dir / "out.txt", "old");
    {
        AtomicFile f(dir / "out.txt");
        f.stream() << "new but unfinished";
    }
    EXPECT_EQ(test::readBytes(dir / "out.txt"), "old");
    EXPECT_EQ(dir.list().size(), 1u);
}

TEST(AtomicFile, MissingFolderIsAnIoErrorNamingTheFile) {
    test::TempDir dir;
    try {
        AtomicFile f(dir / "no" / "such" / "out.txt");
        FAIL() << "expected IoError";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("out.txt"), std::string::npos);
    }
}
