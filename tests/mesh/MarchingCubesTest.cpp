// The leaf-parallel extractor on hand-made, analytic and random grids.
#include "vdbrecon/mesh/MarchingCubes.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <numbers>
#include <random>

#include <openvdb/tools/Composite.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/VolumeToMesh.h>

#include "AnalyticGrids.h"
#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"

using namespace vdbrecon;

namespace {

void expectClosedManifoldOriented(const MeshCheck& c, const std::string& what) {
    EXPECT_EQ(c.boundaryEdges, 0u) << what;
    EXPECT_EQ(c.nonManifoldEdges, 0u) << what;
    EXPECT_EQ(c.nonManifoldVertices, 0u) << what;
    EXPECT_EQ(c.misorientedEdges, 0u) << what;
    EXPECT_EQ(c.unreferencedVertices, 0u) << what;
    EXPECT_EQ(c.duplicateTriangles, 0u) << what;
}

// Fraction of triangles whose winding agrees with their vertex normals. Zero-area triangles,
// should there be any, have no winding and are left out.
double windingAgreement(const TriangleMesh& m) {
    std::size_t agree = 0, counted = 0;
    for (const auto& t : m.triangles) {
        const Vec3f &a = m.positions[t[0]], &b = m.positions[t[1]], &c = m.positions[t[2]];
        const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                             u[0] * v[1] - u[1] * v[0]};
        if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
        double s = 0;
        for (auto i : t)
            s += n[0] * m.normals[i][0] + n[1] * m.normals[i][1] + n[2] * m.normals[i][2];
        agree += s > 0;
        ++counted;
    }
    return counted == 0 ? 1.0 : static_cast<double>(agree) / static_cast<double>(counted);
}

// A level set whose voxels in [lo, hi]^3 are active with value @p outside.
openvdb::FloatGrid::Ptr blockGrid(int lo, int hi, float outside) {
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(outside);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    for (auto it = openvdb::CoordBBox(openvdb::Coord(lo), openvdb::Coord(hi)).begin(); it; ++it) {
        grid->tree().setValueOn(*it, outside);
    }
    return grid;
}

}  // namespace

TEST(MarchingCubes, OneInsideVoxelGivesAnOctahedron) {
    auto grid = blockGrid(-1, 1, 1.0f);
    grid->tree().setValueOn(openvdb::Coord(0), -1.0f);
    const TriangleMesh m = extractSurface(*grid);
    EXPECT_EQ(m.vertexCount(), 6u);
    EXPECT_EQ(m.triangleCount(), 8u);
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, "octahedron");
    EXPECT_EQ(c.eulerCharacteristic, 2);
    // Crossings halfway between -1 and +1: vertices at distance 0.5 on the axes.
    for (const auto& p : m.positions) {
        EXPECT_FLOAT_EQ(std::abs(p[0]) + std::abs(p[1]) + std::abs(p[2]), 0.5f);
    }
    EXPECT_EQ(windingAgreement(m), 1.0);
}

TEST(MarchingCubes, TwoAdjacentInsideVoxelsGiveOneClosedSurface) {
    auto grid = blockGrid(-1, 2, 1.0f);
    grid->tree().setValueOn(openvdb::Coord(0, 0, 0), -1.0f);
    grid->tree().setValueOn(openvdb::Coord(1, 0, 0), -1.0f);
    const TriangleMesh m = extractSurface(*grid);
    EXPECT_EQ(m.vertexCount(), 10u);
    EXPECT_EQ(m.triangleCount(), 16u);
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, "two voxels");
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 2);
}

TEST(MarchingCubes, CubesWithAnInactiveCornerProduceNothing) {
    auto grid = blockGrid(-1, 1, 1.0f);
    grid->tree().setValueOn(openvdb::Coord(0), -1.0f);
    grid->tree().setValueOff(openvdb::Coord(1, 1, 1));
    const TriangleMesh m = extractSurface(*grid);
    EXPECT_EQ(m.triangleCount(), 7u);  // the cube touching (1,1,1) is skipped
    EXPECT_EQ(checkMesh(m).boundaryEdges, 3u);
}

TEST(MarchingCubes, ExactSphereIsClosedAccurateAndWellShaded) {
    const double r = 50.0;
    auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        static_cast<float>(r), openvdb::Vec3f(0.3f, -0.2f, 0.1f), 1.0f, 3.0f);
    const TriangleMesh m = extractSurface(*grid);
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, "sphere");
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 2);
    double worstDistance = 0, sumAngle = 0, worstAngle = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        const openvdb::Vec3d q(w[0] - 0.3f, w[1] + 0.2f, w[2] - 0.1f);
        worstDistance = std::max(worstDistance, std::abs(q.length() - r));
        const openvdb::Vec3d n(m.normals[i][0], m.normals[i][1], m.normals[i][2]);
        const double cosine = std::clamp(n.dot(q) / (n.length() * q.length()), -1.0, 1.0);
        const double angle = std::acos(cosine) * 180.0 / std::numbers::pi;
        sumAngle += angle;
        worstAngle = std::max(worstAngle, angle);
    }
    EXPECT_LE(worstDistance, 0.01);
    EXPECT_LE(sumAngle / static_cast<double>(m.vertexCount()), 0.1);
    EXPECT_LE(worstAngle, 1.0);
    EXPECT_NEAR(c.area / (4 * std::numbers::pi * r * r), 1.0, 1e-3);
    EXPECT_EQ(windingAgreement(m), 1.0);
}

