#include "vdbrecon/mesh/MeshIo.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>

#include <openvdb/tools/LevelSetSphere.h>

#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"
#include "vdbrecon/mesh/MarchingCubes.h"

using namespace vdbrecon;

namespace {

void expectSameMesh(const TriangleMesh& a, const TriangleMesh& b, double tolerance) {
    ASSERT_EQ(a.vertexCount(), b.vertexCount());
    ASSERT_EQ(a.triangleCount(), b.triangleCount());
    for (std::size_t i = 0; i < a.vertexCount(); ++i) {
        const Vec3d p = a.world(i), q = b.world(i);
        for (int k = 0; k < 3; ++k) ASSERT_NEAR(p[k], q[k], tolerance) << "vertex " << i;
    }
    EXPECT_EQ(a.triangles, b.triangles);
    EXPECT_EQ(a.normals.size(), b.normals.size());
    for (std::size_t i = 0; i < a.normals.size() && i < b.normals.size(); ++i) {
        EXPECT_EQ(a.normals[i], b.normals[i]);
    }
    EXPECT_EQ(a.segments, b.segments);
}

}  // namespace

class MeshRoundTrip : public ::testing::TestWithParam<const char*> {};

TEST_P(MeshRoundTrip, WriteThenReadGivesTheSameMesh) {
    test::TempDir dir;
    const TriangleMesh mesh = test::randomMesh(500, 900, 3, true, true);
    const auto path = dir / (std::string("m.") + GetParam());
    writeMesh(mesh, path);
    expectSameMesh(mesh, readMesh(path), 0.0);
    // From memory (the fuzz targets' path), as from the file.
    const std::string bytes = test::readBytes(path);
    InputFile memory(path, std::span(bytes));
    expectSameMesh(mesh, readMesh(memory), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Formats, MeshRoundTrip, ::testing::Values("ply", "obj"));

TEST(MeshIo, StlRoundTripWeldsCornersBackToTheSameVertices) {
    test::TempDir dir;
    TriangleMesh mesh = test::randomMesh(300, 600, 4, false, false);
    writeMesh(mesh, dir / "m.stl");
    const TriangleMesh back = readMesh(dir / "m.stl");
    ASSERT_EQ(back.triangleCount(), mesh.triangleCount());
    // Every triangle comes back with the same corner positions in the same order.
    for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
        for (int c = 0; c < 3; ++c) {
            EXPECT_EQ(back.world(back.triangles[t][c]), mesh.world(mesh.triangles[t][c]));
        }
    }
    // Welding: no more vertices than the source (unused source vertices disappear).
    EXPECT_LE(back.vertexCount(), mesh.vertexCount());
    EXPECT_EQ(std::filesystem::file_size(dir / "m.stl"), 84u + 50u * mesh.triangleCount());
}

TEST(MeshIo, GeoreferencedMeshKeepsMillimetresInPlyAndObj) {
    test::TempDir dir;
    TriangleMesh mesh = test::randomMesh(200, 300, 5, true, false);
    mesh.origin = {630000.0, 4900000.0, 2300.0};
    for (const char* ext : {"ply", "obj"}) {
        const auto path = dir / (std::string("geo.") + ext);
        writeMesh(mesh, path);
        const TriangleMesh back = readMesh(path);
        ASSERT_EQ(back.vertexCount(), mesh.vertexCount()) << ext;
        double worst = 0.0;
        for (std::size_t i = 0; i < mesh.vertexCount(); ++i) {
            for (int k = 0; k < 3; ++k) {
                worst = std::max(worst, std::abs(back.world(i)[k] - mesh.world(i)[k]));
            }
        }
        EXPECT_LT(worst, 1e-6) << ext;  // far below the 1 mm requirement
    }
}

TEST(MeshIo, ObjFacesWithTexturesNegativeIndicesAndPolygonsAreRead) {
    test::TempDir dir;
    test::writeBytes(dir / "q.obj",
                     "# quad and triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\n"
                     "f 1/1 2/1 3/1 4/1\nf -4 -2 -1\n");
    const TriangleMesh m = readMesh(dir / "q.obj");
    EXPECT_EQ(m.vertexCount(), 4u);
    ASSERT_EQ(m.triangleCount(), 3u);
    EXPECT_EQ(m.triangles[2], (std::array<std::uint32_t, 3>{0, 2, 3}));
}

