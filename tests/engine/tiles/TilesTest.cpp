// Tiled reconstruction against the untiled one: the same mesh and grid, stitched without
// cracks or repeats; resume, split output, refusals.
#include "vdbrecon/engine/Tiles.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <random>
#include <set>

#include <nlohmann/json.hpp>

#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/VdbIo.h"

using namespace vdbrecon;

namespace {

// One 60 m demo city block (ground, buildings, a tree...) with the file's normals: tiles of
// 20 m cut its buildings and ground in x, y and z.
const std::filesystem::path& cityFile() {
    static test::TempDir dir;
    static const std::filesystem::path path = [] {
        DemoCitySettings s;
        s.pointCount = 120'000;
        s.pointsPerBlock = 120'000;
        const auto p = dir / "city.ply";
        writeDemoCity(p, s);
        return p;
    }();
    return path;
}

// The same points without normals, so tiles estimate and propagate them.
const std::filesystem::path& bareCityFile() {
    static test::TempDir dir;
    static const std::filesystem::path path = [] {
        Report r;
        PointCloud c = readPointCloud(cityFile(), {}, r);
        c.normals.clear();
        c.labels.clear();
        const auto p = dir / "bare.ply";
        writePointCloudPly(c, p);
        return p;
    }();
    return path;
}

std::string fileBytes(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::vector<Vec3d> sortedWorldVertices(const TriangleMesh& m) {
    std::vector<Vec3d> v;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) v.push_back(m.world(i));
    std::sort(v.begin(), v.end());
    return v;
}

// Triangles as their corners' world positions, rotated to start at the least: the same
// surface gives the same set whatever the vertex numbering.
std::multiset<std::array<Vec3d, 3>> cornerTriangles(const TriangleMesh& m) {
    std::multiset<std::array<Vec3d, 3>> out;
    for (const auto& t : m.triangles) {
        std::array<Vec3d, 3> c = {m.world(t[0]), m.world(t[1]), m.world(t[2])};
        const auto first = std::min_element(c.begin(), c.end()) - c.begin();
        std::rotate(c.begin(), c.begin() + first, c.end());
        out.insert(c);
    }
    return out;
}

void expectSameSurface(const std::filesystem::path& tiledPath,
                       const std::filesystem::path& untiledPath, double voxel) {
    const TriangleMesh tiled = readMesh(tiledPath), untiled = readMesh(untiledPath);
    ASSERT_GT(untiled.triangleCount(), 10'000u);
    EXPECT_EQ(tiled.triangleCount(), untiled.triangleCount());
    ASSERT_EQ(tiled.vertexCount(), untiled.vertexCount())
        << "a vertex was lost or repeated at a seam";
    const auto a = sortedWorldVertices(tiled), b = sortedWorldVertices(untiled);
    double worst = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) {
        for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(a[i][k] - b[i][k]));
    }
    EXPECT_LE(worst, 1e-6 * voxel);
    EXPECT_EQ(cornerTriangles(tiled), cornerTriangles(untiled));
    const MeshCheck ct = checkMesh(tiled), cu = checkMesh(untiled);
    EXPECT_EQ(ct.duplicateTriangles, 0u);
    EXPECT_EQ(ct.boundaryEdges, cu.boundaryEdges) << "a seam opened a crack";
    EXPECT_EQ(ct.nonManifoldEdges, cu.nonManifoldEdges);
    EXPECT_EQ(ct.misorientedEdges, cu.misorientedEdges);
    EXPECT_EQ(ct.components, cu.components);
    EXPECT_EQ(ct.eulerCharacteristic, cu.eulerCharacteristic);
}

TileGrid gridOf(double side) {
    TileGrid g;
    g.tileSize = side;
    return g;
}

TileSettings tilesOf(double side) {
    TileSettings t;
    t.tileSize = side;
    return t;
}

}  // namespace