// Area-weighted mean of |sdf| over the triangles (ten barycentric points each): how far the
// facets, not only the vertices, lie from the surface.
double facetError(const TriangleMesh& m, const std::function<double(const openvdb::Vec3d&)>& sdf) {
    double sum = 0.0, area = 0.0;
    for (const auto& t : m.triangles) {
        const Vec3d a = m.world(t[0]), b = m.world(t[1]), c = m.world(t[2]);
        const openvdb::Vec3d pa(a[0], a[1], a[2]), pb(b[0], b[1], b[2]), pc(c[0], c[1], c[2]);
        const double w = 0.5 * (pb - pa).cross(pc - pa).length();
        double d = 0.0;
        for (int i = 0; i <= 3; ++i) {
            for (int j = 0; i + j <= 3; ++j) {
                d += std::abs(sdf(pa + (pb - pa) * (i / 3.0) + (pc - pa) * (j / 3.0)));
            }
        }
        sum += w * d / 10.0;
        area += w;
    }
    return sum / area;
}

// VertexPlacement::Fitted on exact distances: the same triangles as linear placement, closed
// and oriented, with facets closer to curved surfaces (linear facets lie inside a convex
// surface by a fraction of a voxel's curvature); on a plane, the linear vertices themselves.
TEST(MarchingCubes, FittedVerticesCentreTheFacetsOnCurvedSurfaces) {
    MarchingCubesSettings fitted;
    fitted.vertices = VertexPlacement::Fitted;
    auto compare = [&](const openvdb::FloatGrid& grid,
                       const std::function<double(const openvdb::Vec3d&)>& sdf,
                       const std::string& what) {
        const TriangleMesh lin = extractSurface(grid), fit = extractSurface(grid, fitted);
        EXPECT_EQ(lin.triangles, fit.triangles) << what;
        const MeshCheck c = checkMesh(fit);
        expectClosedManifoldOriented(c, what);
        EXPECT_EQ(windingAgreement(fit), 1.0) << what;
        return std::pair{facetError(lin, sdf), facetError(fit, sdf)};
    };
    for (const double r : {6.0, 10.0, 20.0}) {
        const openvdb::Vec3d centre(0.3, -0.2, 0.1);
        auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
            static_cast<float>(r), openvdb::Vec3f(centre), 1.0f, 3.0f);
        const auto [lin, fit] = compare(
            *grid, [&](const openvdb::Vec3d& p) { return (p - centre).length() - r; },
            "sphere " + std::to_string(r));
        // Measured: 0.53 of the linear facets' mean distance at each radius (0.0078 against
        // 0.0146 voxel at r = 10).
        EXPECT_LE(fit, 0.6 * lin) << "sphere of radius " << r;
    }
    {
        const double major = 20.0, minor = 7.0;
        const openvdb::Vec3d centre(0.2, 0.1, 0.3);
        auto grid = test::torusLevelSet(major, minor, centre, 1.0);
        const auto [lin, fit] = compare(
            *grid,
            [&](const openvdb::Vec3d& p) {
                const openvdb::Vec3d q = p - centre;
                return std::hypot(std::hypot(q.x(), q.y()) - major, q.z()) - minor;
            },
            "torus");
        // Measured: 0.71 (0.0081 against 0.0114 voxel); on a saddle the facets lie on both
        // sides, and the mean curvature says less about them.
        EXPECT_LE(fit, 0.75 * lin) << "torus";
    }
    {
        // Values that are not finite near the surface: fitted vertices are finite wherever
        // linear ones are (those whose outer values or Laplacian are not finite fall back to
        // linear). A NaN counts as below the isovalue, so some cut edges end in one.
        auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
            10.0f, openvdb::Vec3f(0.3f, -0.2f, 0.1f), 1.0f, 3.0f);
        int poisoned = 0;
        for (auto it = grid->tree().beginValueOn(); it; ++it) {
            if (*it > 1.5f && *it < 2.0f && (it.getCoord().x() + it.getCoord().y()) % 5 == 0) {
                it.setValue(std::numeric_limits<float>::quiet_NaN());
                ++poisoned;
            }
        }
        ASSERT_GT(poisoned, 20);
        const TriangleMesh lin = extractSurface(*grid), fit = extractSurface(*grid, fitted);
        auto finite = [](const Vec3f& p) {
            return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
        };
        ASSERT_EQ(lin.vertexCount(), fit.vertexCount());
        std::size_t finiteLinear = 0, fittedToo = 0;
        for (std::size_t v = 0; v < lin.vertexCount(); ++v) {
            if (!finite(lin.positions[v])) continue;
            ++finiteLinear;
            fittedToo += finite(fit.positions[v]);
        }
        EXPECT_GT(finiteLinear, lin.vertexCount() / 2);
        EXPECT_EQ(fittedToo, finiteLinear);
        EXPECT_EQ(lin.triangles, fit.triangles);
    }
    {
        // A tilted plane through a slab: no curvature, so nothing moves.
        const openvdb::Vec3d n = openvdb::Vec3d(0.3, -0.5, 0.8).unit();
        auto plane = [&](const openvdb::Vec3d& p) { return n.dot(p) - 0.37; };
        auto grid =
            test::sampleLevelSet(plane, openvdb::CoordBBox({-12, -12, -12}, {12, 12, 12}), 1.0);
        const TriangleMesh lin = extractSurface(*grid), fit = extractSurface(*grid, fitted);
        ASSERT_GT(lin.vertexCount(), 500u);
        ASSERT_EQ(lin.vertexCount(), fit.vertexCount());
        double worst = 0.0;
        for (std::size_t v = 0; v < lin.vertexCount(); ++v) {
            const Vec3d a = lin.world(v), b = fit.world(v);
            worst = std::max(worst, std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]));
        }
        EXPECT_LE(worst, 1e-5);
    }
}

