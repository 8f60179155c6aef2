// The vdbrecon executable: exit codes, messages and outputs as a user sees them.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <thread>
#include <vector>

#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/SignedFloodFill.h>
#include "MalformedCases.h"

#include "TestData.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/mesh/MarchingCubes.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/VdbIo.h"

using namespace vdbrecon;

namespace {

struct CliRun {
    int code;
    std::string output;  // stdout and stderr together
};

// Runs vdbrecon with `args`; `env` (NAME=VALUE ...) goes before it on the shell's line.
CliRun runCli(const std::string& args, const std::string& env = "") {
    const std::string cmd = env + " " + std::string(VDBRECON_EXE) + " " + args + " 2>&1";
    FILE* pipe = popen(cmd.c_str(), "r");
    if (!pipe) return {-1, "popen failed"};
    std::string out;
    std::array<char, 4096> buf;
    std::size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
    const int status = pclose(pipe);
    return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), out};
}

std::string quote(const std::filesystem::path& p) {
    return "'" + p.string() + "'";
}

}  // namespace

TEST(Cli, VersionAndHelpSucceed) {
    const CliRun v = runCli("--version");
    EXPECT_EQ(v.code, 0);
    EXPECT_NE(v.output.find("vdbrecon 0."), std::string::npos) << v.output;
    for (const char* sub :
         {"", "info ", "convert ", "reconstruct ", "splat ", "mesh ", "check ", "demo "}) {
        const CliRun h = runCli(std::string(sub) + "--help");
        EXPECT_EQ(h.code, 0) << sub;
        EXPECT_NE(h.output.find("Usage"), std::string::npos) << h.output;
    }
}

TEST(Cli, UsageErrorsExitWithOne) {
    EXPECT_EQ(runCli("").code, 1);
    EXPECT_EQ(runCli("frobnicate").code, 1);
    EXPECT_EQ(runCli("info").code, 1);
    EXPECT_EQ(runCli("info a.ply --bogus").code, 1);
    EXPECT_EQ(runCli("convert a.ply").code, 1);                             // -o is required
    EXPECT_EQ(runCli("reconstruct a.ply -o b.ply --stretch 0.5").code, 1);  // 1 to 8
    EXPECT_EQ(runCli("reconstruct a.ply -o b.ply --stretch 9").code, 1);
}

TEST(Cli, MalformedInputExitsWithTwoAndWritesNothing) {
    test::TempDir in, out;
    const auto cases = test::makeMalformedCases(in.path());
    ASSERT_GE(cases.size(), 15u);
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const CliRun info = runCli("info " + quote(c.file));
        EXPECT_EQ(info.code, 2) << info.output;
        EXPECT_NE(info.output.find("error: " + c.file.string()), std::string::npos) << info.output;
        EXPECT_NE(info.output.find(c.phrase), std::string::npos) << info.output;
        const CliRun conv = runCli("convert " + quote(c.file) + " -o " + quote(out / "o.ply"));
        EXPECT_EQ(conv.code, 2) << conv.output;
        EXPECT_TRUE(out.list().empty()) << "output left behind by " << c.name;
    }
}

TEST(Cli, SkipInvalidTurnsTheErrorIntoACount) {
    test::TempDir dir;
    test::writeBytes(dir / "nan.xyz", "1 2 3\n4 nan 6\n7 8 9\n");
    EXPECT_EQ(runCli("info " + quote(dir / "nan.xyz")).code, 2);
    const CliRun r = runCli("info --skip-invalid " + quote(dir / "nan.xyz"));
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("invalid:     1 skipped"), std::string::npos) << r.output;
    const CliRun c = runCli("convert --skip-invalid " + quote(dir / "nan.xyz") + " -o " +
                            quote(dir / "ok.ply") + " --report " + quote(dir / "r.json"));
    EXPECT_EQ(c.code, 0) << c.output;
    EXPECT_NE(c.output.find("warning: 1 points"), std::string::npos) << c.output;
    EXPECT_NE(test::readBytes(dir / "r.json").find("\"points_skipped_invalid\": 1"),
              std::string::npos);
}

TEST(Cli, MissingFilesAndFoldersAreIoErrors) {
    test::TempDir dir;
    const CliRun r = runCli("info " + quote(dir / "missing.las"));
    EXPECT_EQ(r.code, 3);
    EXPECT_NE(r.output.find("missing.las"), std::string::npos) << r.output;
    test::writeText(dir / "p.xyz", test::randomPoints(10, 1));
    EXPECT_EQ(runCli("convert " + quote(dir / "p.xyz") + " -o " + quote(dir / "no" / "o.ply")).code,
              3);
}

TEST(Cli, ZeroPointsAreFineForInfoButNotForConvert) {
    test::TempDir dir;
    test::writePly(dir / "zero.ply", {});
    const CliRun info = runCli("info " + quote(dir / "zero.ply"));
    EXPECT_EQ(info.code, 0) << info.output;
    EXPECT_NE(info.output.find("points:      0"), std::string::npos) << info.output;
    const CliRun conv =
        runCli("convert " + quote(dir / "zero.ply") + " -o " + quote(dir / "o.ply"));
    EXPECT_EQ(conv.code, 2);
    EXPECT_NE(conv.output.find("no points"), std::string::npos) << conv.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "o.ply"));
}

TEST(Cli, InfoReportsLasHeaderFactsAndJson) {
    test::TempDir dir;
    test::LasOptions o;
    o.versionMinor = 4;
    o.pointFormat = 7;
    o.offset = {630000, 4900000, 0};
    test::writeLas(dir / "p.las", test::randomPoints(123, 2, {630100, 4900100, 50}, 20), o);
    const CliRun text = runCli("info " + quote(dir / "p.las"));
    EXPECT_EQ(text.code, 0) << text.output;
    for (const char* s : {"LAS 1.4, point format 7", "points:      123", "version: 1.4",
                          "legacy point count: 0", "colors"}) {
        EXPECT_NE(text.output.find(s), std::string::npos) << s << "\n" << text.output;
    }
    const CliRun json = runCli("info --json " + quote(dir / "p.las"));
    EXPECT_EQ(json.code, 0);
    EXPECT_NE(json.output.find("\"points\": 123"), std::string::npos) << json.output;
}