TEST(Tiles, TiledMeshAndGridAreTheUntiledOnes) {
    test::TempDir dir;
    ReconstructSettings s;
    ReconstructOutputs whole, tiled;
    whole.mesh = dir / "whole.ply";
    whole.vdb = dir / "whole.vdb";
    tiled.mesh = dir / "tiled.ply";
    tiled.vdb = dir / "tiled.vdb";
    Report rw, rt;
    reconstructToFiles(cityFile(), s, whole, rw);
    std::vector<TileProgress> seen;
    TileSettings t = tilesOf(20.0);
    t.progress = [&](const TileProgress& p) { seen.push_back(p); };
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), t, tiled, rt));
    EXPECT_GE(rt.count("tiles"), 9);
    EXPECT_EQ(rt.value("voxel_size"), rw.value("voxel_size"))
        << "the spacing is measured over all tiles";
    EXPECT_EQ(rt.count("active_voxels"), rw.count("active_voxels"));
    expectSameSurface(tiled.mesh, whole.mesh, rw.value("voxel_size"));
    // The same gaps were closed: the seams do not change what is a fragment or a hole.
    EXPECT_GT(rw.count("holes_filled"), 0);
    for (const char* c : {"fragments_removed", "fragment_triangles_removed", "holes_filled",
                          "fill_triangles", "boundary_loops_left"})
        EXPECT_EQ(rt.count(c), rw.count(c)) << c;

    // The merged grid holds the untiled grid's active voxels, with the same values.
    const auto gw = openvdb::GridBase::grid<openvdb::FloatGrid>(readVdbFile(whole.vdb).front());
    const auto gt = openvdb::GridBase::grid<openvdb::FloatGrid>(readVdbFile(tiled.vdb).front());
    EXPECT_EQ(gt->activeVoxelCount(), gw->activeVoxelCount());
    EXPECT_EQ(gt->tree().leafCount(), gw->tree().leafCount());
    const auto acc = gt->getConstAccessor();
    std::size_t differ = 0;
    for (auto it = gw->cbeginValueOn(); it; ++it)
        differ += !acc.isValueOn(it.getCoord()) || acc.getValue(it.getCoord()) != *it;
    EXPECT_EQ(differ, 0u);
    EXPECT_EQ(gt->metaValue<double>("voxel_size"), rw.value("voxel_size"));

    // Progress reached every stage's end; the report has one entry per tile; no work left.
    ASSERT_FALSE(seen.empty());
    EXPECT_EQ(seen.back().stage, "merge");
    EXPECT_EQ(seen.back().done, seen.back().total);
    const auto section = nlohmann::json::parse(rt.toJson()).at("tiles");
    ASSERT_EQ(section.size(), static_cast<std::size_t>(rt.count("tiles")));
    std::uint64_t own = 0;
    for (const auto& e : section) {
        own += e.at("points").get<std::uint64_t>();
        EXPECT_GE(e.at("points_with_halo").get<std::uint64_t>(),
                  e.at("points").get<std::uint64_t>());
    }
    EXPECT_EQ(own, 120'000u);
    EXPECT_FALSE(std::filesystem::exists(dir / "tiled.ply.tiles"));
}

TEST(Tiles, StretchedSupportsGiveTheUntiledMeshAcrossSeams) {
    // A gently rolling 40 m terrain, sampled densely in its south half, sparsely (a grid 0.9 m
    // apart, 3.6 voxels) in its north-west quarter and with 0.1 m of noise in its north-east
    // one: the sparse and noisy points are stretched, and their longer reach still gives
    // tiles of 20 m the untiled run's mesh.
    test::TempDir dir;
    std::mt19937_64 rng(41);
    std::uniform_real_distribution<double> u(-0.3, 0.3);
    std::normal_distribution<double> noise(0.0, 0.1);
    PointCloud c;
    auto add = [&](double x, double y, double dz) {
        const double z = 0.8 * std::sin(x / 6.0) * std::cos(y / 7.0);
        const double gx = 0.8 / 6.0 * std::cos(x / 6.0) * std::cos(y / 7.0);
        const double gy = -0.8 / 7.0 * std::sin(x / 6.0) * std::sin(y / 7.0);
        const double len = std::sqrt(1 + gx * gx + gy * gy);
        c.positions.push_back({float(x), float(y), float(z + dz)});
        c.normals.push_back({float(-gx / len), float(-gy / len), float(1 / len)});
    };
    for (double x = 0; x <= 40; x += 0.25)
        for (double y = 0; y <= 40; y += 0.25) {
            if (y < 20) {
                add(x + 0.25 * u(rng), y + 0.25 * u(rng), 0);
            } else if (x >= 20) {
                add(x + 0.25 * u(rng), y + 0.25 * u(rng), noise(rng));
            }
        }
    for (double x = 0; x < 20; x += 0.9)
        for (double y = 20; y <= 40; y += 0.9) add(x + 0.9 * u(rng), y + 0.9 * u(rng), 0);
    writePointCloudPly(c, dir / "terrain.ply");
    ReconstructSettings s;
    s.voxelSize = 0.25;
    ReconstructOutputs whole, tiled;
    whole.mesh = dir / "whole.ply";
    tiled.mesh = dir / "tiled.ply";
    Report rw, rt;
    reconstructToFiles(dir / "terrain.ply", s, whole, rw);
    ASSERT_TRUE(reconstructTiles(dir / "terrain.ply", s, gridOf(20.0), tilesOf(20.0), tiled, rt));
    EXPECT_GE(rt.count("tiles"), 4);
    expectSameSurface(tiled.mesh, whole.mesh, s.voxelSize);
    // Without the stretch the sparse quarter tears, so the stretch was at work.
    ReconstructSettings plain = s;
    plain.stretch = 1;
    ReconstructOutputs flat;
    flat.mesh = dir / "plain.ply";
    Report rp;
    reconstructToFiles(dir / "terrain.ply", plain, flat, rp);
    EXPECT_GT(checkMesh(readMesh(flat.mesh)).components,
              checkMesh(readMesh(whole.mesh)).components + 10);
}