TEST(MarchingCubes, TorusHasEulerCharacteristicZero) {
    auto grid = test::torusLevelSet(20.0, 7.0, {0.2, 0.1, 0.3}, 1.0);
    const MeshCheck c = checkMesh(extractSurface(*grid));
    expectClosedManifoldOriented(c, "torus");
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 0);
}

TEST(MarchingCubes, BoxIsClosedWithExactFaces) {
    const openvdb::Vec3d lo(-10.3, -6.2, -4.1), hi(12.7, 8.4, 5.3);
    auto grid = test::boxLevelSet(lo, hi, 1.0);
    const TriangleMesh m = extractSurface(*grid);
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, "box");
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 2);
    // Away from the box's edges the distance is linear, and so exact under linear
    // interpolation: those vertices lie on the faces.
    std::size_t onFace = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        int inside = 0;
        double planeGap = 1e9;
        for (int a = 0; a < 3; ++a) {
            inside += w[a] > lo[a] + 1.5 && w[a] < hi[a] - 1.5;
            planeGap = std::min({planeGap, std::abs(w[a] - lo[a]), std::abs(w[a] - hi[a])});
        }
        if (inside == 2) {
            ++onFace;
            EXPECT_LT(planeGap, 1e-4) << "vertex " << i;
        }
    }
    EXPECT_GT(onFace, m.vertexCount() / 2);
    // Only a strip along the box's edges, under one voxel wide, is cut off.
    const openvdb::Vec3d e = hi - lo;
    const double area = 2 * (e.x() * e.y() + e.y() * e.z() + e.z() * e.x());
    const double edgeLength = 4 * (e.x() + e.y() + e.z());
    EXPECT_LE(c.area, area * (1 + 1e-6));
    EXPECT_GE(c.area, area - 0.5 * edgeLength);
}

TEST(MarchingCubes, SphereMinusSphereIsOneClosedSurface) {
    auto a = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(30.0f, openvdb::Vec3f(0),
                                                                      1.0f, 3.0f);
    auto b = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        20.0f, openvdb::Vec3f(25, 5, 0), 1.0f, 3.0f);
    openvdb::tools::csgDifference(*a, *b);
    const MeshCheck c = checkMesh(extractSurface(*a));
    expectClosedManifoldOriented(c, "bitten sphere");
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 2);
}

TEST(MarchingCubes, ThousandRandomFieldsGiveClosedManifoldOrientedMeshes) {
    // Random values make every ambiguous configuration appear many times; an inconsistent
    // face resolution shows up as holes here, an edge drawn by two cubes as a non-manifold one.
    for (const MeshTopology topology : {MeshTopology::Exact, MeshTopology::Fast}) {
        MarchingCubesSettings settings;
        settings.topology = topology;
        const std::string what = topologyName(topology);
        std::mt19937 rng(12345);
        std::uniform_real_distribution<float> value(-1.0f, 1.0f);
        auto grid = blockGrid(0, 11, 1.0f);
        std::uint64_t triangles = 0;
        for (int run = 0; run < 1000; ++run) {
            for (int x = 1; x < 11; ++x)
                for (int y = 1; y < 11; ++y)
                    for (int z = 1; z < 11; ++z)
                        grid->tree().setValueOn(openvdb::Coord(x, y, z), value(rng));
            const TriangleMesh m = extractSurface(*grid, settings);
            const MeshCheck c = checkMesh(m);
            triangles += c.triangles;
            ASSERT_EQ(c.boundaryEdges, 0u) << what << " run " << run;
            ASSERT_EQ(c.nonManifoldEdges, 0u) << what << " run " << run;
            ASSERT_EQ(c.nonManifoldVertices, 0u) << what << " run " << run;
            ASSERT_EQ(c.misorientedEdges, 0u) << what << " run " << run;
            ASSERT_EQ(c.degenerateTriangles, 0u) << what << " run " << run;
            ASSERT_EQ(c.duplicateTriangles, 0u) << what << " run " << run;
        }
        EXPECT_GT(triangles, 1000u * 500u);  // the fields are busy
    }
}

