// The LAZ decoder on LAZ files written by LASzip (PDAL's test data, cut to a few chunks; see
// tests/data/README.md), each against the same points uncompressed: autzen's from PDAL's own
// LAS file, lone-star's as the independent laz-perf decoder decodes them. Then the same files
// made malformed in every way the reader must name.
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <cstring>
#include <functional>
#include <limits>

#include "LazFiles.h"
#include "ReadAll.h"
#include "TestData.h"
#include "io/FormatReaders.h"
#include "io/LazDecoder.h"
#include "vdbrecon/base/Error.h"

using namespace vdbrecon;

namespace {

const std::filesystem::path kPdal = std::filesystem::path(VDBRECON_TEST_DATA) / "pdal";

struct Pair {
    const char* laz;
    const char* las;
    std::size_t points;
    std::size_t recordLength;
};
const Pair kPairs[] = {
    {"autzen-3.laz", "autzen-3.las", 2000, 34},              // formats 0-3, variable chunks
    {"autzen-3-fixed.laz", "autzen-3-fixed.las", 1000, 34},  // chunks of 50,000
    {"lone-star-6.laz", "lone-star-6.las", 1530, 30},        // LAS 1.4 format 6, layered
};

// Where things are in a LAZ file's bytes.
struct Laz {
    explicit Laz(std::string bytes) : b(std::move(bytes)), vlr(test::laszipVlrPayload(b)) {}
    std::uint32_t pointOffset() const { return test::loadAt<std::uint32_t>(b, 96); }
    std::uint64_t table() const { return test::loadAt<std::uint64_t>(b, pointOffset()); }
    std::uint32_t chunkSize() const { return test::loadAt<std::uint32_t>(b, vlr + 12); }
    std::vector<detail::laz::Chunk> chunks() const {
        std::vector<detail::laz::Chunk> c;
        const auto* data = reinterpret_cast<const unsigned char*>(b.data());
        EXPECT_TRUE(detail::laz::decodeChunkTable(data + table() + 8, b.size() - table() - 8,
                                                  test::loadAt<std::uint32_t>(b, table() + 4),
                                                  chunkSize(), pointOffset() + 8, c));
        return c;
    }
    // The file with its chunk table replaced (chunk data unchanged).
    std::string withTable(const std::vector<std::uint32_t>& points,
                          const std::vector<std::uint32_t>& bytes) const {
        return b.substr(0, table()) +
               test::encodeLazChunkTable(points, bytes,
                                         chunkSize() == detail::laz::kVariableChunks);
    }

    std::string b;
    std::size_t vlr;  ///< the 'laszip encoded' payload
};

Laz lazFile(const char* name) {
    return Laz(test::readBytes(kPdal / name));
}

// Reading @p bytes (written to @p dir as @p name) fails with an InputError naming the file and
// containing every one of @p phrases.
void expectRefused(const test::TempDir& dir, const std::string& name, const std::string& bytes,
                   std::initializer_list<const char*> phrases) {
    const auto path = dir / name;
    test::writeBytes(path, bytes);
    try {
        test::readAll(path);
        ADD_FAILURE() << name << ": accepted";
    } catch (const InputError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(path.string()), std::string::npos) << what;
        for (const char* p : phrases) EXPECT_NE(what.find(p), std::string::npos) << what;
    }
}

}  // namespace

TEST(Laz, DecodesLaszipFilesRecordForRecord) {
    for (const Pair& p : kPairs) {
        SCOPED_TRACE(p.laz);
        const auto laz = detail::readLasRecords(kPdal / p.laz);
        const auto las = detail::readLasRecords(kPdal / p.las);
        ASSERT_EQ(laz.size(), p.points * p.recordLength);
        ASSERT_EQ(las.size(), laz.size());
        // Every byte of every record: coordinates as integers, intensity, return numbers,
        // flags, classification, scan angle, user data, point source, GPS time and RGB.
        for (std::size_t i = 0; i < p.points; ++i) {
            ASSERT_EQ(std::memcmp(laz.data() + i * p.recordLength, las.data() + i * p.recordLength,
                                  p.recordLength),
                      0)
                << "point " << i;
        }
    }
}