// LAZ is LAS to every command: the same points give the same files (LASzip's file and its LAS
// equivalent, tests/data/pdal).
TEST(Cli, LazGivesTheFilesItsLasGives) {
    test::TempDir dir;
    const std::filesystem::path data = std::filesystem::path(VDBRECON_TEST_DATA) / "pdal";
    const CliRun info = runCli("info " + quote(data / "lone-star-6.laz"));
    EXPECT_EQ(info.code, 0) << info.output;
    for (const char* s :
         {"LAS 1.4, point format 6, LAZ (LASzip 3.4 r3)", "points:      1530",
          "compression: layered chunked, variable chunks", "LAZ chunks: 3", "M points/s"}) {
        EXPECT_NE(info.output.find(s), std::string::npos) << s << "\n" << info.output;
    }
    const std::string box = "636000,849000,636700,849500";  // about half of the points
    for (const char* ext : {"las", "laz"}) {
        const auto in = quote(data / (std::string("autzen-3.") + ext));
        const auto out = [&](const char* name) { return quote(dir / (std::string(ext) + name)); };
        for (const std::string& args :
             {"convert " + in + " -o " + out("_points.ply"),
              "reconstruct " + in + " -o " + out("_mesh.ply") + " --no-preview",
              "reconstruct " + in + " -o " + out("_tiled.ply") + " --no-preview --tile-size 400",
              "segment " + in + " -o " + out("_segments.ply"),
              "splat " + in + " -o " + out("_surface.vdb"),
              "reconstruct " + in + " -o " + out("_box.ply") + " --no-preview --box " + box,
              "reconstruct " + in + " -o " + out("_boxtiled.ply") +
                  " --no-preview --tile-size 300 --box " + box}) {
            const CliRun r = runCli(args);
            EXPECT_EQ(r.code, 0) << args << "\n" << r.output;
        }
    }
    for (const char* name :
         {"_points.ply", "_mesh.ply", "_tiled.ply", "_segments.ply", "_box.ply", "_boxtiled.ply"}) {
        EXPECT_EQ(test::readBytes(dir / (std::string("laz") + name)),
                  test::readBytes(dir / (std::string("las") + name)))
            << name;
    }
    EXPECT_LT(test::readBytes(dir / "laz_box.ply").size(),
              test::readBytes(dir / "laz_mesh.ply").size());
    const CliRun bad = runCli("info " + quote(data / "autzen-3.laz") + " --box 1,2,3");
    EXPECT_EQ(bad.code, 2);
    EXPECT_NE(bad.output.find("(option --box)"), std::string::npos) << bad.output;
}

TEST(Cli, ConvertRoundTripsPointsAndMeshes) {
    test::TempDir dir;
    const auto pts = test::randomPoints(500, 3, {632000, 4908000, 100}, 30);
    test::writeText(dir / "p.xyz", pts, {' ', false, false, true, false});
    ASSERT_EQ(runCli("convert " + quote(dir / "p.xyz") + " -o " + quote(dir / "p.ply")).code, 0);
    const CliRun info = runCli("info " + quote(dir / "p.ply"));
    EXPECT_NE(info.output.find("double x"), std::string::npos) << info.output;
    EXPECT_NE(info.output.find("normals"), std::string::npos) << info.output;

    const TriangleMesh mesh = test::randomMesh(40, 60, 4, true, false);
    writeMesh(mesh, dir / "m.ply");
    for (const char* ext : {"obj", "stl", "ply"}) {
        const auto target = dir / (std::string("m2.") + ext);
        ASSERT_EQ(runCli("convert " + quote(dir / "m.ply") + " -o " + quote(target)).code, 0);
        const CliRun m = runCli("info " + quote(target));
        EXPECT_NE(m.output.find("triangles:   60"), std::string::npos) << m.output;
    }
}