namespace {

// A level set of the cubes with minimum corners 0 .. n-1 along x (one along y and z), with
// the given values at (x, y, z), x in 0 .. n, y, z in 0 .. 1 (index x + 2 y + 4 z ... as corners).
openvdb::FloatGrid::Ptr cubesAlongX(const std::vector<std::array<float, 4>>& planes) {
    auto grid = blockGrid(0, 0, 1.0f);
    for (std::size_t x = 0; x < planes.size(); ++x) {
        for (int k = 0; k < 4; ++k) {
            grid->tree().setValueOn(openvdb::Coord(static_cast<int>(x), k & 1, k >> 1),
                                    planes[x][k]);
        }
    }
    return grid;
}

MeshCheck checkWith(const openvdb::FloatGrid& grid, MeshTopology topology) {
    MarchingCubesSettings settings;
    settings.topology = topology;
    return checkMesh(extractSurface(grid, settings));
}

}  // namespace

TEST(MarchingCubes, ExactTopologyFollowsTheSamplesWhereTheSignsAloneDoNot) {
    // A tube (MC33 case 4.1.2): corners (0,0,0) and (1,1,1) at 1, the rest at -0.1. Slices across
    // z half way up hold both at 0.45 and the other two at -0.1: their saddle joins them, so
    // the interpolant's surface in the cube is one tube (Euler characteristic 0), where the
    // signs alone give two corner triangles.
    const auto tube = cubesAlongX({{1.0f, -0.1f, -0.1f, -0.1f}, {-0.1f, -0.1f, -0.1f, 1.0f}});
    const MeshCheck exact = checkWith(*tube, MeshTopology::Exact);
    EXPECT_EQ(exact.components, 1u);
    EXPECT_EQ(exact.eulerCharacteristic, 0);
    const MeshCheck fast = checkWith(*tube, MeshTopology::Fast);
    EXPECT_EQ(fast.components, 2u);
    EXPECT_EQ(fast.eulerCharacteristic, 2);
    // With the two corners at 0.3 the slices' saddle stays below the isovalue: two discs.
    const auto apart = cubesAlongX({{0.3f, -1.0f, -1.0f, -1.0f}, {-1.0f, -1.0f, -1.0f, 0.3f}});
    EXPECT_EQ(checkWith(*apart, MeshTopology::Exact).components, 2u);

    // A face whose corners (y, z) = (0, 0) and (1, 1) are at 1 and the other two at -0.2,
    // between two cubes whose other corners are at -1: the face's saddle (0.96 / 2.4) is above
    // the isovalue, so the interpolant joins the two corners across it. Exact: one piece, a
    // sleeve around the face's diagonal, open at its two ends (each cube's disc, the two glued
    // along both of the face's curves: Euler characteristic 0); by the signs alone, two caps.
    // Both cubes decide the face alike: no edge is open on it.
    const auto face = cubesAlongX(
        {{-1.0f, -1.0f, -1.0f, -1.0f}, {1.0f, -0.2f, -0.2f, 1.0f}, {-1.0f, -1.0f, -1.0f, -1.0f}});
    const MeshCheck joined = checkWith(*face, MeshTopology::Exact);
    EXPECT_EQ(joined.components, 1u);
    EXPECT_EQ(joined.nonManifoldEdges, 0u);
    EXPECT_EQ(joined.eulerCharacteristic, 0);
    EXPECT_EQ(checkWith(*face, MeshTopology::Fast).components, 2u);
}

TEST(MarchingCubes, ExactTopologyDecidesACubeWhoseLeafOwnsNoneOfItsVertices) {
    // One complete cube, its corners the only active voxels. At minimum corner (7, 7, 7) it
    // belongs to the leaf at the origin, while every edge that its surface crosses starts in
    // a neighbouring leaf: its leaf makes triangles but no vertices. Its +x face is ambiguous
    // (corners (8,7,7) and (8,8,8) at 0.1, (8,8,7) and (8,7,8) at -1: the label-0 corners
    // join across it). The same values at (3, 3, 3), inside one leaf, give the same surface.
    auto at = [](int o) {
        openvdb::initialize();
        auto grid = openvdb::FloatGrid::create(1.0f);
        grid->setGridClass(openvdb::GRID_LEVEL_SET);
        const float corner[8] = {1.0f, 0.1f, 1.0f, -1.0f, 1.0f, -1.0f, 1.0f, 0.1f};
        for (int c = 0; c < 8; ++c) {
            grid->tree().setValueOn(openvdb::Coord(o + (c & 1), o + ((c >> 1) & 1), o + (c >> 2)),
                                    corner[c]);
        }
        return grid;
    };
    const TriangleMesh border = extractSurface(*at(7)), inside = extractSurface(*at(3));
    EXPECT_EQ(border.triangleCount(), inside.triangleCount());
    const MeshCheck b = checkMesh(border), i = checkMesh(inside);
    EXPECT_EQ(b.components, i.components);
    EXPECT_EQ(b.eulerCharacteristic, i.eulerCharacteristic);
    EXPECT_EQ(b.boundaryEdges, i.boundaryEdges);
    EXPECT_NEAR(b.area, i.area, 1e-4);
}