// The test files' tables were written with the same coding as the test encoder
// (tests/data/README.md), which reproduces the table LASzip wrote into PDAL's full
// autzen_trim.laz byte for byte.
TEST(Laz, TheTableRoundTripsThroughTheTestEncoder) {
    const Laz f = lazFile("lone-star-6.laz");
    const auto chunks = f.chunks();
    ASSERT_EQ(chunks.size(), 3u);
    std::vector<std::uint32_t> points, bytes;
    for (const auto& c : chunks) {
        points.push_back(c.points);
        bytes.push_back(static_cast<std::uint32_t>(c.bytes));
    }
    EXPECT_EQ(points, (std::vector<std::uint32_t>{212, 1000, 318}));
    EXPECT_EQ(Laz(f.withTable(points, bytes)).b, f.b);
}

TEST(Laz, ReadsAsItsLasThroughThePointReader) {
    for (const Pair& p : kPairs) {
        SCOPED_TRACE(p.laz);
        const test::ReadResult laz = test::readAll(kPdal / p.laz);
        const test::ReadResult las = test::readAll(kPdal / p.las);
        ASSERT_EQ(laz.points.size(), p.points);
        EXPECT_EQ(laz.points.positions, las.points.positions);
        EXPECT_EQ(laz.points.intensities, las.points.intensities);
        EXPECT_EQ(laz.points.classifications, las.points.classifications);
        EXPECT_EQ(laz.points.colors, las.points.colors);
        EXPECT_EQ(laz.info.declaredPoints, las.info.declaredPoints);
        EXPECT_EQ(laz.info.declaredBounds->min, las.info.declaredBounds->min);
        EXPECT_NE(laz.info.encoding.find("LAZ (LASzip"), std::string::npos) << laz.info.encoding;
    }
}

// Chunks above the step size are decoded alone, a step at a time (at the default of 2^20
// points only corrupt tables reach that path here).
TEST(Laz, LargeChunksDecodedInStepsGiveTheSameRecords) {
    for (const Pair& p : kPairs) {
        for (std::uint32_t step : {1u, 7u, 100u, 999u}) {
            EXPECT_EQ(detail::readLasRecords(kPdal / p.laz, step),
                      detail::readLasRecords(kPdal / p.las))
                << p.laz << " in steps of " << step;
        }
    }
}

TEST(Laz, OneThreadAndTwoDecodeTheSame) {
    for (const Pair& p : kPairs) {
        std::vector<unsigned char> one, two;
        tbb::task_arena(1).execute([&] { one = detail::readLasRecords(kPdal / p.laz); });
        tbb::task_arena(2).execute([&] { two = detail::readLasRecords(kPdal / p.laz); });
        EXPECT_EQ(one, two) << p.laz;
    }
}

namespace {

// lone-star-6.laz as a COPC file: PDAL's COPC info (its octree's root cube) as the first VLR,
// and a hierarchy at the end: a root page whose one entry points to a page with the three
// chunks' nodes, the keys they have in PDAL's lone-star.copc.laz. @p edit may change the
// child page's entries (32 bytes each) before it is written.
std::string copcFile(const std::function<void(std::string&)>& edit = {}) {
    return test::layeredLazAsCopc(test::readBytes(kPdal / "lone-star-6.laz"), test::kLoneStarRoot,
                                  {{2, 0, 2, 0}, {2, 1, 2, 0}, {2, 3, 3, 1}}, edit);
}

test::ReadResult readBox(const std::filesystem::path& path, const BBoxd& box) {
    ReadOptions options;
    options.box = box;
    return test::readAll(path, options);
}

std::string factOf(const PointFileInfo& info, const std::string& name) {
    for (const auto& [k, v] : info.facts) {
        if (k == name) return v;
    }
    return {};
}

}  // namespace

TEST(Laz, CopcIsReadAsTheLazItIs) {
    // Without a box the hierarchy is not needed: every point, as the LAZ it is.
    test::TempDir dir;
    test::writeBytes(dir / "p.copc.laz", copcFile());
    const test::ReadResult r = test::readAll(dir / "p.copc.laz");
    EXPECT_NE(r.info.encoding.find("COPC"), std::string::npos) << r.info.encoding;
    EXPECT_EQ(r.points.positions, test::readAll(kPdal / "lone-star-6.las").points.positions);
}