TEST(Tiles, EstimatedAndPropagatedNormalsAgreeAcrossSeams) {
    // Each tile estimates normals from its points and halo and orients its own parts; on this
    // scene every part's vote agrees with the untiled run's, so the mesh is the same.
    test::TempDir dir;
    ReconstructSettings s;
    ReconstructOutputs whole, tiled;
    whole.mesh = dir / "whole.ply";
    tiled.mesh = dir / "tiled.ply";
    Report rw, rt;
    reconstructToFiles(bareCityFile(), s, whole, rw);
    ASSERT_TRUE(reconstructTiles(bareCityFile(), s, gridOf(20.0), tilesOf(20.0), tiled, rt));
    expectSameSurface(tiled.mesh, whole.mesh, rw.value("voxel_size"));
    // The same gaps were closed.
    for (const char* c : {"fragments_removed", "fragment_triangles_removed", "holes_filled",
                          "fill_triangles", "boundary_loops_left"})
        EXPECT_EQ(rt.count(c), rw.count(c)) << c;
}

TEST(Tiles, AnInterruptedRunResumesToTheSameFiles) {
    test::TempDir dir;
    ReconstructSettings s;
    s.voxelSize = 0.25;
    ReconstructOutputs once, twice;
    once.mesh = dir / "once.obj";
    twice.mesh = dir / "twice.obj";
    Report r1, r2, r3;
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), tilesOf(20.0), once, r1));

    TileSettings t = tilesOf(20.0);
    t.maxTiles = 4;
    EXPECT_FALSE(reconstructTiles(cityFile(), s, gridOf(20.0), t, twice, r2));
    EXPECT_EQ(r2.count("tiles_done"), 4);
    EXPECT_FALSE(std::filesystem::exists(twice.mesh)) << "no output before the last tile";
    ASSERT_TRUE(std::filesystem::exists(dir / "twice.obj.tiles" / "plan.json"));
    t.maxTiles = 0;
    t.resume = true;
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), t, twice, r3));
    EXPECT_FALSE(r3.text("resumed").empty());
    EXPECT_EQ(r3.count("tiles_done"), r3.count("tiles"));
    EXPECT_EQ(fileBytes(twice.mesh), fileBytes(once.mesh));
    EXPECT_FALSE(std::filesystem::exists(dir / "twice.obj.tiles"));
}

TEST(Tiles, OutputDoesNotDependOnThreads) {
    test::TempDir dir;
    ReconstructSettings one, two;
    one.threads = 1;
    two.threads = 2;
    ReconstructOutputs a, b;
    a.mesh = dir / "one.ply";
    b.mesh = dir / "two.ply";
    Report ra, rb;
    ASSERT_TRUE(reconstructTiles(bareCityFile(), one, gridOf(20.0), tilesOf(20.0), a, ra));
    ASSERT_TRUE(reconstructTiles(bareCityFile(), two, gridOf(20.0), tilesOf(20.0), b, rb));
    EXPECT_EQ(fileBytes(a.mesh), fileBytes(b.mesh));
}