TEST(MarchingCubes, ExactTopologyIsByteIdenticalForOneAndTwoThreadsWithVerticesInsideCubes) {
    // Random values over 64 leaves: ambiguous cubes everywhere, some with vertices inside.
    std::mt19937 rng(4242);
    std::uniform_real_distribution<float> value(-1.0f, 1.0f);
    auto grid = blockGrid(0, 31, 1.0f);
    for (int x = 1; x < 31; ++x)
        for (int y = 1; y < 31; ++y)
            for (int z = 1; z < 31; ++z)
                grid->tree().setValueOn(openvdb::Coord(x, y, z), value(rng));
    tbb::task_arena one(1), two(2);
    TriangleMesh a, b;
    one.execute([&] { a = extractSurface(*grid); });
    two.execute([&] { b = extractSurface(*grid); });
    EXPECT_EQ(a.positions, b.positions);
    EXPECT_EQ(a.normals, b.normals);
    EXPECT_EQ(a.triangles, b.triangles);
    MarchingCubesSettings fast;
    fast.topology = MeshTopology::Fast;
    const TriangleMesh f = extractSurface(*grid, fast);
    // Vertices inside cubes come on top of the edge vertices, which both share.
    EXPECT_GT(a.vertexCount(), f.vertexCount());
    const MeshCheck c = checkMesh(a);
    EXPECT_TRUE(c.closed() && c.manifold() && c.oriented());
    EXPECT_EQ(c.degenerateTriangles, 0u);
}

// Samples equal to the isovalue put the crossings of every edge at that corner on the corner
// itself: several vertices at one place and zero-area triangles between them. The rule keeps
// each crossing kCornerGap along its edge from either end (MarchingCubes.h), so no mesh has
// either, whatever ties its values hold, with either vertex placement. Five levels also make
// face and interior saddles exactly at the isovalue (equal products), which the exact
// topology's tie rule decides alike in both cubes of a face: no holes, no duplicate triangles.
TEST(MarchingCubes, TiesWithTheIsovalueGiveNoZeroAreaTrianglesOrCoincidentVertices) {
    for (const VertexPlacement placement : {VertexPlacement::Linear, VertexPlacement::Fitted}) {
        MarchingCubesSettings settings;
        settings.vertices = placement;
        const std::string what = placement == VertexPlacement::Linear ? "linear" : "fitted";
        // A sphere centred on a lattice point: its exact distances are 0 at the lattice points
        // of radius 50, (50, 0, 0), (30, 40, 0), (14, 48, 0), ... and their mirror images.
        auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
            50.0f, openvdb::Vec3f(0.0f), 1.0f, 3.0f);
        const TriangleMesh m = extractSurface(*sphere, settings);
        const MeshCheck c = checkMesh(m);
        expectClosedManifoldOriented(c, "sphere, " + what);
        EXPECT_EQ(c.degenerateTriangles, 0u) << what;
        EXPECT_EQ(c.coincidentVertices, 0u) << what;
        EXPECT_EQ(windingAgreement(m), 1.0) << what;
        // Fields of five levels, a fifth of the samples at the isovalue: ties everywhere.
        std::mt19937 rng(777);
        std::uniform_int_distribution<int> level(-2, 2);
        auto grid = blockGrid(0, 11, 1.0f);
        for (int run = 0; run < 200; ++run) {
            for (int x = 1; x < 11; ++x)
                for (int y = 1; y < 11; ++y)
                    for (int z = 1; z < 11; ++z)
                        grid->tree().setValueOn(openvdb::Coord(x, y, z), 0.5f * level(rng));
            const TriangleMesh f = extractSurface(*grid, settings);
            const MeshCheck fc = checkMesh(f);
            ASSERT_TRUE(fc.closed()) << what << ", run " << run;
            ASSERT_TRUE(fc.manifold() && fc.oriented()) << what << ", run " << run;
            ASSERT_EQ(fc.duplicateTriangles, 0u) << what << ", run " << run;
            ASSERT_EQ(fc.degenerateTriangles, 0u) << what << ", run " << run;
            ASSERT_EQ(fc.coincidentVertices, 0u) << what << ", run " << run;
        }
    }
}

TEST(MarchingCubes, LeafSeamsHaveNoCracksAndNoDuplicateVertices) {
    // Radius 37 at an odd centre: the surface crosses hundreds of leaves along every axis.
    auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        37.0f, openvdb::Vec3f(3.7f, -5.1f, 8.9f), 1.0f, 3.0f);
    EXPECT_GT(grid->tree().leafCount(), 300u);
    const TriangleMesh m = extractSurface(*grid);
    const MeshCheck c = checkMesh(m);
    EXPECT_TRUE(c.closed());
    EXPECT_EQ(c.unreferencedVertices, 0u);
    EXPECT_EQ(c.coincidentVertices, 0u) << "a vertex was created twice";
}

TEST(MarchingCubes, AgreesWithOpenVdbVolumeToMesh) {
    auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        30.0f, openvdb::Vec3f(0.4f, 0.1f, -0.3f), 1.0f, 3.0f);
    const TriangleMesh ours = extractSurface(*grid);
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> tris;
    std::vector<openvdb::Vec4I> quads;
    openvdb::tools::volumeToMesh(*grid, points, tris, quads, 0.0, 0.0);
    TriangleMesh theirs;
    for (const auto& p : points) theirs.positions.push_back({p.x(), p.y(), p.z()});
    for (const auto& t : tris) theirs.triangles.push_back({t[0], t[1], t[2]});
    for (const auto& q : quads) {
        theirs.triangles.push_back({q[0], q[1], q[2]});
        theirs.triangles.push_back({q[0], q[2], q[3]});
    }
    EXPECT_NEAR(checkMesh(ours).area / checkMesh(theirs).area, 1.0, 2e-3);
    const MeshDistance d = compareMeshes(ours, theirs, 0.25);
    EXPECT_LT(d.hausdorff, 0.5);
}