TEST(Cli, DemoWritesItsOutputsAndSaysWhere) {
    test::TempDir dir;
    const CliRun r = runCli("demo --points 20000 -o " + quote(dir / "demo"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("points:      20000"), std::string::npos) << r.output;
    for (const char* f :
         {"demo_points.ply", "demo_mesh.ply", "demo_surface.vdb", "demo_report.json"}) {
        EXPECT_NE(r.output.find((dir / "demo" / f).string()), std::string::npos) << f;
        EXPECT_TRUE(std::filesystem::exists(dir / "demo" / f)) << f;
    }
}

namespace {

std::filesystem::path writeSphereVdb(const test::TempDir& dir, const std::string& name) {
    initializeOpenVdb();
    auto a = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(20.0f, openvdb::Vec3f(0.3f),
                                                                      0.5f, 3.0f);
    a->setName("surface");
    auto b = openvdb::tools::createLevelSetSphere<openvdb::DoubleGrid>(5.0f, openvdb::Vec3f(30.0f),
                                                                       0.5f, 3.0f);
    b->setName("pebble");
    auto v = openvdb::Vec3SGrid::create();
    v->setName("velocity");
    const auto path = dir / name;
    writeVdbFile({a, b, v}, path);
    return path;
}

}  // namespace

TEST(CliMesh, MeshesALevelSetIntoAClosedMeshThatCheckAccepts) {
    test::TempDir dir;
    const auto vdb = writeSphereVdb(dir, "s.vdb");
    const CliRun r = runCli("mesh " + quote(vdb) + " -o " + quote(dir / "s.ply") + " --report " +
                            quote(dir / "r.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("meshed surface"), std::string::npos) << r.output;
    EXPECT_NE(test::readBytes(dir / "r.json").find("\"active_voxels\""), std::string::npos);
    const CliRun c = runCli("check --json " + quote(dir / "s.ply"));
    EXPECT_EQ(c.code, 0) << c.output;
    EXPECT_NE(c.output.find("\"euler_characteristic\": 2"), std::string::npos) << c.output;
    EXPECT_NE(c.output.find("\"closed\": true"), std::string::npos) << c.output;
    const CliRun text = runCli("check " + quote(dir / "s.ply"));
    EXPECT_NE(text.output.find("manifold:               true"), std::string::npos) << text.output;
    // Fitted vertices: the same triangles, closed, in other places; an unknown placement is a
    // usage error.
    ASSERT_EQ(runCli("mesh " + quote(vdb) + " --vertices fitted -o " + quote(dir / "f.ply")).code,
              0);
    const TriangleMesh linear = readMesh(dir / "s.ply"), fitted = readMesh(dir / "f.ply");
    EXPECT_EQ(linear.triangles, fitted.triangles);
    EXPECT_NE(linear.positions, fitted.positions);
    EXPECT_TRUE(checkMesh(fitted).closed());
    EXPECT_EQ(runCli("mesh " + quote(vdb) + " --vertices cubic -o " + quote(dir / "c.ply")).code,
              1);
    EXPECT_FALSE(std::filesystem::exists(dir / "c.ply"));
    // The signs-only topology: a sphere has no ambiguous cube, so the same mesh; an unknown
    // name is a usage error.
    ASSERT_EQ(runCli("mesh " + quote(vdb) + " --topology fast -o " + quote(dir / "t.ply")).code, 0);
    EXPECT_EQ(readMesh(dir / "t.ply").triangles, linear.triangles);
    EXPECT_EQ(runCli("mesh " + quote(vdb) + " --topology mc33 -o " + quote(dir / "u.ply")).code, 1);
    EXPECT_FALSE(std::filesystem::exists(dir / "u.ply"));
}

TEST(CliMesh, GridSelectionAndErrors) {
    test::TempDir dir;
    const auto vdb = writeSphereVdb(dir, "s.vdb");
    EXPECT_EQ(runCli("mesh " + quote(vdb) + " --grid pebble -o " + quote(dir / "p.obj")).code, 0);
    const CliRun missing = runCli("mesh " + quote(vdb) + " --grid nope -o " + quote(dir / "n.ply"));
    EXPECT_EQ(missing.code, 2);
    EXPECT_NE(missing.output.find("'pebble' (double)"), std::string::npos) << missing.output;
    const CliRun vector =
        runCli("mesh " + quote(vdb) + " --grid velocity -o " + quote(dir / "n.ply"));
    EXPECT_EQ(vector.code, 2);
    EXPECT_NE(vector.output.find("only float and double"), std::string::npos) << vector.output;
    EXPECT_EQ(
        runCli("mesh " + quote(vdb) + " --grid surface --all -o " + quote(dir / "n.ply")).code, 1);
    EXPECT_EQ(runCli("mesh " + quote(dir / "none.vdb") + " -o " + quote(dir / "n.ply")).code, 3);
    test::writeBytes(dir / "fake.vdb", "not a vdb file at all");
    const CliRun fake = runCli("mesh " + quote(dir / "fake.vdb") + " -o " + quote(dir / "n.ply"));
    EXPECT_EQ(fake.code, 2) << fake.output;
    EXPECT_EQ(runCli("mesh " + quote(vdb) + " -o " + quote(dir / "n.off")).code, 2);
    EXPECT_FALSE(std::filesystem::exists(dir / "n.ply"));

    ASSERT_EQ(runCli("mesh " + quote(vdb) + " --all -o " + quote(dir / "all.ply")).code, 0);
    const TriangleMesh all = readMesh(dir / "all.ply");
    ASSERT_EQ(all.segments.size(), all.triangleCount());
    EXPECT_EQ(std::count(all.segments.begin(), all.segments.end(), 1) > 0, true);
    EXPECT_EQ(checkMesh(all).components, 2u);
}

TEST(CliMesh, AStreamedPlyHoldsTheBytesOfTheMeshWrittenWhole) {
    // `mesh` streams a PLY of one grid into its file as marching cubes makes it; the file
    // must be the one writeMesh() gives for the whole mesh, for float and double grids.
    test::TempDir dir;
    const auto vdb = writeSphereVdb(dir, "s.vdb");
    const openvdb::GridPtrVec grids = readVdbFile(vdb);
    for (const char* name : {"surface", "pebble"}) {
        const auto streamed = dir / (std::string(name) + "_streamed.ply");
        const auto whole = dir / (std::string(name) + "_whole.ply");
        ASSERT_EQ(runCli("mesh " + quote(vdb) + " --grid " + name + " -o " + quote(streamed)).code,
                  0);
        for (const auto& g : grids) {
            if (g->getName() != name) continue;
            if (auto f = openvdb::GridBase::grid<openvdb::FloatGrid>(g)) {
                writeMesh(extractSurface(*f), whole);
            } else {
                writeMesh(extractSurface(*openvdb::GridBase::grid<openvdb::DoubleGrid>(g)), whole);
            }
        }
        const std::string bytes = test::readBytes(streamed);
        EXPECT_GT(bytes.size(), 1000u) << name;
        EXPECT_EQ(bytes, test::readBytes(whole)) << name;
    }
}

TEST(CliMesh, SimplifyGivesAClosedMeshWithinTheErrorAndRefusesNonsense) {
    test::TempDir dir;
    const auto vdb = writeSphereVdb(dir, "s.vdb");
    ASSERT_EQ(runCli("mesh " + quote(vdb) + " -o " + quote(dir / "full.ply")).code, 0);
    // A quarter of a voxel (0.5): 0.125 world units.
    const CliRun r = runCli("mesh " + quote(vdb) + " --simplify 0.25v -o " + quote(dir / "s.ply") +
                            " --report " + quote(dir / "r.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    const std::string report = test::readBytes(dir / "r.json");
    EXPECT_NE(report.find("\"simplify\""), std::string::npos) << report;
    EXPECT_NE(report.find("\"triangles_before_simplify\""), std::string::npos) << report;
    const TriangleMesh full = readMesh(dir / "full.ply"), simple = readMesh(dir / "s.ply");
    EXPECT_LT(simple.triangleCount() * 4, full.triangleCount());
    const MeshCheck c = checkMesh(simple);
    EXPECT_TRUE(c.closed() && c.manifold() && c.oriented());
    EXPECT_EQ(c.eulerCharacteristic, 2);
    // The bound holds at the input's vertices (Simplify.h); `check` also samples inside the
    // triangles, a sampled surface between vertices the bound holds at.
    const MeshDistance d = compareMeshes(simple, full);
    EXPECT_LE(d.referenceToMesh, 0.125 * 1.05);
    // The same in world units; then values that are no error.
    ASSERT_EQ(runCli("mesh " + quote(vdb) + " --simplify 0.125 -o " + quote(dir / "w.ply")).code,
              0);
    EXPECT_EQ(test::readBytes(dir / "w.ply"), test::readBytes(dir / "s.ply"));
    for (const char* bad : {"0", "-1", "x", "1vv", "nan", "v"}) {
        const CliRun b =
            runCli("mesh " + quote(vdb) + " --simplify " + bad + " -o " + quote(dir / "b.ply"));
        EXPECT_EQ(b.code, 1) << bad << ": " << b.output;
    }
    EXPECT_EQ(
        runCli("mesh " + quote(vdb) + " --simplify 1 --target-ratio 2 -o " + quote(dir / "b.ply"))
            .code,
        1);
    EXPECT_FALSE(std::filesystem::exists(dir / "b.ply"));
}

TEST(CliMesh, OneAndTwoThreadsWriteIdenticalFiles) {
    test::TempDir dir;
    const auto vdb = writeSphereVdb(dir, "s.vdb");
    ASSERT_EQ(runCli("mesh " + quote(vdb) + " --threads 1 -o " + quote(dir / "1.ply")).code, 0);
    ASSERT_EQ(runCli("mesh " + quote(vdb) + " --threads 2 -o " + quote(dir / "2.ply")).code, 0);
    EXPECT_EQ(test::readBytes(dir / "1.ply"), test::readBytes(dir / "2.ply"));
}

TEST(CliCheck, OpenMeshesExitWithSixAndDistancesAreReported) {
    test::TempDir dir;
    TriangleMesh open;
    open.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    open.triangles = {{0, 1, 2}};
    writeMesh(open, dir / "open.obj");
    const CliRun c =
        runCli("check --json " + quote(dir / "open.obj") + " --ref " + quote(dir / "open.obj"));
    EXPECT_EQ(c.code, 6) << c.output;
    EXPECT_NE(c.output.find("\"boundary_edges\": 3"), std::string::npos) << c.output;
    EXPECT_NE(c.output.find("\"f_score\": 1.0"), std::string::npos) << c.output;
    EXPECT_EQ(runCli("check " + quote(dir / "missing.obj")).code, 3);
}

TEST(CliReconstruct, PointsWithNormalsBecomeAMeshAndALevelSet) {
    test::TempDir dir;
    // A sampled box-like cloud: the demo scene's sphere and buildings, small.
    const CliRun demo = runCli("demo --points 60000 -o " + quote(dir / "demo"));
    ASSERT_EQ(demo.code, 0) << demo.output;
    for (const char* f :
         {"demo_points.ply", "demo_mesh.ply", "demo_surface.vdb", "demo_report.json"}) {
        EXPECT_TRUE(std::filesystem::exists(dir / "demo" / f)) << f;
    }
    const auto points = dir / "demo" / "demo_points.ply";
    const CliRun r =
        runCli("reconstruct " + quote(points) + " -o " + quote(dir / "m.obj") + " --vdb " +
               quote(dir / "m.vdb") + " --voxel 0.25 --report " + quote(dir / "r.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("voxel 0.25"), std::string::npos) << r.output;
    const std::string report = test::readBytes(dir / "r.json");
    for (const char* key : {"\"splat\"", "\"extract\"", "\"close_gaps\"", "\"holes_filled\"",
                            "\"voxel_size\": 0.25", "\"peak_rss_bytes\""}) {
        EXPECT_NE(report.find(key), std::string::npos) << key;
    }
    const TriangleMesh m = readMesh(dir / "m.obj");
    EXPECT_GT(m.triangleCount(), 1000u);
    // Georeferenced: the mesh sits at the scene's true coordinates.
    EXPECT_NEAR(m.bounds().min[0], 632000.0, 1.0);
    EXPECT_EQ(runCli("mesh " + quote(dir / "m.vdb") + " -o " + quote(dir / "again.ply")).code, 0);
    EXPECT_EQ(runCli("splat " + quote(points) + " --voxel 0.25 -o " + quote(dir / "s.vdb")).code,
              0);
    EXPECT_EQ(test::readBytes(dir / "s.vdb").substr(0, 8),
              test::readBytes(dir / "m.vdb").substr(0, 8));
    // --keep-gaps: marching cubes' mesh of the level set as it is, which `mesh` makes too.
    const CliRun k =
        runCli("reconstruct " + quote(points) + " -o " + quote(dir / "k.ply") +
               " --voxel 0.25 --keep-gaps --no-preview --report " + quote(dir / "k.json"));
    ASSERT_EQ(k.code, 0) << k.output;
    EXPECT_EQ(test::readBytes(dir / "k.json").find("close_gaps"), std::string::npos);
    const TriangleMesh kept = readMesh(dir / "k.ply"), again = readMesh(dir / "again.ply");
    EXPECT_EQ(kept.triangleCount(), again.triangleCount());
    EXPECT_EQ(kept.vertexCount(), again.vertexCount());
}

TEST(Cli, TheHeapIsMimallocOnLargePagesWithAnArenaWhenAskedFor) {
    test::TempDir dir;
    test::writeText(dir / "p.xyz", test::randomPoints(2000, 3));
    const CliRun plain = runCli("convert " + quote(dir / "p.xyz") + " -o " + quote(dir / "a.ply"));
    ASSERT_EQ(plain.code, 0) << plain.output;
    const std::string reconstruct = "reconstruct " + quote(dir / "a.ply") + " --no-preview -o " +
                                    quote(dir / "m.ply") + " --report " + quote(dir / "r.json");
    auto heap = [&](const std::string& env) {
        const CliRun run = runCli(reconstruct, env);
        EXPECT_EQ(run.code, 0) << run.output;
        const std::string report = test::readBytes(dir / "r.json");
        const auto at = report.find("\"heap\": \"");
        if (at == std::string::npos) return std::string("(no heap in the report)");
        const auto from = at + 9;
        return report.substr(from, report.find('"', from) - from);
    };
#if VDBRECON_MIMALLOC
    EXPECT_EQ(heap(""), "mimalloc, large pages");
    const std::string mesh = test::readBytes(dir / "m.ply");
    EXPECT_EQ(heap("VDBRECON_HUGE_PAGES=0"), "mimalloc");
    EXPECT_EQ(test::readBytes(dir / "m.ply"), mesh);  // the heap changes no result
    EXPECT_EQ(heap("VDBRECON_HEAP_ARENA=1"), "mimalloc, large pages, arena");
    EXPECT_EQ(test::readBytes(dir / "m.ply"), mesh);
    EXPECT_EQ(heap("VDBRECON_HEAP_ARENA=1 VDBRECON_HUGE_PAGES=0"), "mimalloc, arena");
    EXPECT_EQ(test::readBytes(dir / "m.ply"), mesh);
    // A setting of the user's is kept as it is.
    EXPECT_EQ(heap("MIMALLOC_LARGE_OS_PAGES=0"), "mimalloc");
    EXPECT_EQ(heap("MIMALLOC_LARGE_OS_PAGES=1"), "mimalloc, large pages");
    EXPECT_EQ(heap("MIMALLOC_RESERVE_OS_MEMORY=1GiB"), "mimalloc, large pages, arena");
    EXPECT_EQ(heap("VDBRECON_HEAP_ARENA=1 MIMALLOC_RESERVE_OS_MEMORY=0"), "mimalloc, large pages");
#else
    EXPECT_EQ(heap(""), "system");
#endif
}

// The large pages asked for are given, as the kernel counts them, with the arena and without.
// (mimalloc's own reservation of an arena, MIMALLOC_RESERVE_OS_MEMORY, loses the advice: its
// pages are 4 KiB ones.)
TEST(Cli, TheHeapIsOnHugePagesWhereTheKernelHasThem) {
    std::ifstream modeFile("/sys/kernel/mm/transparent_hugepage/enabled");
    std::string mode;
    std::getline(modeFile, mode);
    if (mode.find("[always]") == std::string::npos && mode.find("[madvise]") == std::string::npos)
        GTEST_SKIP() << "transparent huge pages are off or unknown here: '" << mode << "'";
#if !VDBRECON_MIMALLOC
    GTEST_SKIP() << "built without mimalloc";
#endif
    test::TempDir dir;
    test::writeText(dir / "p.xyz", test::randomPoints(20000, 5));
    for (const std::string env : {"", "VDBRECON_HEAP_ARENA=1"}) {
        const CliRun run = runCli("reconstruct " + quote(dir / "p.xyz") + " --no-preview -o " +
                                      quote(dir / "m.ply") + " --report " + quote(dir / "r.json"),
                                  env);
        ASSERT_EQ(run.code, 0) << run.output;
        const std::string report = test::readBytes(dir / "r.json");
        auto number = [&](const std::string& key) {
            const auto at = report.rfind("\"" + key + "\": ");
            return at == std::string::npos ? -1.0 : std::stod(report.substr(at + key.size() + 4));
        };
        const double huge = number("huge_page_bytes"), peak = number("peak_rss_bytes");
        ASSERT_GT(peak, 0) << report;
        // Much of what the run allocates; the rest is the libraries' code and data.
        EXPECT_GE(huge, peak / 8) << env << ": huge pages " << huge << " of a peak of " << peak;
    }
}

TEST(Cli, AnOutputThatIsTheInputIsRefusedAndTheInputKept) {
    test::TempDir dir;
    test::writeText(dir / "p.xyz", test::randomPoints(500, 3), {' ', false, false, true, false});
    ASSERT_EQ(runCli("convert " + quote(dir / "p.xyz") + " -o " + quote(dir / "a.ply")).code, 0);
    const std::string before = test::readBytes(dir / "a.ply");
    std::filesystem::create_directories(dir / "sub");
    const std::string same = quote(dir / "a.ply"), other = quote(dir / "sub" / ".." / "a.ply");
    for (const std::string& command :
         {"convert " + same + " -o " + same, "convert " + same + " -o " + other,
          "reconstruct " + same + " --voxel 0.1 -o " + other,
          "reconstruct " + same + " --voxel 0.1 --no-preview -o " + quote(dir / "m.ply") +
              " --vdb " + same,
          "reconstruct " + same + " --voxel 0.1 --no-preview -o " + quote(dir / "m.ply") +
              " --report " + same,
          "splat " + same + " --voxel 0.1 -o " + quote(dir / "s.vdb") + " --report " + other}) {
        const CliRun r = runCli(command);
        EXPECT_EQ(r.code, 2) << command << "\n" << r.output;
        EXPECT_NE(r.output.find("is the input file"), std::string::npos) << r.output;
        EXPECT_EQ(test::readBytes(dir / "a.ply"), before) << command;
    }
    EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
    EXPECT_FALSE(std::filesystem::exists(dir / "s.vdb"));
}

namespace {

// Temporary files (AtomicFile's ".NAME.tmp-PID-N") in @p folder.
std::vector<std::string> temporaries(const std::filesystem::path& folder) {
    std::vector<std::string> found;
    for (const auto& e : std::filesystem::directory_iterator(folder)) {
        const std::string name = e.path().filename().string();
        if (name.find(".tmp-") != std::string::npos) found.push_back(name);
    }
    return found;
}

}  // namespace

TEST(Cli, SignalsEndARunWithoutTemporaryFilesAndWithTheSignalsStatus) {
    test::TempDir dir;
    ASSERT_EQ(runCli("demo --points 600000 --no-preview -o " + quote(dir / "demo")).code, 0);
    const std::string points = (dir / "demo" / "demo_points.ply").string();
    std::filesystem::create_directories(dir / "out");
    for (const int sig : {SIGINT, SIGTERM}) {
        SCOPED_TRACE(sig);
        const std::string mesh = (dir / "out" / "m.ply").string();
        const std::string vdb = (dir / "out" / "m.vdb").string();
        const pid_t child = fork();
        ASSERT_GE(child, 0);
        if (child == 0) {
            std::freopen("/dev/null", "w", stdout);
            std::freopen("/dev/null", "w", stderr);
            ::signal(SIGINT, SIG_DFL);
            ::signal(SIGTERM, SIG_DFL);
            execl(VDBRECON_EXE, VDBRECON_EXE, "reconstruct", points.c_str(), "-o", mesh.c_str(),
                  "--vdb", vdb.c_str(), "--no-preview", static_cast<char*>(nullptr));
            _exit(127);
        }
        // The streamed mesh's temporary file appears before the points are read: signal the
        // run once it is there, while the work goes on.
        const auto start = std::chrono::steady_clock::now();
        while (temporaries(dir / "out").empty() &&
               std::chrono::steady_clock::now() - start < std::chrono::seconds(30)) {
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
        }
        ASSERT_FALSE(temporaries(dir / "out").empty()) << "the run made no temporary file";
        ::kill(child, sig);
        int status = 0;
        ASSERT_EQ(::waitpid(child, &status, 0), child);
        ASSERT_TRUE(WIFSIGNALED(status)) << "the run ended by itself, status " << status;
        EXPECT_EQ(WTERMSIG(status), sig);
        EXPECT_TRUE(temporaries(dir / "out").empty())
            << temporaries(dir / "out").front() << " of " << temporaries(dir / "out").size();
        EXPECT_FALSE(std::filesystem::exists(mesh));
        EXPECT_FALSE(std::filesystem::exists(vdb));
    }
}

TEST(CliReconstruct, AnEmptySurfaceExitsEightAndWritesNothingUnlessAllowed) {
    test::TempDir dir;
    // Collinear points: no normal has a plane, so no point shapes a surface.
    std::vector<test::TestPoint> line = test::randomPoints(300, 5);
    for (std::size_t i = 0; i < line.size(); ++i) line[i].position = {0.01 * double(i), 0, 0};
    test::writeText(dir / "line.xyz", line);
    const std::string run = "reconstruct " + quote(dir / "line.xyz") + " --voxel 0.05 -o " +
                            quote(dir / "m.ply") + " --vdb " + quote(dir / "m.vdb");
    const CliRun empty = runCli(run);
    EXPECT_EQ(empty.code, 8) << empty.output;
    EXPECT_NE(empty.output.find("the surface is empty"), std::string::npos) << empty.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
    EXPECT_FALSE(std::filesystem::exists(dir / "m.vdb"));
    EXPECT_FALSE(std::filesystem::exists(dir / "preview.png"));
    EXPECT_EQ(
        runCli("splat " + quote(dir / "line.xyz") + " --voxel 0.05 -o " + quote(dir / "s.vdb"))
            .code,
        8);
    EXPECT_FALSE(std::filesystem::exists(dir / "s.vdb"));
    // Tiled, the same rule, found before the merge writes anything; --resume --allow-empty
    // then writes the empty result from the finished tiles.
    const std::string tiled = run + " --tile-size 5";
    const CliRun emptyTiles = runCli(tiled);
    EXPECT_EQ(emptyTiles.code, 8) << emptyTiles.output;
    EXPECT_NE(emptyTiles.output.find("empty in every tile"), std::string::npos)
        << emptyTiles.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
    EXPECT_FALSE(std::filesystem::exists(dir / "m.vdb"));
    for (const std::string& name : dir.list()) {
        EXPECT_EQ(name.find(".m."), std::string::npos) << name;  // no temporary output
    }
    ASSERT_EQ(runCli(tiled + " --resume --allow-empty").code, 0);
    EXPECT_EQ(readMesh(dir / "m.ply").triangleCount(), 0u);
    std::filesystem::remove(dir / "m.ply");
    ASSERT_EQ(runCli(run + " --allow-empty").code, 0);
    EXPECT_EQ(readMesh(dir / "m.ply").triangleCount(), 0u);
    // mesh: an isovalue no voxel reaches; the message prints it as a number, not 309 digits.
    const auto vdb = writeSphereVdb(dir, "s.vdb");
    const CliRun iso =
        runCli("mesh " + quote(vdb) + " --isovalue 1e308 -o " + quote(dir / "i.ply"));
    EXPECT_EQ(iso.code, 8) << iso.output;
    EXPECT_NE(iso.output.find("1e+308"), std::string::npos) << iso.output;
    EXPECT_LT(iso.output.size(), 400u) << iso.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "i.ply"));
    EXPECT_EQ(
        runCli("mesh " + quote(vdb) + " --isovalue 1e308 --allow-empty -o " + quote(dir / "i.ply"))
            .code,
        0);
}

TEST(CliReconstruct, DegenerateCloudsGiveClearErrorsOrASaneSheet) {
    test::TempDir dir;
    auto write = [&](const std::string& name, const std::vector<Vec3d>& points) {
        std::vector<test::TestPoint> pts = test::randomPoints(points.size(), 9);
        for (std::size_t i = 0; i < pts.size(); ++i) pts[i].position = points[i];
        test::writeText(dir / name, pts);
        return quote(dir / name);
    };
    const std::string single = write("single.xyz", {{1, 2, 3}});
    const std::string same = write("same.xyz", std::vector<Vec3d>(50, Vec3d{5, 5, 5}));
    for (const std::string& in : {single, same}) {
        // No extent to derive a voxel from: an input error naming the option to give.
        const CliRun noVoxel = runCli("reconstruct " + in + " -o " + quote(dir / "o.ply"));
        EXPECT_EQ(noVoxel.code, 2) << noVoxel.output;
        EXPECT_NE(noVoxel.output.find("all points coincide"), std::string::npos) << noVoxel.output;
        // With one, no normal can be estimated: an empty result.
        const CliRun withVoxel =
            runCli("reconstruct " + in + " --voxel 0.1 -o " + quote(dir / "o.ply"));
        EXPECT_EQ(withVoxel.code, 8) << withVoxel.output;
        EXPECT_FALSE(std::filesystem::exists(dir / "o.ply"));
    }
    // Coplanar points: one open sheet in their plane.
    std::vector<Vec3d> plane;
    for (int i = 0; i < 60; ++i) {
        for (int j = 0; j < 60; ++j) plane.push_back({0.1 * i, 0.1 * j, 2.0});
    }
    const CliRun flat =
        runCli("reconstruct " + write("plane.xyz", plane) + " -o " + quote(dir / "p.ply"));
    ASSERT_EQ(flat.code, 0) << flat.output;
    const TriangleMesh m = readMesh(dir / "p.ply");
    const MeshCheck c = checkMesh(m);
    EXPECT_EQ(c.components, 1u);
    EXPECT_GT(c.boundaryEdges, 0u);
    EXPECT_EQ(c.nonManifoldEdges, 0u);
    for (std::size_t v = 0; v < m.vertexCount(); ++v) {
        ASSERT_NEAR(m.world(v)[2], 2.0, 0.05) << v;
    }
}

TEST(CliReconstruct, VoxelsTooFineForTheMemoryOrTheLatticeStopAtOnce) {
    test::TempDir dir;
    // 100 k points 0.07 apart on average, in a box of 10: a voxel of 1e-9 would make a grid
    // 1e10 voxels across; 1e-5 is below OpenVDB's transforms; a tenth of the spacing under a
    // 60 MB limit (enough for the points untiled) needs more. Each stops before any grid is made.
    test::writeText(dir / "p.xyz", test::randomPoints(100000, 4), {' ', false, false, true, false});
    const std::string base = "reconstruct " + quote(dir / "p.xyz") + " --no-preview -o " +
                             quote(dir / "m.ply") + " --voxel ";
    const auto start = std::chrono::steady_clock::now();
    const CliRun lattice = runCli(base + "1e-9");
    EXPECT_EQ(lattice.code, 4) << lattice.output;
    EXPECT_NE(lattice.output.find("voxels across"), std::string::npos) << lattice.output;
    const CliRun transform = runCli(base + "1e-5");
    EXPECT_EQ(transform.code, 2) << transform.output;
    EXPECT_NE(transform.output.find("--voxel"), std::string::npos) << transform.output;
    const CliRun memory = runCli(base + "0.007 --memory-limit 60M");
    EXPECT_EQ(memory.code, 4) << memory.output;
    EXPECT_NE(memory.output.find("over the memory limit"), std::string::npos) << memory.output;
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(20));
    EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
}

TEST(CliReconstruct, FileNormalsThatAreAllUnusableAreEstimated) {
    test::TempDir dir;
    // A sphere whose file normals are all zero: estimated and propagated instead, one closed
    // surface.
    std::vector<test::TestPoint> points = test::randomPoints(20000, 9);
    for (auto& p : points) {
        const double len = std::sqrt(p.position[0] * p.position[0] + p.position[1] * p.position[1] +
                                     p.position[2] * p.position[2]);
        for (int a = 0; a < 3; ++a) p.position[a] *= 3.0 / len;
        p.normal = {0.0f, 0.0f, 0.0f};
    }
    test::writePly(dir / "zero.ply", points);
    const CliRun r = runCli("reconstruct " + quote(dir / "zero.ply") + " --voxel 0.1 -o " +
                            quote(dir / "m.ply") + " --no-preview");
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("estimating them instead"), std::string::npos) << r.output;
    const MeshCheck c = checkMesh(readMesh(dir / "m.ply"));
    EXPECT_EQ(c.boundaryEdges, 0u);
    EXPECT_EQ(c.components, 1u);
}

TEST(CliReconstruct, InputWithoutNormalsAndBadOptionsAreRefused) {
    test::TempDir dir;
    test::writeText(dir / "p.xyz", test::randomPoints(100, 1));
    const CliRun r =
        runCli("reconstruct " + quote(dir / "p.xyz") + " --orient keep -o " + quote(dir / "m.ply"));
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.output.find("no normals"), std::string::npos) << r.output;
    test::writeText(dir / "n.xyz", test::randomPoints(100, 1), {' ', false, false, true, false});
    EXPECT_EQ(runCli("reconstruct " + quote(dir / "n.xyz") + " --orient sideways -o " +
                     quote(dir / "m.ply"))
                  .code,
              2);
    EXPECT_EQ(runCli("reconstruct " + quote(dir / "n.xyz") + " --orient sensor -o " +
                     quote(dir / "m.ply"))
                  .code,
              2);
    EXPECT_EQ(runCli("reconstruct " + quote(dir / "n.xyz") +
                     " --orient sensor:0,0,50 --voxel 0.5 -o " + quote(dir / "m.ply"))
                  .code,
              0);
    EXPECT_EQ(runCli("splat " + quote(dir / "n.xyz") + " -o " + quote(dir / "s.ply")).code, 2);
    EXPECT_EQ(runCli("reconstruct " + quote(dir / "p.xyz") +
                     " --method spheres --voxel 0.5 --smooth 1 -o " + quote(dir / "spheres.ply"))
                  .code,
              0);
    EXPECT_EQ(
        runCli("reconstruct " + quote(dir / "p.xyz") + " --method blobs -o " + quote(dir / "b.ply"))
            .code,
        1);
    EXPECT_EQ(runCli("reconstruct " + quote(dir / "n.xyz") + " -o " + quote(dir / "m.off")).code,
              2);
    const CliRun holes = runCli("reconstruct " + quote(dir / "p.xyz") +
                                " --method spheres --fill-holes 4 -o " + quote(dir / "h.ply"));
    EXPECT_EQ(holes.code, 2);
    EXPECT_NE(holes.output.find("--fill-holes"), std::string::npos) << holes.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "h.ply"));
    EXPECT_EQ(runCli("reconstruct " + quote(dir / "n.xyz") + " --fill-holes -1 -o " +
                     quote(dir / "h.ply"))
                  .code,
              1);
    // A voxel size that is not a positive, finite number is refused, not replaced by the
    // automatic one; thread counts past what TBB can start are refused, not crashed on.
    for (const char* voxel : {"0", "-1", "nan", "inf", "-inf", "1e400"}) {
        const CliRun bad = runCli("reconstruct " + quote(dir / "n.xyz") + " --voxel " + voxel +
                                  " -o " + quote(dir / "v.ply"));
        EXPECT_EQ(bad.code, 1) << voxel << ": " << bad.output;
        EXPECT_NE(bad.output.find("--voxel"), std::string::npos) << bad.output;
    }
    for (const char* command : {"reconstruct", "splat"}) {
        const CliRun many = runCli(std::string(command) + " " + quote(dir / "n.xyz") +
                                   " --voxel 0.5 --threads 100000 -o " + quote(dir / "t.ply"));
        EXPECT_EQ(many.code, 1) << many.output;
        EXPECT_NE(many.output.find("--threads"), std::string::npos) << many.output;
    }
    EXPECT_FALSE(std::filesystem::exists(dir / "v.ply"));
    EXPECT_FALSE(std::filesystem::exists(dir / "t.ply"));
    EXPECT_EQ(runCli("reconstruct " + quote(dir / "n.xyz") + " --voxel 0.5 --threads 1024 -o " +
                     quote(dir / "t.ply"))
                  .code,
              0);
}