// A box reads only the COPC nodes that meet it, and gives the points that filtering every
// point by the box gives.
TEST(Laz, ACopcBoxReadsTheNodesThatMeetIt) {
    test::TempDir dir;
    test::writeBytes(dir / "p.copc.laz", copcFile());
    const double inf = std::numeric_limits<double>::infinity();
    struct Case {
        BBoxd box;
        const char* nodes;
    };
    const Case cases[] = {
        {{{515399.2, 4918371, 2333.2}, {515399.7, 4918375, 2334}}, "1 of 3"},  // node 2-3-3-1
        {{{515370, 4918360, -inf}, {515385, 4918370, inf}}, "2 of 3"},
        {{{-inf, -inf, -inf}, {inf, inf, inf}}, "3 of 3"},
        {{{0, 0, 0}, {1, 1, 1}}, "0 of 3"},
    };
    for (const Case& c : cases) {
        const test::ReadResult copc = readBox(dir / "p.copc.laz", c.box);
        const test::ReadResult all = readBox(kPdal / "lone-star-6.las", c.box);
        EXPECT_EQ(copc.points.positions, all.points.positions) << c.nodes;
        EXPECT_EQ(copc.points.intensities, all.points.intensities) << c.nodes;
        EXPECT_EQ(factOf(copc.info, "COPC nodes read (meeting the box)"), c.nodes);
    }
    EXPECT_GT(readBox(dir / "p.copc.laz", cases[0].box).points.size(), 0u);
    EXPECT_LT(readBox(dir / "p.copc.laz", cases[1].box).points.size(), 1530u);
}

TEST(LazMalformed, CorruptCopcHierarchiesAreNamed) {
    test::TempDir dir;
    const BBoxd all{{-1e300, -1e300, -1e300}, {1e300, 1e300, 1e300}};
    auto refused = [&](const std::string& name, const std::string& bytes, const char* phrase) {
        test::writeBytes(dir / name, bytes);
        try {
            readBox(dir / name, all);
            ADD_FAILURE() << name << ": accepted";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("COPC hierarchy page at byte offset"),
                      std::string::npos)
                << e.what();
        }
    };
    refused("key.laz", copcFile([](std::string& c) { test::storeAt<std::int32_t>(c, 0, 31); }),
            "impossible octree key");
    refused("offset.laz",
            copcFile([](std::string& c) { test::storeAt<std::uint64_t>(c, 16, 12345); }),
            "is no chunk of the chunk table");
    refused("points.laz", copcFile([](std::string& c) { test::storeAt<std::int32_t>(c, 28, 7); }),
            "is no chunk of the chunk table");
    refused("page.laz", copcFile([](std::string& c) {
                test::storeAt<std::int32_t>(c, 28, -1);  // a page far past the end
                test::storeAt<std::uint64_t>(c, 16, 1u << 30);
            }),
            "inside the file");
    // A page that lists itself would never end.
    std::string cyclic = copcFile();
    const std::size_t root = cyclic.size() - 32;
    test::storeAt<std::uint64_t>(cyclic, root + 16, root);
    test::storeAt<std::int32_t>(cyclic, root + 24, 32);
    refused("cycle.laz", cyclic, "the page is listed twice");
}

TEST(LazMalformed, TruncatedFilesAndTablesAreNamed) {
    test::TempDir dir;
    const Laz f = lazFile("autzen-3.laz");
    // Cut inside the chunks: the table is gone.
    expectRefused(dir, "cut.laz", f.b.substr(0, f.table() - 100),
                  {"chunk table offset", "outside the file"});
    // Cut inside the table.
    expectRefused(dir, "cuttable.laz", f.b.substr(0, f.table() + 9),
                  {"chunk table at byte offset", "entries end"});
    // The file ends inside its header and VLRs.
    expectRefused(dir, "head.laz", f.b.substr(0, f.pointOffset() - 10), {"truncated"});
}