TEST(MarchingCubes, OutputIsByteIdenticalForOneAndTwoThreads) {
    auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        45.0f, openvdb::Vec3f(0.5f), 1.0f, 3.0f);
    test::TempDir dir;
    tbb::task_arena one(1), two(2);
    TriangleMesh a, b, c;
    one.execute([&] { a = extractSurface(*grid); });
    two.execute([&] { b = extractSurface(*grid); });
    MarchingCubesSettings serial;
    serial.threaded = false;
    c = extractSurface(*grid, serial);
    writeMesh(a, dir / "a.ply");
    writeMesh(b, dir / "b.ply");
    writeMesh(c, dir / "c.ply");
    EXPECT_EQ(test::readBytes(dir / "a.ply"), test::readBytes(dir / "b.ply"));
    EXPECT_EQ(test::readBytes(dir / "a.ply"), test::readBytes(dir / "c.ply"));
}

// Extraction into a kept mesh reuses its storage and replaces all of it: after a larger mesh
// (with segments and another origin), a smaller one, and an empty grid, each is the mesh that
// a new extraction gives.
TEST(MarchingCubes, ExtractionIntoAKeptMeshReplacesItAndKeepsItsStorage) {
    auto large = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        40.0f, openvdb::Vec3f(0.5f), 1.0f, 3.0f);
    auto small = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        12.0f, openvdb::Vec3f(0.25f), 1.0f, 3.0f);
    small->transform().postTranslate(openvdb::Vec3d(632000.25, 4908000.5, 120.0));
    TriangleMesh kept;
    extractSurface(*large, kept);
    const TriangleMesh largeMesh = extractSurface(*large);
    EXPECT_EQ(kept.origin, largeMesh.origin);
    EXPECT_TRUE(kept.positions == largeMesh.positions);
    EXPECT_TRUE(kept.normals == largeMesh.normals);
    EXPECT_TRUE(kept.triangles == largeMesh.triangles);
    kept.segments.assign(kept.triangleCount(), 7);
    const Vec3f* storage = kept.positions.data();
    const std::size_t capacity = kept.positions.capacity();

    extractSurface(*small, kept);
    const TriangleMesh smallMesh = extractSurface(*small);
    ASSERT_LT(smallMesh.vertexCount(), largeMesh.vertexCount());
    EXPECT_EQ(kept.positions.data(), storage) << "the storage is kept";
    EXPECT_EQ(kept.positions.capacity(), capacity);
    EXPECT_EQ(kept.origin, smallMesh.origin);
    EXPECT_TRUE(kept.positions == smallMesh.positions);
    EXPECT_TRUE(kept.normals == smallMesh.normals);
    EXPECT_TRUE(kept.triangles == smallMesh.triangles);
    EXPECT_TRUE(kept.segments.empty());
    EXPECT_TRUE(kept.consistent());

    extractSurface(*openvdb::FloatGrid::create(3.0f), kept);
    EXPECT_EQ(kept.vertexCount(), 0u);
    EXPECT_EQ(kept.triangleCount(), 0u);
    EXPECT_TRUE(kept.normals.empty());
}

namespace {

// Keeps every part it is given, from any thread, and puts them together again.
class RecordingSink final : public MeshSink {
public:
    void begin(const Vec3d& origin, std::uint64_t vertices, std::uint64_t triangles) override {
        ++begun;
        mesh.origin = origin;
        mesh.positions.assign(vertices, Vec3f{});
        mesh.normals.assign(vertices, Vec3f{});
        mesh.triangles.assign(triangles, {});
        vertexSeen.assign(vertices, 0);
        triangleSeen.assign(triangles, 0);
    }
    void write(std::uint64_t v0, std::span<const Vec3f> positions, std::span<const Vec3f> normals,
               std::uint64_t t0, std::span<const std::array<std::uint32_t, 3>> triangles) override {
        std::lock_guard lock(mutex);
        if (begun != 1 || normals.size() != positions.size() ||
            v0 + positions.size() > mesh.vertexCount() ||
            t0 + triangles.size() > mesh.triangleCount()) {
            ++badParts;
            return;
        }
        for (std::size_t i = 0; i < positions.size(); ++i) {
            mesh.positions[v0 + i] = positions[i];
            mesh.normals[v0 + i] = normals[i];
            ++vertexSeen[v0 + i];
        }
        for (std::size_t i = 0; i < triangles.size(); ++i) {
            mesh.triangles[t0 + i] = triangles[i];
            ++triangleSeen[t0 + i];
        }
        ++parts;
    }

    std::mutex mutex;
    int begun = 0, parts = 0, badParts = 0;
    TriangleMesh mesh;
    std::vector<int> vertexSeen, triangleSeen;
};

}  // namespace