TEST(CliSegment, DemoPointsGetOneClusterPerPlaneInFileOrder) {
    test::TempDir dir;
    ASSERT_EQ(runCli("demo --points 60000 --noise 0.002 -o " + quote(dir / "demo")).code, 0);
    const auto points = dir / "demo" / "demo_points.ply";
    const CliRun r =
        runCli("segment " + quote(points) + " -o " + quote(dir / "seg.ply") + " --polygons " +
               quote(dir / "poly.obj") + " --report " + quote(dir / "r.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    Report ignored;
    const PointCloud in = readPointCloud(points, {}, ignored);
    const PointCloud out = readPointCloud(dir / "seg.ply", {}, ignored);
    ASSERT_EQ(out.size(), in.size());
    ASSERT_EQ(out.labels.size(), in.size());
    for (std::size_t i = 0; i < in.size(); i += 997)
        ASSERT_LT(std::abs(out.world(i)[0] - in.world(i)[0]), 1e-6);
    // The demo's ground and its four buildings' roofs and walls: each labelled plane of the
    // input (label 0 ground, 1-4 buildings) is mostly one cluster.
    std::map<std::pair<int, int>, std::size_t> overlap;
    std::map<int, std::size_t> truthSize;
    for (std::size_t i = 0; i < in.size(); ++i) {
        if (in.labels[i] > 4) continue;  // the sphere
        ++truthSize[in.labels[i]];
        if (out.labels[i] > 0) ++overlap[{in.labels[i], out.labels[i]}];
    }
    std::size_t best = 0;
    for (const auto& [key, n] : overlap) {
        if (key.first == 0) best = std::max(best, n);
    }
    EXPECT_GE(double(best) / double(truthSize[0]), 0.95);
    const std::string report = test::readBytes(dir / "r.json");
    for (const char* key : {"\"clusters\": [", "\"normal\"", "\"offset\"", "\"rms\"", "\"segment\"",
                            "\"area\"", "\"polygons\"", "\"outer\""}) {
        EXPECT_NE(report.find(key), std::string::npos) << key;
    }
    // The polygons: one planar part per cluster, a few triangles each, at the true coordinates.
    const TriangleMesh poly = readMesh(dir / "poly.obj");
    EXPECT_GE(poly.triangleCount(), 2u * 15);
    EXPECT_LE(poly.triangleCount(), 20u * 21);
    EXPECT_NEAR(poly.bounds().min[0], 632000.0, 1.0);
    EXPECT_EQ(runCli("segment " + quote(points) + " -o " + quote(dir / "seg.txt")).code, 2);
    EXPECT_FALSE(std::filesystem::exists(dir / "seg.txt"));
    EXPECT_EQ(runCli("segment " + quote(dir / "missing.ply") + " -o " + quote(dir / "x.ply")).code,
              3);
    EXPECT_EQ(runCli("segment " + quote(points) + " --angle 95 -o " + quote(dir / "x.ply")).code,
              1);
}

TEST(CliHull, ConvexIsClosedConcaveIsPlanarAndFlatInputIsRefused) {
    test::TempDir dir;
    ASSERT_EQ(runCli("demo --points 30000 --noise 0.002 -o " + quote(dir / "demo")).code, 0);
    const auto points = dir / "demo" / "demo_points.ply";
    const CliRun convex =
        runCli("hull " + quote(points) + " --convex -o " + quote(dir / "convex.ply"));
    ASSERT_EQ(convex.code, 0) << convex.output;
    const TriangleMesh hull = readMesh(dir / "convex.ply");
    const MeshCheck c = checkMesh(hull);
    EXPECT_TRUE(c.closed() && c.manifold() && c.oriented());
    // The demo block spans 60 x 60 m on the ground; its hull sits at the true coordinates.
    EXPECT_NEAR(hull.bounds().max[0] - hull.bounds().min[0], 60.0, 0.5);
    EXPECT_NEAR(hull.bounds().min[0], 632000.0, 1.0);
    ASSERT_EQ(runCli("hull " + quote(points) + " --concave -o " + quote(dir / "concave.obj")).code,
              0);
    EXPECT_GE(readMesh(dir / "concave.obj").triangleCount(), 2u * 15);
    EXPECT_EQ(runCli("hull " + quote(points) + " -o " + quote(dir / "none.ply")).code, 1);
    // A flat patch has no convex volume: exit 2 and no file.
    std::string flat;
    for (int i = 0; i < 400; ++i)
        flat += std::to_string(i % 20) + " " + std::to_string(i / 20) + " 0\n";
    test::writeBytes(dir / "flat.xyz", flat);
    const CliRun refused =
        runCli("hull " + quote(dir / "flat.xyz") + " --convex -o " + quote(dir / "flat.ply"));
    EXPECT_EQ(refused.code, 2);
    EXPECT_NE(refused.output.find("flat.xyz"), std::string::npos) << refused.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "flat.ply"));
}

