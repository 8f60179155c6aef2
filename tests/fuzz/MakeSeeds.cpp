// Writes the seed corpus of every fuzz target: small files from the test support's
// independent writers in each encoding, layout and version they know, the malformed cases of
// the reader tests, and hand-written meshes in the encodings writeMesh() does not produce.
// Usage: vdbrecon_fuzz_seeds FOLDER (creates FOLDER/<target>/ for each target).
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <string>

#include "LazFiles.h"
#include "MalformedCases.h"
#include "TestData.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace fs = std::filesystem;
using namespace vdbrecon;
using namespace vdbrecon::test;

namespace {

// A LAZ file of its first chunk's first @p points points: the header's count, the chunk's
// own count (layered), variable chunks, and a new table; the chunk keeps at most 1,500 bytes
// (its layers whole).
std::string shrinkLaz(std::string b, std::uint32_t points) {
    const auto pointOffset = test::loadAt<std::uint32_t>(b, 96);
    const auto table = test::loadAt<std::uint64_t>(b, pointOffset);
    const std::size_t vlr = test::laszipVlrPayload(b);
    const bool layered = test::loadAt<std::uint16_t>(b, vlr) == 3;
    const std::size_t first = pointOffset + 8;
    std::size_t bytes = std::min<std::size_t>(table - first, 1500);
    if (layered) {  // the first record, the count, nine layer sizes, the layers
        bytes = 30 + 4 + 36;
        for (int l = 0; l < 9; ++l) bytes += test::loadAt<std::uint32_t>(b, first + 34 + 4 * l);
        test::storeAt<std::uint32_t>(b, first + 30, points);
    }
    test::storeAt<std::uint32_t>(b, vlr + 12, 0xFFFFFFFFu);
    test::storeAt<std::uint32_t>(b, 107, b[25] >= 4 ? 0u : points);
    if (b[25] >= 4) test::storeAt<std::uint64_t>(b, 247, points);
    test::storeAt<std::uint64_t>(b, pointOffset, first + bytes);
    return b.substr(0, first + bytes) +
           encodeLazChunkTable({points}, {static_cast<std::uint32_t>(bytes)}, true);
}

void writeSeeds(const fs::path& root) {
    const fs::path ply = root / "ply_points", text = root / "text_points",
                   las = root / "las_points", laz = root / "laz_points", pcd = root / "pcd_points",
                   plyMesh = root / "ply_mesh", obj = root / "obj_mesh", stl = root / "stl_mesh";
    for (const fs::path& d : {ply, text, las, laz, pcd, plyMesh, obj, stl}) {
        fs::create_directories(d);
    }

    // Few points: the fuzzer mutates small inputs fastest, and each layout still shows every
    // field. Coordinates near a georeferenced offset exercise the double parsing.
    const auto pts = randomPoints(6, 7, {630000.5, 4900000.25, 120.0}, 20.0);
    int n = 0;
    auto name = [&](const char* ext) { return "seed_" + std::to_string(n++) + ext; };

    for (const char* enc : {"ascii", "binary_little_endian", "binary_big_endian"}) {
        for (int variant = 0; variant < 4; ++variant) {
            PlyOptions o;
            o.encoding = enc;
            o.doubleCoordinates = variant & 1;
            o.scrambled = variant == 2;
            o.extraElements = variant == 3;
            o.normals = o.colors = o.intensity = o.labels = variant != 1;
            writePly(ply / name(".ply"), pts, o);
        }
    }
    for (int variant = 0; variant < 5; ++variant) {
        TextOptions o;
        o.separator = variant == 2 ? ',' : ' ';
        o.headerLine = variant == 1 || variant == 2;
        o.countLine = variant == 3;
        o.normals = variant == 1 || variant == 2;
        o.intensityAndColor = variant == 3 || variant == 4;
        writeText(text / name(".txt"), pts, o);
    }
    for (int minor = 0; minor <= 4; ++minor) {
        for (int format : {0, 1, 2, 3, 6, 7, 8}) {
            if (format >= 6 && minor < 4) continue;
            LasOptions o;
            o.versionMinor = minor;
            o.pointFormat = format;
            o.offset = {630000, 4900000, 0};
            o.extraBytes = format == 3 ? 4 : 0;
            o.withVlr = format != 0;
            writeLas(las / name(".las"), pts, o);
        }
    }
    // LAZ has no writer here: LASzip's own files, both compressors, shrunk to the first 60
    // points of their first chunk: the fuzzer's instrumentation makes every decoded point
    // costly, and few points still reach every coder.
    for (const char* f : {"autzen-3.laz", "lone-star-6.laz"}) {
        writeBytes(laz / f, shrinkLaz(readBytes(fs::path(VDBRECON_TEST_DATA) / "pdal" / f), 60));
    }
    // And as COPC, whose hierarchy the target walks for inputs of odd size (with a box).
    const std::string shrunk = readBytes(laz / "lone-star-6.laz");
    writeBytes(laz / "lone-star-6.copc.laz",
               layeredLazAsCopc(shrunk, kLoneStarRoot, {{2, 0, 2, 0}}));
    writeBytes(laz / "lone-star-6-odd.copc.laz",
               layeredLazAsCopc(shrunk, kLoneStarRoot, {{2, 0, 2, 0}}) + std::string(1, '\0'));
    for (const char* data : {"ascii", "binary", "binary_compressed"}) {
        for (int variant = 0; variant < 2; ++variant) {
            PcdOptions o;
            o.data = data;
            o.normals = o.colors = variant == 0;
            o.width = variant == 1 ? 4 : 0;
            o.nanEvery = variant == 1 ? 2 : 0;
            o.viewpoint = {1, 2, 3};
            writePcd(pcd / name(".pcd"), pts, o);
        }
    }

    // Meshes: writeMesh() in every format, with and without normals and segments.
    for (int variant = 0; variant < 4; ++variant) {
        const TriangleMesh mesh = randomMesh(8, 10, 11 + variant, variant & 1, variant & 2);
        writeMesh(mesh, plyMesh / name(".ply"));
        writeMesh(mesh, obj / name(".obj"));
        if (variant == 0) writeMesh(mesh, stl / name(".stl"));
    }
    writeBytes(plyMesh / name(".ply"),
               "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
               "property double z\nelement face 2\nproperty list uchar int vertex_indices\n"
               "property int segment\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2 4\n"
               "4 0 1 2 3 -1\n");
    writeBytes(obj / name(".obj"),
               "# quads, negative indices, texture coordinates and groups\nv 0 0 0\nv 1 0 0\n"
               "v 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\ng roof\nf 1/1/1 2/1/1 3/1/1 4/1/1\n"
               "g residual\nf -4//1 -3//1 -2//1\n");
    writeBytes(stl / name(".stl"),
               "solid cube\n  facet normal 0 0 1\n    outer loop\n      vertex 0 0 0\n"
               "      vertex 1 0 0\n      vertex 1 1 0\n    endloop\n  endfacet\n"
               "  facet normal 0 0 1\n    outer loop\n      vertex 0 0 0\n      vertex 1 1 0\n"
               "      vertex 0 1 0\n    endloop\n  endfacet\nendsolid cube\n");

    // The malformed cases go to the target of their extension (their detection cases too).
    const fs::path scratch = root / "malformed";
    fs::create_directories(scratch);
    for (const MalformedCase& c : makeMalformedCases(scratch)) {
        const std::string ext = c.file.extension().string();
        const fs::path target = ext == ".ply"   ? ply
                                : ext == ".las" ? las
                                : ext == ".laz" ? laz
                                : ext == ".pcd" ? pcd
                                                : text;
        // (The malformed LAZ files are whole test files: too slow to mutate.)
        if (fs::file_size(c.file) <= (64u << 10) && ext != ".laz") {
            fs::copy_file(c.file, target / ("malformed_" + c.name + ext),
                          fs::copy_options::overwrite_existing);
        }
    }
    fs::remove_all(scratch);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s FOLDER\n", argv[0]);
        return 2;
    }
    try {
        writeSeeds(argv[1]);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbrecon_fuzz_seeds: %s\n", e.what());
        return 1;
    }
    return 0;
}
