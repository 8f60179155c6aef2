#include "vdbrecon/base/PlyFormat.h"

#include <gtest/gtest.h>

#include "TestData.h"
#include "vdbrecon/base/Error.h"

using namespace vdbrecon;

namespace {

// Reads every vertex record of @p path as doubles.
std::vector<std::vector<double>> vertexRecords(const std::filesystem::path& path,
                                               PlyHeader* headerOut = nullptr) {
    InputFile file(path);
    const PlyHeader header = readPlyHeader(file);
    std::vector<std::vector<double>> rows;
    for (std::size_t e = 0; e < header.elements.size(); ++e) {
        PlyRecordReader reader(file, header, e);
        if (header.elements[e].name != "vertex") {
            reader.skipRemaining();
            continue;
        }
        std::vector<double> v(header.elements[e].properties.size());
        while (reader.remaining() > 0) {
            reader.next(v);
            rows.push_back(v);
        }
    }
    if (headerOut) *headerOut = header;
    return rows;
}

}  // namespace

TEST(PlyFormat, AllThreeEncodingsDecodeToTheSameValues) {
    test::TempDir dir;
    const auto pts = test::randomPoints(300, 7);
    test::PlyOptions o;
    o.scrambled = true;
    o.extraElements = true;
    o.doubleCoordinates = true;
    std::vector<std::vector<double>> reference;
    for (const char* enc : {"ascii", "binary_little_endian", "binary_big_endian"}) {
        o.encoding = enc;
        const auto path = dir / (std::string(enc) + ".ply");
        test::writePly(path, pts, o);
        PlyHeader header;
        const auto rows = vertexRecords(path, &header);
        ASSERT_EQ(rows.size(), pts.size()) << enc;
        const PlyElement& v = header.elements[*header.findElement("vertex")];
        const std::size_t x = *v.find("x");
        for (std::size_t i = 0; i < pts.size(); ++i) {
            ASSERT_EQ(rows[i][x], pts[i].position[0]) << enc << " point " << i;
        }
        if (reference.empty()) {
            reference = rows;
        } else {
            EXPECT_EQ(rows, reference) << enc;
        }
    }
}

TEST(PlyFormat, HeaderKeepsElementsPropertiesAndComments) {
    test::TempDir dir;
    test::writeBytes(dir / "h.ply",
                     "ply\nformat binary_big_endian 1.0\ncomment offset_xyz 1 2 3\n"
                     "element vertex 2\nproperty int8 a\nproperty uint16 b\n"
                     "property list uint8 float32 c\nelement edge 0\nproperty int vertex1\n"
                     "end_header\n");
    InputFile f(dir / "h.ply");
    const PlyHeader h = readPlyHeader(f);
    EXPECT_EQ(h.encoding, PlyEncoding::BinaryBigEndian);
    ASSERT_EQ(h.elements.size(), 2u);
    EXPECT_EQ(h.elements[0].count, 2u);
    ASSERT_EQ(h.elements[0].properties.size(), 3u);
    EXPECT_EQ(h.elements[0].properties[0].type, PlyType::Int8);
    EXPECT_EQ(h.elements[0].properties[1].type, PlyType::UInt16);
    EXPECT_TRUE(h.elements[0].properties[2].isList);
    EXPECT_EQ(h.elements[0].fixedRecordBytes(), 0u);
    EXPECT_EQ(h.elements[1].fixedRecordBytes(), 4u);
    ASSERT_EQ(h.comments.size(), 1u);
    EXPECT_EQ(h.comments[0], "offset_xyz 1 2 3");
    EXPECT_EQ(h.dataOffset, f.size());
}

TEST(PlyFormat, BadHeadersAreRejectedWithTheirLine) {
    test::TempDir dir;
    const std::pair<const char*, const char*> cases[] = {
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "end_header"},
        {"ply\nformat ascii 2.0\nend_header\n", "version"},
        {"ply\nformat utf8 1.0\nend_header\n", "encoding"},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n", "type"},
        {"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n", "count"},
        {"ply\nformat ascii 1.0\nproperty float x\nend_header\n", "before any element"},
        {"ply\nformat ascii 1.0\nbogus line\nend_header\n", "keyword"},
        {"PLY\n", "not a PLY"},
        {"ply\nelement vertex 0\nend_header\n", "format"},
    };
    for (const auto& [text, phrase] : cases) {
        test::writeBytes(dir / "bad.ply", text);
        InputFile f(dir / "bad.ply");
        try {
            readPlyHeader(f);
            ADD_FAILURE() << "accepted: " << text;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos)
                << e.what() << " for " << text;
            EXPECT_NE(std::string(e.what()).find("bad.ply"), std::string::npos);
        }
    }
}

TEST(PlyFormat, TruncatedRecordsNameTheirOffsetOrLine) {
    test::TempDir dir;
    test::PlyOptions o;
    const auto pts = test::randomPoints(10, 1);
    test::writePly(dir / "t.ply", pts, o);
    std::string bytes = test::readBytes(dir / "t.ply");
    bytes.resize(bytes.size() - 5);
    test::writeBytes(dir / "t.ply", bytes);
    EXPECT_THROW(vertexRecords(dir / "t.ply"), InputError);

    o.encoding = "ascii";
    test::writePly(dir / "a.ply", pts, o);
    bytes = test::readBytes(dir / "a.ply");
    bytes.resize(bytes.rfind('\n', bytes.size() - 2) + 1);  // drop the last record
    test::writeBytes(dir / "a.ply", bytes);
    try {
        vertexRecords(dir / "a.ply");
        FAIL() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
    }
}

// Found by fuzz_ply_points: elements skipped before the vertices, whose counts a reader must
// not walk record by record (no bytes each) or multiply unchecked (fixed records).
TEST(PlyFormat, SkippedElementsWithHugeCountsEndAtOnce) {
    test::TempDir dir;
    const std::string vertices =
        "element vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    const std::string one(12, '\0');
    test::writeBytes(dir / "empty.ply",
                     "ply\nformat binary_little_endian 1.0\n"
                     "element camera 1152921504606846976\n" +
                         vertices + one);
    EXPECT_EQ(vertexRecords(dir / "empty.ply").size(), 1u);
    test::writeBytes(dir / "wraps.ply",
                     "ply\nformat binary_little_endian 1.0\n"
                     "element camera 4611686018427387905\nproperty int a\n" +
                         vertices + one);
    try {
        vertexRecords(dir / "wraps.ply");
        FAIL() << "a count whose bytes wrap was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("more records than the file holds"), std::string::npos)
            << e.what();
    }
}