TEST(CliVdb, GridsCarryMetadataSitAtTrueCoordinatesAndOpenInOpenVdbTools) {
    test::TempDir dir;
    ASSERT_EQ(runCli("demo --points 40000 --noise 0.002 -o " + quote(dir / "demo")).code, 0);
    const auto points = quote(dir / "demo" / "demo_points.ply");
    ASSERT_EQ(runCli("reconstruct " + points + " --voxel 0.25 -o " + quote(dir / "m.ply") +
                     " --vdb " + quote(dir / "geo.vdb"))
                  .code,
              0);
    ASSERT_EQ(runCli("reconstruct " + points + " --voxel 0.25 -o " + quote(dir / "m.ply") +
                     " --vdb " + quote(dir / "local.vdb") + " --local --half --vdb-compression zip")
                  .code,
              0);
    auto geo = openvdb::gridPtrCast<openvdb::FloatGrid>(readVdbFile(dir / "geo.vdb").at(0));
    auto local = openvdb::gridPtrCast<openvdb::FloatGrid>(readVdbFile(dir / "local.vdb").at(0));
    ASSERT_TRUE(geo && local);
    EXPECT_EQ(geo->getGridClass(), openvdb::GRID_LEVEL_SET);
    EXPECT_EQ(geo->metaValue<std::string>("creator").rfind("vdbrecon ", 0), 0u);
    EXPECT_EQ(geo->metaValue<std::string>("source_file"), "demo_points.ply");
    EXPECT_EQ(geo->metaValue<double>("voxel_size"), 0.25);
    EXPECT_EQ(geo->metaValue<double>("band_width_voxels"), 3.0);
    // The demo's ground is the plane z = 120 at x, y in 632000 + [0, 60]: the georeferenced
    // grid's zero crossing is there in world coordinates.
    const openvdb::Vec3d ground(632007.0, 4908052.0, 120.0);
    const openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> at(*geo);
    EXPECT_LT(std::abs(at.wsSample(ground)), 0.3 * 0.25);
    // --local: the same lattice at the origin, the offset as metadata; both agree within 1 mm.
    const openvdb::Vec3d offset = local->metaValue<openvdb::Vec3d>("world_offset");
    for (const openvdb::Coord c :
         {openvdb::Coord(0), openvdb::Coord(100, -40, 7), openvdb::Coord(-200, 300, -5)}) {
        const openvdb::Vec3d a = geo->indexToWorld(c), b = local->indexToWorld(c) + offset;
        EXPECT_LT((a - b).length(), 1e-3) << c;
    }
    EXPECT_TRUE(local->saveFloatAsHalf());
    const CliRun info = runCli("info " + quote(dir / "geo.vdb"));
    ASSERT_EQ(info.code, 0) << info.output;
    for (const char* key :
         {"surface (level set, float)", "creator:", "source_file:", "leaf nodes"}) {
        EXPECT_NE(info.output.find(key), std::string::npos) << key << "\n" << info.output;
    }
    // OpenVDB's own lister, where installed (Debian's libopenvdb-tools).
    if (std::system("command -v vdb_print > /dev/null 2>&1") == 0) {
        const std::string cmd =
            "vdb_print -l " + quote(dir / "geo.vdb") + " > " + quote(dir / "print.txt") + " 2>&1";
        ASSERT_EQ(std::system(cmd.c_str()), 0);
        const std::string listed = test::readBytes(dir / "print.txt");
        EXPECT_NE(listed.find("Name: surface"), std::string::npos) << listed;
        EXPECT_NE(listed.find("class: level set"), std::string::npos) << listed;
    }
}