TEST(MarchingCubes, ASinkGetsEveryVertexAndTriangleOnceAndTheyMakeTheMesh) {
    auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        45.0f, openvdb::Vec3f(0.5f), 1.0f, 3.0f);
    grid->transform().postTranslate(openvdb::Vec3d(632000.25, 4908000.5, 120.0));
    const TriangleMesh whole = extractSurface(*grid);
    ASSERT_GT(whole.triangleCount(), 10'000u);
    for (const bool threaded : {true, false}) {
        MarchingCubesSettings s;
        s.threaded = threaded;
        RecordingSink sink;
        tbb::task_arena four(4);
        four.execute([&] { extractSurface(*grid, sink, s); });
        EXPECT_EQ(sink.begun, 1);
        EXPECT_EQ(sink.badParts, 0);
        EXPECT_GT(sink.parts, 1) << "the mesh comes in parts";
        EXPECT_EQ(std::count(sink.vertexSeen.begin(), sink.vertexSeen.end(), 1),
                  static_cast<long>(whole.vertexCount()));
        EXPECT_EQ(std::count(sink.triangleSeen.begin(), sink.triangleSeen.end(), 1),
                  static_cast<long>(whole.triangleCount()));
        EXPECT_EQ(sink.mesh.origin, whole.origin);
        EXPECT_TRUE(sink.mesh.positions == whole.positions);
        EXPECT_TRUE(sink.mesh.normals == whole.normals);
        EXPECT_TRUE(sink.mesh.triangles == whole.triangles);
    }
    // An empty grid still begins (with no vertices), so that a file sink gets its header.
    RecordingSink empty;
    extractSurface(*openvdb::FloatGrid::create(3.0f), empty);
    EXPECT_EQ(empty.begun, 1);
    EXPECT_EQ(empty.parts, 0);
    EXPECT_EQ(empty.mesh.vertexCount(), 0u);
}

TEST(MarchingCubes, DoubleGridsFogVolumesAndMirroredTransforms) {
    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::DoubleGrid>(
        20.0f, openvdb::Vec3f(0), 1.0f, 3.0f);
    const MeshCheck d = checkMesh(extractSurface(*sphere));
    EXPECT_TRUE(d.closed() && d.manifold() && d.oriented());
    EXPECT_EQ(d.eulerCharacteristic, 2);

    auto fog = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(20.0f, openvdb::Vec3f(0),
                                                                        1.0f, 3.0f);
    openvdb::tools::sdfToFogVolume(*fog);  // 1 inside, 0 outside, active tiles inside
    MarchingCubesSettings atHalf;
    atHalf.isovalue = 0.5;
    const TriangleMesh f = extractSurface(*fog, atHalf);
    const MeshCheck fc = checkMesh(f);
    EXPECT_TRUE(fc.closed() && fc.manifold() && fc.oriented());
    // A fog volume increases inward, so its normals point inward: winding still agrees.
    EXPECT_EQ(windingAgreement(f), 1.0);

    auto mirrored = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        20.0f, openvdb::Vec3f(0), 1.0f, 3.0f);
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.setToScale(openvdb::Vec3d(-1.0, 1.0, 1.0));
    mirrored->setTransform(openvdb::math::Transform::createLinearTransform(m));
    const TriangleMesh mm = extractSurface(*mirrored);
    EXPECT_EQ(windingAgreement(mm), 1.0);
    EXPECT_TRUE(checkMesh(mm).oriented());
}

// A rotated transform has off-diagonal terms, which axis-aligned maps skip: the vertices and
// normals of a rotated sphere must still be those of the sphere in world space.
TEST(MarchingCubes, RotatedTransformGivesTheWorldSphere) {
    const double voxel = 0.25, radius = 12.0 * voxel;
    auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        static_cast<float>(radius / voxel), openvdb::Vec3f(0), 1.0f, 3.0f);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
    grid->transform().postRotate(0.7, openvdb::math::Z_AXIS);
    grid->transform().postRotate(0.3, openvdb::math::X_AXIS);
    grid->transform().postTranslate(openvdb::Vec3d(3.0, -2.0, 5.0));
    const TriangleMesh m = extractSurface(*grid);
    ASSERT_GT(m.vertexCount(), 100u);
    double worstRadius = 0, worstNormal = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        const Vec3d d{w[0] - 3.0, w[1] + 2.0, w[2] - 5.0};
        const double r = std::hypot(d[0], d[1], d[2]);
        worstRadius = std::max(worstRadius, std::abs(r - radius));
        const Vec3f& n = m.normals[i];
        const double cosine = (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]) / r;
        worstNormal = std::max(worstNormal, 1.0 - cosine);
    }
    EXPECT_LT(worstRadius, 0.05 * voxel);  // linear vertices on a sphere of 12 voxels
    EXPECT_LT(worstNormal, 0.01);          // within about 8 degrees of the radius
}