TEST(Tiles, TheTilesWarningsReachTheReport) {
    test::TempDir dir;
    Report read;
    PointCloud c = readPointCloud(cityFile(), {}, read);
    for (std::size_t i = 0; i < c.size(); i += 1000) c.normals[i] = {0.0f, 0.0f, 0.0f};
    writePointCloudPly(c, dir / "zeros.ply");
    ReconstructSettings s;
    s.voxelSize = 0.25;
    ReconstructOutputs out;
    out.mesh = dir / "m.ply";
    Report r;
    ASSERT_TRUE(reconstructTiles(dir / "zeros.ply", s, gridOf(20.0), tilesOf(20.0), out, r));
    ASSERT_FALSE(r.warnings().empty());
    EXPECT_EQ(r.warnings().front().rfind("tile ", 0), 0u) << r.warnings().front();
    EXPECT_NE(r.warnings().front().find("zero or invalid normal"), std::string::npos)
        << r.warnings().front();
}

TEST(Tiles, ColumnsWithoutPointsAreMeshedWhereTheBandReachesThem) {
    // A box whose faces x = 0 and y = 0 lie exactly on tile edges: the cubes just outside
    // them belong to tiles that hold no point.
    test::TempDir dir;
    PointCloud box;
    constexpr double kSide = 4.0, kStep = 0.1;
    const int n = static_cast<int>(kSide / kStep);
    for (int axis = 0; axis < 3; ++axis)
        for (int side = 0; side < 2; ++side)
            for (int i = 0; i <= n; ++i)
                for (int j = 0; j <= n; ++j) {
                    Vec3f p, normal{0, 0, 0};
                    p[axis] = static_cast<float>(side * kSide);
                    p[(axis + 1) % 3] = static_cast<float>(i * kStep);
                    p[(axis + 2) % 3] = static_cast<float>(j * kStep);
                    normal[axis] = side ? 1.0f : -1.0f;
                    box.positions.push_back(p);
                    box.normals.push_back(normal);
                }
    writePointCloudPly(box, dir / "box.ply");
    ReconstructSettings s;
    s.voxelSize = 0.2;  // a tile of 12 holds the halo of the splat's reach (11.4)
    ReconstructOutputs whole, tiled;
    whole.mesh = dir / "whole.ply";
    tiled.mesh = dir / "tiled.ply";
    Report rw, rt;
    reconstructToFiles(dir / "box.ply", s, whole, rw);
    TileGrid grid = gridOf(12.0);
    grid.corner = std::array<double, 2>{0.0, 0.0};
    ASSERT_TRUE(reconstructTiles(dir / "box.ply", s, grid, tilesOf(12.0), tiled, rt));
    EXPECT_EQ(rt.count("tiles"), 4) << "the box's tile and the three its band reaches";
    const TriangleMesh a = readMesh(tiled.mesh), b = readMesh(whole.mesh);
    EXPECT_TRUE(checkMesh(b).closed());
    EXPECT_TRUE(checkMesh(a).closed());
    EXPECT_EQ(a.triangleCount(), b.triangleCount());
    EXPECT_EQ(cornerTriangles(a), cornerTriangles(b));
}

TEST(Tiles, ResumeWithOtherSettingsStartsOver) {
    test::TempDir dir;
    ReconstructSettings s;
    s.voxelSize = 0.25;
    ReconstructOutputs out;
    out.mesh = dir / "m.ply";
    TileSettings t = tilesOf(20.0);
    t.maxTiles = 2;
    Report r1, r2;
    EXPECT_FALSE(reconstructTiles(cityFile(), s, gridOf(20.0), t, out, r1));
    s.voxelSize = 0.3;
    t.maxTiles = 0;
    t.resume = true;
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), t, out, r2));
    EXPECT_TRUE(r2.text("resumed").empty());
    ASSERT_FALSE(r2.warnings().empty());
    EXPECT_NE(r2.warnings().front().find("starting over"), std::string::npos);
    EXPECT_EQ(r2.value("voxel_size"), 0.3);
}