TEST(CliRender, PicturesOfMeshesLevelSetsAndFogAndPreviewsBesideMeshes) {
    test::TempDir dir;
    const CliRun demo = runCli("demo --points 30000 -o " + quote(dir / "demo"));
    ASSERT_EQ(demo.code, 0) << demo.output;
    EXPECT_TRUE(std::filesystem::exists(dir / "demo" / "preview.png"));
    ASSERT_EQ(runCli("render " + quote(dir / "demo" / "demo_surface.vdb") + " -o " +
                     quote(dir / "ls.exr") + " --size 320x240 --view top")
                  .code,
              0);
    ASSERT_EQ(runCli("render " + quote(dir / "demo" / "demo_mesh.ply") + " -o " +
                     quote(dir / "m.png") + " --color height")
                  .code,
              0);
    EXPECT_GT(std::filesystem::file_size(dir / "m.png"), 1000u);
    EXPECT_GT(std::filesystem::file_size(dir / "ls.exr"), 1000u);
    // A fog volume (1 inside, 0 outside) made by OpenVDB's own tools, at isovalue 0.5.
    initializeOpenVdb();
    auto fog = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0.0f),
                                                                        0.05f, 3.0f);
    openvdb::tools::sdfToFogVolume(*fog);
    writeVdbFile({fog}, dir / "fog.vdb");
    const CliRun f =
        runCli("render " + quote(dir / "fog.vdb") + " --isovalue 0.5 -o " + quote(dir / "fog.png"));
    ASSERT_EQ(f.code, 0) << f.output;
    EXPECT_EQ(f.output.find(" 0 of them"), std::string::npos) << f.output;
    // A double-precision level set, the float sphere's values copied over: meshed, then drawn.
    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        1.0f, openvdb::Vec3f(0.0f), 0.05f, 3.0f);
    auto dbl = openvdb::DoubleGrid::create(sphere->background());
    dbl->setTransform(sphere->transform().copy());
    dbl->setGridClass(openvdb::GRID_LEVEL_SET);
    auto acc = dbl->getAccessor();
    for (auto it = sphere->cbeginValueOn(); it; ++it) acc.setValue(it.getCoord(), *it);
    openvdb::tools::signedFloodFill(dbl->tree());
    writeVdbFile({dbl}, dir / "double.vdb");
    const CliRun d =
        runCli("render " + quote(dir / "double.vdb") + " -o " + quote(dir / "double.png"));
    ASSERT_EQ(d.code, 0) << d.output;
    EXPECT_EQ(d.output.find(" 0 of them"), std::string::npos) << d.output;
    // reconstruct writes preview.png beside the mesh, unless told not to.
    const auto points = quote(dir / "demo" / "demo_points.ply");
    std::filesystem::create_directories(dir / "a");
    std::filesystem::create_directories(dir / "b");
    ASSERT_EQ(
        runCli("reconstruct " + points + " --voxel 0.3 -o " + quote(dir / "a" / "m.ply")).code, 0);
    EXPECT_TRUE(std::filesystem::exists(dir / "a" / "preview.png"));
    ASSERT_EQ(runCli("reconstruct " + points + " --voxel 0.3 --no-preview -o " +
                     quote(dir / "b" / "m.ply"))
                  .code,
              0);
    EXPECT_FALSE(std::filesystem::exists(dir / "b" / "preview.png"));
    // Bad requests: exit 2 and no file.
    EXPECT_EQ(
        runCli("render " + quote(dir / "demo" / "demo_mesh.ply") + " -o " + quote(dir / "x.jpg"))
            .code,
        2);
    EXPECT_EQ(runCli("render " + quote(dir / "demo" / "demo_mesh.ply") + " --size 0x5 -o " +
                     quote(dir / "x.png"))
                  .code,
              2);
    EXPECT_FALSE(std::filesystem::exists(dir / "x.png"));
    EXPECT_EQ(runCli("render " + quote(dir / "missing.vdb") + " -o " + quote(dir / "x.png")).code,
              3);
}