TEST(LazMalformed, CorruptChunkTablesAreNamed) {
    test::TempDir dir;
    const Laz f = lazFile("autzen-3.laz");
    const auto chunks = f.chunks();
    const std::uint32_t b0 = static_cast<std::uint32_t>(chunks[0].bytes);
    const std::uint32_t b1 = static_cast<std::uint32_t>(chunks[1].bytes);
    {
        std::string b = f.b;  // a count that must not size an allocation
        test::storeAt<std::uint32_t>(b, f.table() + 4, 0xFFFFFFFFu);
        expectRefused(dir, "count.laz", b, {"chunks cannot hold"});
    }
    {
        std::string b = f.b;
        test::storeAt<std::uint32_t>(b, f.table(), 7u);
        expectRefused(dir, "version.laz", b, {"unsupported version 7"});
    }
    {
        std::string b = f.b;
        test::storeAt<std::int64_t>(b, f.pointOffset(), std::int64_t(f.pointOffset()));
        expectRefused(dir, "notable.laz", b, {"no chunk table"});
    }
    // Chunks that run past the table, or that hold other than the header's points.
    expectRefused(dir, "long.laz", f.withTable({1000, 1000}, {b0, b1 + 5}), {"runs past"});
    expectRefused(dir, "points.laz", f.withTable({1000, 999}, {b0, b1}),
                  {"hold 1999 points but the header declares 2000"});
    // A chunk that claims four billion points (and the header too) is decoded in bounded
    // steps and fails where its data ends.
    {
        Laz big(f.withTable({1000, 0xFFFFFFF0u - 1000}, {b0, b1}));
        test::storeAt<std::uint32_t>(big.b, 107, 0xFFFFFFF0u);
        expectRefused(dir, "huge.laz", big.b, {"chunk 1 of 2", "byte offset", "its data ends"});
    }
}

TEST(LazMalformed, ChunksWhoseDataEndsEarlyAreNamed) {
    test::TempDir dir;
    {
        // Point-wise: the first chunk's table entry gives it 100 bytes fewer than it needs
        // (the second chunk starts 100 bytes early, so the file stays consistent).
        const Laz f = lazFile("autzen-3.laz");
        const auto c = f.chunks();
        expectRefused(dir, "short.laz",
                      f.withTable({1000, 1000}, {static_cast<std::uint32_t>(c[0].bytes - 100),
                                                 static_cast<std::uint32_t>(c[1].bytes + 100)}),
                      {"chunk 0 of 2 (byte offset ", "its data ends at point"});
    }
    {
        // Layered: the second chunk's XY layer is 50 bytes short (the Z layer 50 longer).
        const Laz f = lazFile("lone-star-6.laz");
        const auto c = f.chunks();
        std::string b = f.b;
        const std::size_t sizes = c[1].offset + 30 + 4;
        test::storeAt<std::uint32_t>(b, sizes, test::loadAt<std::uint32_t>(b, sizes) - 50);
        test::storeAt<std::uint32_t>(b, sizes + 4, test::loadAt<std::uint32_t>(b, sizes + 4) + 50);
        expectRefused(dir, "shortlayer.laz", b,
                      {"chunk 1 of 3", "channel/returns/XY layer ends before point"});
        // Its point count disagrees with the table's.
        b = f.b;
        test::storeAt<std::uint32_t>(b, c[1].offset + 30, 999u);
        expectRefused(dir, "count.laz", b,
                      {"chunk 1 of 3", "holds 999 points but the chunk table says 1000"});
        // Layers larger than the chunk.
        b = f.b;
        test::storeAt<std::uint32_t>(b, sizes, 0x7FFFFFFFu);
        expectRefused(dir, "layers.laz", b, {"chunk 1 of 3", "its layers need"});
    }
}

TEST(LazMalformed, UnsupportedCompressionIsNamed) {
    test::TempDir dir;
    const Laz f = lazFile("autzen-3.laz");
    auto edit = [&](std::size_t at, std::uint16_t v) {
        std::string b = f.b;
        test::storeAt<std::uint16_t>(b, at, v);
        return b;
    };
    expectRefused(dir, "compressor.laz", edit(f.vlr, 1), {"unsupported compressor 1"});
    expectRefused(dir, "coder.laz", edit(f.vlr + 2, 1), {"unsupported entropy coder 1"});
    expectRefused(dir, "itemversion.laz", edit(f.vlr + 34 + 4, 1),
                  {"item 0 (type 6 version 1)", "only version 2"});
    expectRefused(dir, "waveform.laz", edit(f.vlr + 34 + 6, 9), {"waveform packets"});
    expectRefused(dir, "itemsize.laz", edit(f.vlr + 34 + 6 + 2, 9), {"has size 9, expected 8"});
    {
        std::string b = f.b;  // the VLR that describes the compression is missing
        b.replace(f.vlr - 52, 14, "laszip gone!!!");
        expectRefused(dir, "novlr.laz", b, {"no 'laszip encoded' VLR"});
    }
}
