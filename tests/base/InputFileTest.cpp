#include "vdbrecon/base/InputFile.h"

#include <gtest/gtest.h>

#include "TestData.h"
#include "vdbrecon/base/Error.h"

using namespace vdbrecon;

TEST(InputFile, ReadsLinesWithAnyTerminatorAcrossBufferBoundaries) {
    test::TempDir dir;
    // Lines of growing length so that many straddle the 1 MiB window edges.
    std::string content;
    std::vector<std::string> lines;
    for (int i = 0; content.size() < 3u << 20; ++i) {
        lines.push_back(std::string(static_cast<std::size_t>(i % 997), 'a' + i % 26));
        content += lines.back() + (i % 2 ? "\r\n" : "\n");
    }
    content += "last line without terminator";
    lines.push_back("last line without terminator");
    test::writeBytes(dir / "t.txt", content);
    InputFile f(dir / "t.txt");
    std::string line;
    std::size_t n = 0;
    while (f.readLine(line)) {
        ASSERT_LT(n, lines.size());
        ASSERT_EQ(line, lines[n]) << "line " << n + 1;
        ++n;
        EXPECT_EQ(f.lineNumber(), n);
    }
    EXPECT_EQ(n, lines.size());
    EXPECT_EQ(f.offset(), content.size());
}

TEST(InputFile, ReadExactReportsTheOffsetOfATruncation) {
    test::TempDir dir;
    test::writeBytes(dir / "b.bin", std::string(10, 'x'));
    InputFile f(dir / "b.bin");
    char buf[8];
    f.readExact(buf, 8, "header");
    try {
        f.readExact(buf, 8, "record");
        FAIL() << "expected InputError";
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("b.bin"), std::string::npos) << msg;
        EXPECT_NE(msg.find("byte offset 8"), std::string::npos) << msg;
        EXPECT_NE(msg.find("record"), std::string::npos) << msg;
    }
}

TEST(InputFile, SeekMovesInsideAndOutsideTheWindow) {
    test::TempDir dir;
    std::string content(3u << 20, '\0');
    for (std::size_t i = 0; i < content.size(); ++i) content[i] = static_cast<char>(i * 7);
    test::writeBytes(dir / "s.bin", content);
    InputFile f(dir / "s.bin");
    for (std::uint64_t at : {5ull, 2500000ull, 17ull, 3145727ull, 1048576ull}) {
        f.seek(at);
        char c = 0;
        ASSERT_EQ(f.read(&c, 1), 1u);
        EXPECT_EQ(c, content[at]) << "at " << at;
        EXPECT_EQ(f.offset(), at + 1);
    }
    f.seek(content.size() + 10);
    char c;
    EXPECT_EQ(f.read(&c, 1), 0u);
}

TEST(InputFile, MemoryGivesTheFilesLinesOffsetsSeeksAndErrors) {
    test::TempDir dir;
    std::string content;
    for (int i = 0; content.size() < (5u << 20) / 2; ++i) {
        content +=
            std::string(static_cast<std::size_t>(i % 1500), 'a' + i % 26) + (i % 3 ? "\n" : "\r\n");
    }
    test::writeBytes(dir / "m.txt", content);
    InputFile file(dir / "m.txt");
    InputFile memory(dir / "m.txt", std::span(content));
    EXPECT_EQ(memory.size(), file.size());
    std::string a, b;
    for (;;) {
        const bool more = file.readLine(a);
        ASSERT_EQ(memory.readLine(b), more);
        if (!more) break;
        ASSERT_EQ(b, a);
        ASSERT_EQ(memory.offset(), file.offset());
        ASSERT_EQ(memory.where(), file.where());
    }
    for (std::uint64_t at : {std::uint64_t{7}, std::uint64_t{2000000}, std::uint64_t{3},
                             std::uint64_t{content.size() + 9}, std::uint64_t{1048577}}) {
        file.seek(at);
        memory.seek(at);
        char x[300] = {}, y[300] = {};
        EXPECT_EQ(memory.read(y, sizeof y), file.read(x, sizeof x)) << at;
        EXPECT_EQ(std::string(y, sizeof y), std::string(x, sizeof x)) << at;
        EXPECT_EQ(memory.offset(), file.offset()) << at;
    }
    memory.seek(content.size() - 2);
    char buf[8];
    try {
        memory.readExact(buf, 8, "record");
        FAIL() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("byte offset " + std::to_string(content.size() - 2)),
                  std::string::npos)
            << e.what();
    }
}

TEST(InputFile, MissingFileAndFolderAreIoErrors) {
    test::TempDir dir;
    EXPECT_THROW(InputFile(dir / "missing.ply"), IoError);
    EXPECT_THROW(InputFile(dir.path()), IoError);
}