TEST(CliTiles, StoppedRunsExitSevenAndResumeToTheUninterruptedMesh) {
    test::TempDir dir;
    ASSERT_EQ(runCli("demo --city 60000 --no-preview -o " + quote(dir / "city.ply")).code, 0);
    const std::string in = quote(dir / "city.ply");
    const CliRun whole = runCli("reconstruct " + in + " -o " + quote(dir / "whole.ply") +
                                " --tile-size 20 --voxel 0.25");
    ASSERT_EQ(whole.code, 0) << whole.output;
    EXPECT_NE(whole.output.find("tiles of 20"), std::string::npos) << whole.output;
    EXPECT_NE(whole.output.find("tiles: "), std::string::npos)
        << "progress lines on a pipe: " << whole.output;

    const std::string part =
        "reconstruct " + in + " -o " + quote(dir / "part.ply") + " --tile-size 20 --voxel 0.25";
    const CliRun stopped = runCli(part + " --max-tiles 2");
    EXPECT_EQ(stopped.code, 7) << stopped.output;
    EXPECT_NE(stopped.output.find("--resume"), std::string::npos) << stopped.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "part.ply"));
    const CliRun resumed = runCli(part + " --resume");
    ASSERT_EQ(resumed.code, 0) << resumed.output;
    std::ifstream a(dir / "whole.ply", std::ios::binary), b(dir / "part.ply", std::ios::binary);
    const std::string wa((std::istreambuf_iterator<char>(a)), {}),
        wb((std::istreambuf_iterator<char>(b)), {});
    EXPECT_EQ(wa, wb);
    EXPECT_FALSE(std::filesystem::exists(dir / "part.ply.tiles"));
}