TEST(Tiles, SplitTilesWriteOneMeshPerTileAndAManifest) {
    test::TempDir dir;
    ReconstructSettings s;
    s.voxelSize = 0.25;
    // Split tiles are marching cubes' meshes as they are: gap closing needs the merged mesh.
    s.closeGaps = false;
    ReconstructOutputs merged, split;
    merged.mesh = dir / "merged.ply";
    split.mesh = dir / "city.ply";
    split.vdb = dir / "city.vdb";
    TileSettings t = tilesOf(20.0);
    Report rm, rs;
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), t, merged, rm));
    t.splitTiles = true;
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), t, split, rs));
    EXPECT_FALSE(std::filesystem::exists(split.mesh));
    const auto folder = dir / "city_tiles";
    std::ifstream in(folder / "manifest.json");
    const nlohmann::json manifest = nlohmann::json::parse(in);
    EXPECT_EQ(manifest.at("points").get<std::uint64_t>(), 120'000u);
    std::uint64_t triangles = 0, active = 0;
    for (const auto& tile : manifest.at("tiles")) {
        const TriangleMesh m = readMesh(folder / tile.at("mesh").get<std::string>());
        EXPECT_EQ(m.triangleCount(), tile.at("triangles").get<std::uint64_t>());
        triangles += m.triangleCount();
        // Every vertex lies in the tile's box (shared ones on its faces), or off it by at most
        // the fitted vertices' move along the normal (a fortieth of a voxel).
        const auto lo = tile.at("bounds").at("min").get<Vec3d>(),
                   hi = tile.at("bounds").at("max").get<Vec3d>();
        const double off = 0.025 * s.voxelSize + 1e-4;
        for (std::size_t v = 0; v < m.vertexCount(); ++v) {
            for (int a = 0; a < 3; ++a) {
                ASSERT_GE(m.world(v)[a], lo[a] - off);
                ASSERT_LE(m.world(v)[a], hi[a] + off);
            }
        }
        const auto g = readVdbFile(folder / tile.at("vdb").get<std::string>());
        active += g.front()->activeVoxelCount();
    }
    EXPECT_EQ(triangles, static_cast<std::uint64_t>(rm.count("triangles")));
    EXPECT_EQ(active, static_cast<std::uint64_t>(rm.count("active_voxels")));
}

// The open edges of @p m, each as its two end positions in world coordinates, the lesser
// (lexicographically) first.
std::set<std::array<double, 6>> openEdges(const TriangleMesh& m) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> uses;
    for (const auto& t : m.triangles) {
        for (int e = 0; e < 3; ++e) ++uses[std::minmax(t[e], t[(e + 1) % 3])];
    }
    std::set<std::array<double, 6>> out;
    for (const auto& [edge, count] : uses) {
        if (count != 1) continue;
        // By position, whatever the numbering: the lesser end first.
        Vec3d a = m.world(edge.first), b = m.world(edge.second);
        if (b < a) std::swap(a, b);
        out.insert({a[0], a[1], a[2], b[0], b[1], b[2]});
    }
    return out;
}

// Whether each edge of @p a has one in @p b with every coordinate within @p tolerance, and
// the two have as many.
bool sameEdges(const std::set<std::array<double, 6>>& a, const std::set<std::array<double, 6>>& b,
               double tolerance) {
    if (a.size() != b.size()) return false;
    auto near = [&](const std::array<double, 6>& e) {
        auto it = b.lower_bound({e[0] - tolerance, -1e300, -1e300, -1e300, -1e300, -1e300});
        for (; it != b.end() && (*it)[0] <= e[0] + tolerance; ++it) {
            bool found = true;
            for (int c = 0; c < 6; ++c) found = found && std::abs((*it)[c] - e[c]) <= tolerance;
            if (found) return true;
        }
        return false;
    };
    // Ends within the tolerance of each other may have come in either order.
    for (const auto& e : a) {
        if (!near(e) && !near({e[3], e[4], e[5], e[0], e[1], e[2]})) return false;
    }
    return true;
}

TEST(Tiles, SimplifiedSplitTilesKeepTheBordersThatJoinThem) {
    test::TempDir dir;
    ReconstructSettings s;
    s.voxelSize = 0.25;
    s.closeGaps = false;
    ReconstructOutputs plain, simplified;
    plain.mesh = dir / "plain.ply";
    simplified.mesh = dir / "simple.ply";
    TileSettings t = tilesOf(20.0);
    t.splitTiles = true;
    Report rp, rs;
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), t, plain, rp));
    s.simplify.error = 0.5;
    s.simplify.inVoxels = true;
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), t, simplified, rs));
    EXPECT_LT(rs.count("triangles") * 5, rp.count("triangles"));
    EXPECT_EQ(rs.count("triangles_before_simplify"), rp.count("triangles"));
    std::ifstream in(dir / "simple_tiles" / "manifest.json");
    const nlohmann::json manifest = nlohmann::json::parse(in);
    std::size_t tiles = 0;
    for (const auto& tile : manifest.at("tiles")) {
        if (!tile.contains("mesh")) continue;
        const std::string name = tile.at("mesh").get<std::string>();
        const TriangleMesh a = readMesh(dir / "plain_tiles" / name),
                           b = readMesh(dir / "simple_tiles" / name);
        // Every open edge, the tile's cut included, is kept vertex for vertex: the tiles
        // meet where they met before. (The files' float frames differ: to 0.49 mm.)
        EXPECT_TRUE(sameEdges(openEdges(a), openEdges(b), 1e-3)) << name;
        EXPECT_LE(b.triangleCount(), a.triangleCount()) << name;
        EXPECT_TRUE(checkMesh(b).manifold() || !checkMesh(a).manifold()) << name;
        ++tiles;
    }
    EXPECT_GT(tiles, 1u);
}