TEST(MeshIo, AsciiStlIsRead) {
    test::TempDir dir;
    test::writeBytes(dir / "a.stl",
                     "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                     "vertex 0 1 0\nendloop\nendfacet\nfacet normal 0 0 1\nouter loop\n"
                     "vertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n");
    const TriangleMesh m = readMesh(dir / "a.stl");
    EXPECT_EQ(m.triangleCount(), 2u);
    EXPECT_EQ(m.vertexCount(), 4u);
}

TEST(MeshIo, MalformedMeshesAreInputErrorsAndLeaveNoOutput) {
    test::TempDir dir;
    test::writeBytes(dir / "bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 7\n");
    EXPECT_THROW(readMesh(dir / "bad.obj"), InputError);
    test::writeBytes(dir / "bad.ply",
                     "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                     "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                     "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
    EXPECT_THROW(readMesh(dir / "bad.ply"), InputError);
    test::writeBytes(dir / "bad.stl",
                     "not an stl at all, just text of the wrong kind........"
                     "...............................................");
    EXPECT_THROW(readMesh(dir / "bad.stl"), InputError);
    EXPECT_THROW(readMesh(dir / "m.off"), InputError);
    // Found by fuzz_ply_mesh: a vertex index of 1e20 or NaN was converted to print it.
    // An ASCII PLY of three vertices and one face of the given properties and line.
    auto oneFace = [&](const std::string& faceProperties, const std::string& faceLine) {
        test::writeBytes(dir / "face.ply",
                         "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                         "property float y\nproperty float z\nelement face 1\n" +
                             faceProperties + "end_header\n0 0 0\n1 0 0\n0 1 0\n" + faceLine +
                             "\n");
        return dir / "face.ply";
    };
    for (const char* index : {"1e20", "nan", "-inf"}) {
        const auto path =
            oneFace("property list uchar double vertex_indices\n", "3 0 1 " + std::string(index));
        EXPECT_THROW(readMesh(path), InputError) << index;
    }
    // Found by fuzz_ply_mesh: a vertex count of 1.3e9 in a 200-byte file reserved 16 GB
    // (caught under libFuzzer's allocation limit; here the truncation is the error).
    test::writeBytes(dir / "count.ply",
                     "ply\nformat ascii 1.0\nelement vertex 1338873980\nproperty double x\n"
                     "property double y\nproperty double z\nelement face 0\n"
                     "property list uchar int vertex_indices\nend_header\n0 0 0\n");
    EXPECT_THROW(readMesh(dir / "count.ply"), InputError);
    // Segment ids out of the int32 range are "no segment".
    const auto segment = oneFace(
        "property list uchar int vertex_indices\nproperty double segment\n", "3 0 1 2 1e30");
    EXPECT_EQ(readMesh(segment).segments.at(0), -1);
    // Found by fuzz_ply_mesh: list lengths larger than the line or the file, or not a count.
    for (const char* count : {"1e61", "nan", "2.5", "4"}) {
        const auto path =
            oneFace("property list uchar int vertex_indices\n", std::string(count) + " 0 1 2");
        EXPECT_THROW(readMesh(path), InputError) << count;
    }
    test::writeBytes(dir / "list.ply",
                     std::string("ply\nformat binary_little_endian 1.0\nelement vertex 0\n"
                                 "property float x\nproperty float y\nproperty float z\n"
                                 "element face 1\nproperty list uint int vertex_indices\n"
                                 "end_header\n") +
                         std::string("\xff\xff\xff\x7f\0\0\0\0", 8));
    EXPECT_THROW(readMesh(dir / "list.ply"), InputError);

    TriangleMesh broken = test::randomMesh(10, 5, 1, false, false);
    broken.triangles.push_back({0, 1, 99});
    EXPECT_THROW(writeMesh(broken, dir / "out.ply"), InputError);
    EXPECT_THROW(writeMesh(broken, dir / "out.off"), InputError);
    EXPECT_FALSE(std::filesystem::exists(dir / "out.ply"));
}

TEST(MeshIo, WritingIntoAMissingFolderIsAnIoError) {
    test::TempDir dir;
    EXPECT_THROW(writeMesh(test::randomMesh(10, 5, 1, false, false), dir / "nope" / "m.ply"),
                 IoError);
}

namespace {

std::string fileBytes(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

class MeshStream : public ::testing::TestWithParam<const char*> {};

TEST_P(MeshStream, PartsSharingVerticesGiveTheWholeMesh) {
    // A georeferenced mesh written in two parts: the second refers to vertices the first
    // wrote, and brings the rest.
    test::TempDir dir;
    TriangleMesh whole = test::randomMesh(500, 900, 7, true, false);
    whole.origin = {632000.0, 4908000.0, 100.0};
    TriangleMesh first, second;
    first.origin = second.origin = whole.origin;
    constexpr std::uint32_t kSplit = 300;
    first.positions.assign(whole.positions.begin(), whole.positions.begin() + kSplit);
    first.normals.assign(whole.normals.begin(), whole.normals.begin() + kSplit);
    second.positions = whole.positions;
    second.normals = whole.normals;
    TriangleMesh expected = whole;
    expected.triangles.clear();
    for (const auto& t : whole.triangles) {
        if (t[0] < kSplit && t[1] < kSplit && t[2] < kSplit) {
            first.triangles.push_back(t);
            expected.triangles.push_back(t);
        }
    }
    for (const auto& t : whole.triangles) {
        if (!(t[0] < kSplit && t[1] < kSplit && t[2] < kSplit)) {
            second.triangles.push_back(t);
            expected.triangles.push_back(t);
        }
    }
    ASSERT_GT(first.triangleCount(), 0u);
    std::vector<std::uint64_t> firstIndex(kSplit), secondIndex(whole.vertexCount());
    for (std::uint32_t v = 0; v < whole.vertexCount(); ++v) {
        if (v < kSplit) firstIndex[v] = v;
        secondIndex[v] = v;
    }
    const auto path = dir / (std::string("s.") + GetParam());
    // The same file whether the vertex count is announced or not.
    const auto announced = dir / (std::string("a.") + GetParam());
    for (const auto& [target, count] :
         {std::pair{path, std::optional<std::uint64_t>{}},
          std::pair{announced, std::optional<std::uint64_t>{whole.vertexCount()}}}) {
        MeshStreamWriter writer(target, whole.origin, true, count);
        writer.append(first, firstIndex);
        writer.append(second, secondIndex);
        EXPECT_EQ(writer.vertexCount(), whole.vertexCount());
        EXPECT_EQ(writer.triangleCount(), whole.triangleCount());
        EXPECT_FALSE(std::filesystem::exists(target)) << "the file appears only on commit";
        writer.commit();
    }
    EXPECT_EQ(fileBytes(announced), fileBytes(path));
    std::filesystem::remove(announced);
    const auto reference = dir / (std::string("r.") + GetParam());
    writeMesh(expected, reference);
    if (std::string(GetParam()) == "stl") {
        EXPECT_EQ(fileBytes(path), fileBytes(reference));
    } else {
        // PLY pads its header with a comment; OBJ puts each normal after its vertex.
        expectSameMesh(readMesh(path), readMesh(reference), 0.0);
        EXPECT_EQ(fileBytes(path).size() > fileBytes(reference).size(),
                  std::string(GetParam()) == "ply");
    }
    EXPECT_EQ(dir.list(),
              (std::vector<std::string>{reference.filename().string(), path.filename().string()}));
}

INSTANTIATE_TEST_SUITE_P(Formats, MeshStream, ::testing::Values("ply", "obj", "stl"));

TEST(MeshStream, BrokenNumberingThrowsAndAnUncommittedStreamLeavesNothing) {
    test::TempDir dir;
    const TriangleMesh part = test::randomMesh(10, 12, 8, true, false);
    {
        MeshStreamWriter writer(dir / "m.ply", part.origin, true);
        std::vector<std::uint64_t> skips(part.vertexCount());
        for (std::size_t v = 0; v < skips.size(); ++v) skips[v] = 2 * v;
        EXPECT_THROW(writer.append(part, skips), InputError);
        EXPECT_THROW(writer.append(part, std::vector<std::uint64_t>(3, 0)), InputError);
        TriangleMesh elsewhere = part;
        elsewhere.origin = {1.0, 0.0, 0.0};
        std::vector<std::uint64_t> ok(part.vertexCount());
        for (std::size_t v = 0; v < ok.size(); ++v) ok[v] = v;
        EXPECT_THROW(writer.append(elsewhere, ok), InputError);
    }
    EXPECT_TRUE(dir.list().empty());
    EXPECT_THROW(MeshStreamWriter(dir / "m.xyz", part.origin, true), InputError);
    {
        MeshStreamWriter wrongCount(dir / "n.ply", part.origin, true, part.vertexCount() + 1);
        std::vector<std::uint64_t> ok(part.vertexCount());
        for (std::size_t v = 0; v < ok.size(); ++v) ok[v] = v;
        wrongCount.append(part, ok);
        EXPECT_THROW(wrongCount.commit(), InputError);
    }
    EXPECT_TRUE(dir.list().empty());
}

TEST(PlyMeshFile, WritesTheBytesWriteMeshWritesForTheExtractedMesh) {
    test::TempDir dir;
    for (const bool georeferenced : {false, true}) {
        auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
            30.0f, openvdb::Vec3f(0.5f), 1.0f, 3.0f);
        if (georeferenced)
            grid->transform().postTranslate(openvdb::Vec3d(632000.25, 4908000.5, 120.0));
        const std::string name = georeferenced ? "geo" : "local";
        writeMesh(extractSurface(*grid), dir / (name + "_whole.ply"));
        {
            PlyMeshFile file(dir / (name + "_parts.ply"));
            extractSurface(*grid, file);
            EXPECT_FALSE(std::filesystem::exists(dir / (name + "_parts.ply")))
                << "nothing before commit()";
            EXPECT_GT(file.triangleCount(), 1000u);
            file.commit();
        }
        EXPECT_EQ(test::readBytes(dir / (name + "_parts.ply")),
                  test::readBytes(dir / (name + "_whole.ply")))
            << name;
    }
    // A mesh without vertices is a valid, empty PLY.
    {
        PlyMeshFile file(dir / "empty.ply");
        extractSurface(*openvdb::FloatGrid::create(3.0f), file);
        file.commit();
    }
    EXPECT_EQ(readMesh(dir / "empty.ply").triangleCount(), 0u);
}

TEST(PlyMeshFile, MisuseThrowsAndAnUncommittedFileLeavesNothing) {
    test::TempDir dir;
    EXPECT_THROW(PlyMeshFile(dir / "m.obj"), InputError);
    const std::vector<Vec3f> p(3, Vec3f{0.0f, 0.0f, 0.0f});
    const std::vector<std::array<std::uint32_t, 3>> t(1, {0u, 1u, 2u});
    {
        PlyMeshFile file(dir / "m.ply");
        EXPECT_THROW(file.write(0, p, p, 0, t), InputError) << "before begin()";
        EXPECT_THROW(file.commit(), InputError);
        EXPECT_THROW(file.begin({0.0, 0.0, 0.0}, std::uint64_t{1} << 31, 1), ResourceError);
        file.begin({0.0, 0.0, 0.0}, 3, 1);
        EXPECT_THROW(file.write(1, p, p, 0, t), InputError) << "past the announced vertices";
        EXPECT_THROW(file.write(0, p, std::span(p).first(2), 0, t), InputError)
            << "a normal per vertex";
        file.write(0, p, p, 0, t);
    }
    EXPECT_TRUE(dir.list().empty());
    PlyMeshFile once(dir / "once.ply");
    once.begin({0.0, 0.0, 0.0}, 3, 1);
    once.write(0, p, p, 0, t);
    once.commit();
    EXPECT_THROW(once.commit(), InputError);
    const TriangleMesh back = readMesh(dir / "once.ply");
    ASSERT_EQ(back.triangleCount(), 1u);
    EXPECT_EQ(back.triangles[0], t[0]);
}
