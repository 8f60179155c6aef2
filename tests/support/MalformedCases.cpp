#include "MalformedCases.h"

#include <cstring>

#include "TestData.h"

namespace vdbrecon::test {

std::vector<MalformedCase> makeMalformedCases(const std::filesystem::path& folder) {
    std::vector<MalformedCase> cases;
    auto add = [&](std::string name, const std::string& fileName, const std::string& bytes,
                   std::string phrase) {
        writeBytes(folder / fileName, bytes);
        cases.push_back({std::move(name), folder / fileName, std::move(phrase)});
    };
    const auto pts = randomPoints(50, 99, {10, 20, 30}, 5.0);
    auto file = [&](auto writer, const std::string& name, const auto& options) {
        writer(folder / name, pts, options);
        return readBytes(folder / name);
    };
    auto cut = [](std::string s, std::size_t n) {
        s.resize(s.size() - n);
        return s;
    };
    auto replace = [](std::string s, const std::string& from, const std::string& to) {
        s.replace(s.find(from), from.size(), to);
        return s;
    };

    const std::string ply = file(writePly, "src.ply", PlyOptions{});
    PlyOptions asciiOptions;
    asciiOptions.encoding = "ascii";
    const std::string plyAscii = file(writePly, "src_ascii.ply", asciiOptions);
    const std::string las = file(writeLas, "src.las", LasOptions{});
    PcdOptions compressed;
    compressed.data = "binary_compressed";
    const std::string pcdz = file(writePcd, "src_z.pcd", compressed);
    const std::string pcd = file(writePcd, "src.pcd", PcdOptions{});
    for (const char* n : {"src.ply", "src_ascii.ply", "src.las", "src_z.pcd", "src.pcd"}) {
        std::filesystem::remove(folder / n);
    }

    add("PlyTruncatedBody", "truncated.ply", cut(ply, 7), "truncated");
    add("PlyCountMismatch", "count.ply",
        replace(plyAscii, "element vertex 50", "element vertex 60"), "truncated");
    add("PlyNoEndHeader", "noend.ply",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "end_header");
    add("PlyUnknownType", "type.ply", replace(ply, "property float x", "property half x"),
        "unknown property type");
    // Found by fuzz_ply_mesh: list lengths that would size a buffer of 1e61 items, or of
    // more items than the file holds.
    add("PlyAsciiListTooLong", "asciilist.ply",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
        "property float z\nproperty list uchar int ids\nend_header\n1 2 3 1e61 1 2\n",
        "list length 1e+61");
    add("PlyBinaryListPastEnd", "binarylist.ply",
        std::string("ply\nformat binary_little_endian 1.0\nelement vertex 1\n"
                    "property list uint int ids\nproperty float x\nproperty float y\n"
                    "property float z\nend_header\n") +
            std::string("\xff\xff\xff\x7f", 4) + std::string(12, '\0'),
        "runs past the end");
    add("PlyNoCoordinates", "nocoords.ply",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float a\nend_header\n1\n", "x, y or z");
    add("PlyInfinity", "inf.ply",
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n1 2 3\n1 inf 3\n",
        "point 1");
    add("UnknownFormat", "points.foo", "1 2 3\n", "unknown point format");
    add("EmptyFile", "empty.xyz", "", "empty file");
    add("XyzNaN", "nan.xyz", "1 2 3\n4 5 6\n7 nan 9\n", "point 2 (line 3)");
    add("XyzRaggedLine", "ragged.xyz", "1 2 3\n4 5 6\n7 8\n", "line 3");
    add("XyzNotANumber", "word.xyz", "1 2 3\n4 five 6\n", "line 2");
    add("PtsCountMismatch", "count.pts", "5\n1 2 3\n4 5 6\n", "count line says 5");
    add("BinaryGarbageAsText", "garbage.xyz", std::string(2u << 20, '\x01'), "longer than 1 MiB");
    add("LasBadSignature", "sig.las", "LASX" + las.substr(4), "bad signature");
    {
        std::string v = las;
        v[24] = 2;
        add("LasBadVersion", "version.las", v, "unsupported LAS version 2.");
    }
    add("LasTruncatedPoints", "short.las", cut(las, 10), "truncated");
    {
        std::string v = las;
        v[105] = 10;  // record length below format 3's 34 bytes
        v[106] = 0;
        add("LasRecordTooShort", "record.las", v, "record length");
    }
    {
        // Found by fuzz_las_points: a finite scale whose product with a 32-bit coordinate
        // overflows to infinity.
        std::string v = las;
        const double huge = 1e300;
        std::memcpy(v.data() + 131, &huge, sizeof huge);
        add("LasScaleOverflow", "scale.las", v, "overflow double precision");
    }
    add("LasTruncatedHeader", "header.las", las.substr(0, 100), "truncated LAS header");
    {
        // LAZ: LASzip's files cut to a few chunks (tests/data/pdal), broken three ways.
        const std::string laz =
            readBytes(std::filesystem::path(VDBRECON_TEST_DATA) / "pdal" / "autzen-3.laz");
        std::uint32_t pointOffset = 0;
        std::uint64_t table = 0;
        std::memcpy(&pointOffset, laz.data() + 96, 4);
        std::memcpy(&table, laz.data() + pointOffset, 8);
        add("LazTruncated", "truncated.laz", laz.substr(0, table - 100), "outside the file");
        std::string v = las;
        v[104] = static_cast<char>(v[104] | 0x80);
        add("LazWithoutItsVlr", "novlr.laz", v, "no 'laszip encoded' VLR");
        const std::string layered =
            readBytes(std::filesystem::path(VDBRECON_TEST_DATA) / "pdal" / "lone-star-6.laz");
        std::memcpy(&pointOffset, layered.data() + 96, 4);
        v = layered;
        // The first chunk's point count (after its raw first record): 212, made 211.
        v[pointOffset + 8 + 30] = static_cast<char>(211);
        add("LazChunkCountDisagrees", "count.laz", v,
            "holds 211 points but the chunk table says 212");
    }
    // Found by fuzz_pcd_points: a float field of 2 bytes was decoded as 4.
    add("PcdFloatOfTwoBytes", "halffloat.pcd", replace(pcd, "SIZE 4 4 4", "SIZE 4 4 2"),
        "a float field has SIZE 4 or 8");
    add("PcdSizeMismatch", "sizes.pcd", replace(pcd, "SIZE 4 4 4", "SIZE 4 4"), "SIZE lists");
    add("PcdPointsMismatch", "points.pcd", replace(pcd, "POINTS 50", "POINTS 51"),
        "does not match POINTS");
    add("PcdTruncatedBinary", "short.pcd", cut(pcd, 9), "truncated");
    {
        // Turn the first LZF control byte into a back-reference before the start. (LZF has
        // no checksum: damage inside literal runs is undetectable by design.)
        std::string v = pcdz;
        const std::size_t data = v.find("DATA binary_compressed\n") + 23 + 8;
        v[data] = '\xff';
        add("PcdLzfCorrupt", "lzf.pcd", v, "corrupt (LZF)");
    }
    {
        // Found by fuzz_pcd_points: a block size claiming gigabytes from a few bytes.
        std::string v = pcdz;
        const std::size_t sizes = v.find("DATA binary_compressed\n") + 23;
        v[sizes + 7] = '\x70';  // unpacked size's top byte: 1.9 GB
        add("PcdLzfClaimsTooMuch", "lzfsize.pcd", v, "more than LZF can encode");
    }
    add("PcdUnknownData", "data.pcd", replace(pcd, "DATA binary", "DATA zipped"), "unknown DATA");
    return cases;
}

}  // namespace vdbrecon::test