TEST(Tiles, MergedTilesSimplifyToTheUntiledRunsSimplifiedMesh) {
    // A merged run holds the untiled run's mesh in another numbering; simplified, the two are
    // the same surface, vertex for vertex and triangle for triangle.
    test::TempDir dir;
    ReconstructSettings s;
    s.simplify.error = 0.1;
    s.simplify.inVoxels = true;
    ReconstructOutputs whole, tiled;
    whole.mesh = dir / "whole.ply";
    tiled.mesh = dir / "tiled.ply";
    Report rw, rt;
    reconstructToFiles(cityFile(), s, whole, rw);
    ASSERT_TRUE(reconstructTiles(cityFile(), s, gridOf(20.0), tilesOf(20.0), tiled, rt));
    EXPECT_GE(rt.count("tiles"), 9);
    ASSERT_GT(rw.count("triangles_before_simplify"), 2 * rw.count("triangles"))
        << "the simplification did little: the test would not see a difference";
    EXPECT_EQ(rt.count("triangles_before_simplify"), rw.count("triangles_before_simplify"));
    expectSameSurface(tiled.mesh, whole.mesh, rw.value("voxel_size"));
    const MeshCheck c = checkMesh(readMesh(tiled.mesh));
    EXPECT_EQ(c.degenerateTriangles, 0u);
}

TEST(Tiles, SettingsThatNeedTheWholeCloudAndTooSmallTilesAreRefused) {
    test::TempDir dir;
    ReconstructOutputs out;
    out.mesh = dir / "m.ply";
    Report r;
    ReconstructSettings segment;
    segment.segment = true;
    EXPECT_THROW(reconstructTiles(cityFile(), segment, gridOf(20.0), tilesOf(20.0), out, r),
                 InputError);
    ReconstructSettings smooth;
    smooth.smoothSteps = 2;
    EXPECT_THROW(reconstructTiles(cityFile(), smooth, gridOf(20.0), tilesOf(20.0), out, r),
                 InputError);
    ReconstructSettings s;
    s.voxelSize = 0.25;
    try {
        reconstructTiles(cityFile(), s, gridOf(2.0), tilesOf(2.0), out, r);
        FAIL() << "a 2 m tile cannot hold a halo of 25 voxels of 0.25 m";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("halo"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(out.mesh));
}

TEST(Tiles, TileSizeIsChosenOnlyWhenTheInputExceedsTheLimit) {
    ReconstructSettings s;
    Report r;
    TileSettings roomy;
    roomy.memoryLimit = std::uint64_t{8} << 30;
    EXPECT_EQ(chooseTileGrid(cityFile(), s, roomy, r).tileSize, 0.0);
    TileSettings tight;
    tight.memoryLimit = 4u << 20;  // 4 MiB for 120,000 points at 160 bytes: 10 tiles of 2 MiB
    const TileGrid grid = chooseTileGrid(cityFile(), s, tight, r);
    const double side = grid.tileSize;
    ASSERT_TRUE(grid.corner.has_value()) << "the scan found the corner";
    EXPECT_GT(side, 60.0 / std::sqrt(10.0) * 0.9);
    EXPECT_LT(side, 60.0 / std::sqrt(10.0) * 1.1);
    TileSettings given = tight;
    given.tileSize = 33.0;
    EXPECT_EQ(chooseTileGrid(cityFile(), s, given, r).tileSize, 33.0);
}

TEST(Tiles, ByteSizesParse) {
    EXPECT_EQ(parseByteSize("4G"), std::uint64_t{4} << 30);
    EXPECT_EQ(parseByteSize("512M"), std::uint64_t{512} << 20);
    EXPECT_EQ(parseByteSize("1.5k"), 1536u);
    EXPECT_EQ(parseByteSize("2GB"), std::uint64_t{2} << 30);
    EXPECT_EQ(parseByteSize("1000"), 1000u);
    for (const char* bad : {"", "G", "-1G", "4X", "4 G", "0"})
        EXPECT_THROW(parseByteSize(bad), InputError) << bad;
    EXPECT_GT(physicalMemoryBytes(), 0u);
}