TEST(CliTiles, AMemoryLimitTilesLargeInputsAndBadTileOptionsAreRefused) {
    test::TempDir dir;
    ASSERT_EQ(runCli("demo --city 60000 --no-preview -o " + quote(dir / "city.ply")).code, 0);
    const std::string in = quote(dir / "city.ply");
    const CliRun limited = runCli("reconstruct " + in + " -o " + quote(dir / "m.ply") +
                                  " --memory-limit 4M --voxel 0.25");
    EXPECT_EQ(limited.code, 0) << limited.output;
    EXPECT_NE(limited.output.find("tiles of"), std::string::npos) << limited.output;
    const CliRun roomy = runCli("reconstruct " + in + " -o " + quote(dir / "r.ply") +
                                " --memory-limit 4G --no-preview");
    EXPECT_EQ(roomy.code, 0) << roomy.output;
    EXPECT_EQ(roomy.output.find("tiles of"), std::string::npos) << roomy.output;
    EXPECT_EQ(
        runCli("reconstruct " + in + " -o " + quote(dir / "x.ply") + " --memory-limit lots").code,
        2);
    const CliRun split =
        runCli("reconstruct " + in + " -o " + quote(dir / "x.ply") + " --split-tiles --no-preview");
    EXPECT_EQ(split.code, 2) << split.output;
    const CliRun small =
        runCli("reconstruct " + in + " -o " + quote(dir / "x.ply") + " --tile-size 1 --voxel 0.25");
    EXPECT_EQ(small.code, 2) << small.output;
    EXPECT_NE(small.output.find("halo"), std::string::npos) << small.output;
    EXPECT_EQ(
        runCli("reconstruct " + in + " -o " + quote(dir / "x.ply") + " --tile-size 20 --segment")
            .code,
        2);
    EXPECT_FALSE(std::filesystem::exists(dir / "x.ply"));
    EXPECT_FALSE(std::filesystem::exists(dir / "x.ply.tiles"));
}