TEST(MarchingCubes, GeoreferencedTransformKeepsMillimetres) {
    auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(10.0f, openvdb::Vec3f(0),
                                                                         0.5f, 3.0f);
    grid->transform().postTranslate(openvdb::Vec3d(632000.25, 4908000.5, 120.0));
    const TriangleMesh m = extractSurface(*grid);
    ASSERT_GT(m.vertexCount(), 0u);
    EXPECT_NE(m.origin[0], 0.0);
    double worst = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        const double r = std::hypot(w[0] - 632000.25, w[1] - 4908000.5, w[2] - 120.0);
        worst = std::max(worst, std::abs(r - 10.0));
    }
    EXPECT_LT(worst, 0.5 * 0.02);  // within 0.02 voxel of the true sphere, in metres
}

namespace {

// Joins box meshes by their border vertices' edges (an independent stitcher: a map from edge
// to the first vertex made for it).
TriangleMesh stitch(const std::vector<BoxMesh>& parts) {
    TriangleMesh out;
    std::map<std::pair<std::array<std::int32_t, 3>, int>, std::uint32_t> byEdge;
    for (const BoxMesh& part : parts) {
        if (part.mesh.vertexCount() == 0) continue;
        if (out.vertexCount() == 0) out.origin = part.mesh.origin;
        std::vector<std::uint32_t> index(part.mesh.vertexCount(), UINT32_MAX);
        for (const BorderVertex& b : part.border) {
            const auto [it, fresh] = byEdge.try_emplace(
                {b.lower, b.axis}, static_cast<std::uint32_t>(out.vertexCount()));
            if (fresh) {
                out.positions.push_back(part.mesh.positions[b.vertex]);
                out.normals.push_back(part.mesh.normals[b.vertex]);
            }
            index[b.vertex] = it->second;
        }
        for (std::size_t v = 0; v < index.size(); ++v) {
            if (index[v] != UINT32_MAX) continue;
            index[v] = static_cast<std::uint32_t>(out.vertexCount());
            out.positions.push_back(part.mesh.positions[v]);
            out.normals.push_back(part.mesh.normals[v]);
        }
        for (const auto& t : part.mesh.triangles)
            out.triangles.push_back({index[t[0]], index[t[1]], index[t[2]]});
    }
    return out;
}

std::vector<std::array<float, 6>> sortedVertices(const TriangleMesh& m) {
    std::vector<std::array<float, 6>> v;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        v.push_back({m.positions[i][0], m.positions[i][1], m.positions[i][2], m.normals[i][0],
                     m.normals[i][1], m.normals[i][2]});
    }
    std::sort(v.begin(), v.end());
    return v;
}

}  // namespace

TEST(MarchingCubes, BoxesThatPartitionTheGridStitchIntoTheWholeMesh) {
    // A torus cut by boxes of 16 voxels (2 leaves) on every axis, and a 24-voxel partition
    // offset from the origin, so seams cross the tube in every direction.
    const auto grid = test::torusLevelSet(1.0, 0.4, openvdb::Vec3d(0.05, -0.03, 0.02), 0.05);
    MarchingCubesSettings settings;
    settings.origin = Vec3d{0.0, 0.0, 0.0};
    const TriangleMesh whole = extractSurface(*grid, settings);
    for (const int side : {16, 24}) {
        const openvdb::CoordBBox bounds = grid->evalActiveVoxelBoundingBox();
        std::vector<BoxMesh> parts;
        std::size_t triangles = 0;
        auto down = [side](int v) { return static_cast<int>(std::floor(double(v) / side)) * side; };
        for (int x = down(bounds.min().x() - 8); x <= bounds.max().x(); x += side)
            for (int y = down(bounds.min().y() - 8); y <= bounds.max().y(); y += side)
                for (int z = down(bounds.min().z() - 8); z <= bounds.max().z(); z += side) {
                    const openvdb::CoordBBox box(
                        openvdb::Coord(x, y, z),
                        openvdb::Coord(x + side - 1, y + side - 1, z + side - 1));
                    parts.push_back(extractSurfaceInBox(*grid, box, settings));
                    triangles += parts.back().mesh.triangleCount();
                    for (const BorderVertex& b : parts.back().border) {
                        ASSERT_LT(b.vertex, parts.back().mesh.vertexCount());
                    }
                }
        EXPECT_EQ(triangles, whole.triangleCount()) << side;
        const TriangleMesh stitched = stitch(parts);
        // The same vertices, bit for bit (positions and normals), after sorting.
        EXPECT_EQ(sortedVertices(stitched), sortedVertices(whole)) << side;
        const MeshCheck c = checkMesh(stitched);
        expectClosedManifoldOriented(c, "boxes of " + std::to_string(side));
        EXPECT_EQ(c.eulerCharacteristic, 0) << side;
        EXPECT_EQ(c.components, 1u) << side;
    }
}

TEST(MarchingCubes, BoxesMustBeLeafAlignedOnALevelSet) {
    const auto grid = test::torusLevelSet(1.0, 0.4, openvdb::Vec3d(0.0), 0.05);
    EXPECT_THROW(
        extractSurfaceInBox(*grid, openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(9))),
        InputError);
    EXPECT_THROW(
        extractSurfaceInBox(*grid, openvdb::CoordBBox(openvdb::Coord(4), openvdb::Coord(11))),
        InputError);
    auto fog = grid->deepCopy();
    fog->setGridClass(openvdb::GRID_FOG_VOLUME);
    EXPECT_THROW(
        extractSurfaceInBox(*fog, openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(7))),
        InputError);
}
