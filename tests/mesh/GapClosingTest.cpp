// Gap closing against meshes whose topology is known by construction: a subdivided
// icosahedron (closed, oriented, genus 0), holes cut into it, islands and fragments beside it.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>

#include "TestData.h"
#include "vdbrecon/mesh/GapClosing.h"
#include "vdbrecon/mesh/MeshCheck.h"

namespace vdbrecon {
namespace {

using test::icosphere;

Vec3d centroid(const TriangleMesh& m, std::size_t t) {
    Vec3d c{0, 0, 0};
    for (const std::uint32_t v : m.triangles[t]) {
        for (int a = 0; a < 3; ++a) c[a] += m.world(v)[a] / 3.0;
    }
    return c;
}

// @p m without the triangles whose centroid lies within @p radius of @p centre, and without
// the vertices they alone used.
TriangleMesh withHole(const TriangleMesh& m, const Vec3d& centre, double radius) {
    TriangleMesh out;
    out.origin = m.origin;
    std::vector<std::int64_t> to(m.vertexCount(), -1);
    for (std::size_t t = 0; t < m.triangleCount(); ++t) {
        const Vec3d c = centroid(m, t);
        if (std::hypot(c[0] - centre[0], c[1] - centre[1], c[2] - centre[2]) <= radius) continue;
        std::array<std::uint32_t, 3> tri{};
        for (int k = 0; k < 3; ++k) {
            const std::uint32_t v = m.triangles[t][k];
            if (to[v] < 0) {
                to[v] = static_cast<std::int64_t>(out.vertexCount());
                out.positions.push_back(m.positions[v]);
                out.normals.push_back(m.normals[v]);
            }
            tri[k] = static_cast<std::uint32_t>(to[v]);
        }
        out.triangles.push_back(tri);
    }
    return out;
}

// Appends a flat grid of nx x ny squares (2 nx ny triangles, 2 (nx + ny) boundary edges) of
// side s, from (x0, 0, z0).
void addIsland(TriangleMesh& m, int nx, int ny, double s, double z0, double x0 = 3.0) {
    const auto base = static_cast<std::uint32_t>(m.vertexCount());
    for (int i = 0; i <= nx; ++i) {
        for (int j = 0; j <= ny; ++j) {
            m.positions.push_back({float(x0 + i * s), float(j * s), float(z0)});
            m.normals.push_back({0, 0, 1});
        }
    }
    auto at = [&](int i, int j) { return base + static_cast<std::uint32_t>(i * (ny + 1) + j); };
    for (int i = 0; i < nx; ++i) {
        for (int j = 0; j < ny; ++j) {
            m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
    }
}

// Triangles as their corners' world positions, rotated to start at the least.
std::multiset<std::array<Vec3d, 3>> cornerTriangles(const TriangleMesh& m) {
    std::multiset<std::array<Vec3d, 3>> out;
    for (const auto& t : m.triangles) {
        std::array<Vec3d, 3> c = {m.world(t[0]), m.world(t[1]), m.world(t[2])};
        std::rotate(c.begin(), std::min_element(c.begin(), c.end()), c.end());
        out.insert(c);
    }
    return out;
}

GapSettings limits(double perimeter) {
    GapSettings s;
    s.fragmentTriangles = 8;
    s.holePerimeter = perimeter;
    return s;
}

TEST(GapClosing, FillsASmallHoleSoTheSphereIsClosedAgain) {
    const TriangleMesh sphere = icosphere(4);  // 5,120 triangles, edges of about 0.06
    TriangleMesh m = withHole(sphere, {0, 0, 1}, 0.15);
    const MeshCheck before = checkMesh(m);
    ASSERT_GT(before.boundaryEdges, 10u);
    const std::size_t vertices = m.vertexCount(), triangles = m.triangleCount();
    const GapStats g = closeGaps(m, limits(1.5));  // the rim is about 2 pi 0.15 = 0.94 long
    EXPECT_EQ(g.holesFilled, 1u);
    EXPECT_EQ(g.fillTriangles, before.boundaryEdges);
    EXPECT_EQ(g.loopsLeft, 0u);
    EXPECT_EQ(g.fragments, 0u);
    EXPECT_EQ(m.vertexCount(), vertices + 1);
    EXPECT_EQ(m.triangleCount(), triangles + before.boundaryEdges);
    const MeshCheck after = checkMesh(m);
    EXPECT_TRUE(after.closed());
    EXPECT_TRUE(after.manifold());
    EXPECT_TRUE(after.oriented());
    EXPECT_EQ(after.components, 1u);
    EXPECT_EQ(after.eulerCharacteristic, 2);
    EXPECT_EQ(after.degenerateTriangles, 0u);
    // The new vertex lies in the hole, lifted from the rim's mean (about 0.012 below the cap,
    // its sagitta) back onto the sphere by the curvature of the rim's normals, and faces out.
    const Vec3d c = m.world(m.vertexCount() - 1);
    EXPECT_NEAR(c[0], 0.0, 0.01);
    EXPECT_NEAR(c[1], 0.0, 0.01);
    EXPECT_NEAR(std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]), 1.0, 0.001);
    EXPECT_GT(m.normals.back()[2], 0.99f);
}

TEST(GapClosing, AFillWithoutVertexNormalsFacesTheWayItsTrianglesDo) {
    TriangleMesh m = withHole(icosphere(4), {0, 0, 1}, 0.15);
    m.normals.clear();
    GapCloser closer(limits(1.5));
    closer.scan(m, {}, {});
    closer.decide();
    std::vector<std::uint64_t> index;
    const TriangleMesh f = closer.fills(m.origin, m.vertexCount(), index);
    ASSERT_EQ(f.normals.size(), f.vertexCount());
    EXPECT_GT(f.normals.back()[2], 0.99f);
    // The fan's triangles face out too: their corners run counter-clockwise seen from +z.
    for (const auto& t : f.triangles) {
        const Vec3f &a = f.positions[t[0]], &b = f.positions[t[1]], &c = f.positions[t[2]];
        const float z = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        EXPECT_GT(z, 0.0f);
    }
}

TEST(GapClosing, LeavesALongerHoleOpen) {
    TriangleMesh m = withHole(icosphere(4), {0, 0, 1}, 0.15);
    const TriangleMesh before = m;
    const GapStats g = closeGaps(m, limits(0.8));
    EXPECT_EQ(g.holesFilled, 0u);
    EXPECT_EQ(g.loopsLeft, 1u);
    EXPECT_EQ(g.boundaryEdgesLeft, checkMesh(before).boundaryEdges);
    EXPECT_EQ(cornerTriangles(m), cornerTriangles(before));
    EXPECT_EQ(m.vertexCount(), before.vertexCount());
}

// A hole that spans no area, a slit: one triangle gone and its corners moved onto one line,
// with one normal (no curvature to lift the fan's centre off the line). Its fan would be
// three zero-area triangles: it stays open, and the mesh has none.
TEST(GapClosing, ASlitThatSpansNoAreaStaysOpen) {
    TriangleMesh m = icosphere(3);
    const auto [a, b, c] = m.triangles.back();
    m.triangles.pop_back();
    for (int k = 0; k < 3; ++k) m.positions[c][k] = 0.5f * (m.positions[a][k] + m.positions[b][k]);
    m.normals[a] = m.normals[b] = m.normals[c] = m.normals[a];
    ASSERT_EQ(checkMesh(m).boundaryEdges, 3u);
    const GapStats g = closeGaps(m, limits(1.5));
    EXPECT_EQ(g.holesFilled, 0u);
    EXPECT_EQ(g.loopsLeft, 1u);
    EXPECT_EQ(g.boundaryEdgesLeft, 3u);
    EXPECT_EQ(checkMesh(m).degenerateTriangles, 0u);
}

TEST(GapClosing, KeepsAnOpenIslandOpenAndRemovesFragments) {
    TriangleMesh m = icosphere(3);
    const TriangleMesh sphere = m;
    // An island of 4 x 4 squares: 32 triangles, a rim of 16 edges (0.8 long), fewer than 8
    // triangles per rim edge: it is a piece of open surface, not a hole.
    addIsland(m, 4, 4, 0.05, 0.0);
    // A triangle and a closed tetrahedron, far off: fragments.
    const auto t0 = static_cast<std::uint32_t>(m.vertexCount());
    for (const Vec3f p : {Vec3f{5, 0, 0}, Vec3f{5.1f, 0, 0}, Vec3f{5, 0.1f, 0}, Vec3f{6, 0, 0},
                          Vec3f{6.1f, 0, 0}, Vec3f{6, 0.1f, 0}, Vec3f{6, 0, 0.1f}}) {
        m.positions.push_back(p);
        m.normals.push_back({0, 0, 1});
    }
    m.triangles.push_back({t0, t0 + 1, t0 + 2});
    for (const auto& f : {std::array<std::uint32_t, 3>{3, 5, 4}, {3, 4, 6}, {4, 5, 6}, {3, 6, 5}})
        m.triangles.push_back({t0 + f[0], t0 + f[1], t0 + f[2]});
    // An unreferenced vertex goes too.
    m.positions.push_back({9, 9, 9});
    m.normals.push_back({0, 0, 1});
    const std::size_t islandVertices = 25;
    const GapStats g = closeGaps(m, limits(1.0));
    EXPECT_EQ(g.fragments, 2u);
    EXPECT_EQ(g.fragmentTriangles, 5u);
    EXPECT_EQ(g.holesFilled, 0u);
    EXPECT_EQ(g.loopsLeft, 1u);
    EXPECT_EQ(g.boundaryEdgesLeft, 16u);
    EXPECT_EQ(m.vertexCount(), sphere.vertexCount() + islandVertices);
    const MeshCheck c = checkMesh(m);
    EXPECT_EQ(c.unreferencedVertices, 0u);
    EXPECT_EQ(c.components, 2u);
    EXPECT_EQ(c.boundaryEdges, 16u);
    EXPECT_TRUE(m.consistent());
}

TEST(GapClosing, LoopsThatTouchAtAVertexStayOpen) {
    TriangleMesh m = icosphere(3);
    // Two triangles that share one vertex and no edge: their holes meet at that vertex.
    std::size_t a = 0, b = 0;
    for (std::size_t t = 1; t < m.triangleCount() && b == 0; ++t) {
        int shared = 0;
        for (const std::uint32_t u : m.triangles[0])
            shared += std::count(m.triangles[t].begin(), m.triangles[t].end(), u);
        if (shared == 1) b = t;
    }
    ASSERT_GT(b, a);
    m.triangles.erase(m.triangles.begin() + static_cast<std::ptrdiff_t>(b));
    m.triangles.erase(m.triangles.begin() + static_cast<std::ptrdiff_t>(a));
    const GapStats g = closeGaps(m, limits(10.0));
    EXPECT_EQ(g.holesFilled, 0u);
    EXPECT_EQ(g.boundaryEdgesLeft, 6u);
    EXPECT_EQ(checkMesh(m).boundaryEdges, 6u);
}

// The mesh cut into two parts by the x of each triangle's centroid (relative to the origin),
// numbered as a stream writer numbers them; the edited parts and the fills joined back into
// one mesh.
TriangleMesh closeInParts(const TriangleMesh& whole, const GapSettings& settings, GapStats& stats) {
    struct Part {
        TriangleMesh mesh;
        std::vector<std::uint64_t> index;
        std::vector<std::uint32_t> shared;
    };
    std::vector<std::uint8_t> side(whole.triangleCount());
    std::vector<std::uint8_t> uses(whole.vertexCount(), 0);
    for (std::size_t t = 0; t < whole.triangleCount(); ++t) {
        side[t] = centroid(whole, t)[0] - whole.origin[0] < 0.01 ? 0 : 1;
        for (const std::uint32_t v : whole.triangles[t]) uses[v] |= 1 << side[t];
    }
    std::vector<std::int64_t> number(whole.vertexCount(), -1);
    std::uint64_t next = 0;
    Part parts[2];
    for (int p = 0; p < 2; ++p) {
        Part& part = parts[p];
        EXPECT_GT(std::count(side.begin(), side.end(), p), 1000) << "the cut misses the mesh";
        part.mesh.origin = whole.origin;
        std::vector<std::int64_t> local(whole.vertexCount(), -1);
        for (std::size_t t = 0; t < whole.triangleCount(); ++t) {
            if (side[t] != p) continue;
            std::array<std::uint32_t, 3> tri{};
            for (int k = 0; k < 3; ++k) {
                const std::uint32_t v = whole.triangles[t][k];
                if (local[v] < 0) {
                    local[v] = static_cast<std::int64_t>(part.mesh.vertexCount());
                    part.mesh.positions.push_back(whole.positions[v]);
                    part.mesh.normals.push_back(whole.normals[v]);
                    if (number[v] < 0) number[v] = static_cast<std::int64_t>(next++);
                    part.index.push_back(static_cast<std::uint64_t>(number[v]));
                }
                tri[k] = static_cast<std::uint32_t>(local[v]);
            }
            part.mesh.triangles.push_back(tri);
        }
        for (std::size_t v = 0; v < whole.vertexCount(); ++v) {
            if (local[v] >= 0 && uses[v] == 3) part.shared.push_back(std::uint32_t(local[v]));
        }
        std::sort(part.shared.begin(), part.shared.end());
    }
    GapCloser closer(settings);
    for (const Part& p : parts) closer.scan(p.mesh, p.index, p.shared);
    closer.decide();
    TriangleMesh out;
    out.origin = whole.origin;
    auto join = [&](const TriangleMesh& part, const std::vector<std::uint64_t>& index) {
        for (std::size_t v = 0; v < part.vertexCount(); ++v) {
            if (index[v] == out.vertexCount()) {
                out.positions.push_back(part.positions[v]);
                out.normals.push_back(part.normals[v]);
            }
            EXPECT_LT(index[v], out.vertexCount()) << "a vertex numbered out of order";
        }
        for (const auto& t : part.triangles) {
            out.triangles.push_back({std::uint32_t(index[t[0]]), std::uint32_t(index[t[1]]),
                                     std::uint32_t(index[t[2]])});
        }
    };
    for (int p = 0; p < 2; ++p) {
        TriangleMesh edited;
        std::vector<std::uint64_t> index;
        const bool changed = closer.edit(p, parts[p].mesh, parts[p].index, edited, index);
        join(changed ? edited : parts[p].mesh, index);
    }
    EXPECT_EQ(closer.editedVertexCount(next), out.vertexCount() + closer.stats().holesFilled);
    std::vector<std::uint64_t> index;
    join(closer.fills(out.origin, out.vertexCount(), index), index);
    stats = closer.stats();
    return out;
}

TEST(GapClosing, APartedMeshGetsTheWholeMeshesResult) {
    // A hole, a fragment and an island that the cut at x = 0.01 runs through, a hole on one
    // side only, and a hole too long to fill that the cut runs through as well.
    TriangleMesh m = withHole(icosphere(4), {0, 0, 1}, 0.15);
    m = withHole(m, {0.8, 0, -0.6}, 0.12);
    m = withHole(m, {0, 0, -1}, 0.3);
    m.origin = {6.3e5, 4.9e6, 2.3e3};
    const auto f0 = static_cast<std::uint32_t>(m.vertexCount());
    for (const Vec3f p :
         {Vec3f{-0.05f, 2, 0}, Vec3f{0.05f, 2, 0}, Vec3f{-0.05f, 2.1f, 0}, Vec3f{0.05f, 2.1f, 0}}) {
        m.positions.push_back(p);
        m.normals.push_back({0, 0, 1});
    }
    m.triangles.push_back({f0, f0 + 1, f0 + 2});  // centroid x < 0.01
    m.triangles.push_back({f0 + 1, f0 + 3, f0 + 2});
    // An island of 12 triangles across the cut, 6 on either side: one component, too large
    // for a fragment, whose halves would be fragments if the parts were not joined.
    addIsland(m, 2, 3, 0.1, 3.0, -0.09);
    // By triangles, and by size: the island (0.2 x 0.3, a diagonal of 0.36) is wider than
    // 0.34, its halves (0.32) are not.
    GapSettings bySize = limits(1.5);
    bySize.fragmentTriangles = 1;
    bySize.fragmentSize = 0.34;
    for (const GapSettings& s : {limits(1.5), bySize}) {  // the small holes' rims are under 1.5
        GapStats parted;
        const TriangleMesh joined = closeInParts(m, s, parted);
        TriangleMesh whole = m;
        const GapStats g = closeGaps(whole, s);
        EXPECT_EQ(g.holesFilled, 2u);
        EXPECT_EQ(g.fragments, 1u);
        EXPECT_EQ(g.loopsLeft, 2u);
        EXPECT_EQ(parted.holesFilled, g.holesFilled);
        EXPECT_EQ(parted.fragments, g.fragments);
        EXPECT_EQ(parted.fragmentTriangles, g.fragmentTriangles);
        EXPECT_EQ(parted.loopsLeft, g.loopsLeft);
        EXPECT_EQ(parted.boundaryEdgesLeft, g.boundaryEdgesLeft);
        EXPECT_EQ(joined.vertexCount(), whole.vertexCount());
        EXPECT_EQ(cornerTriangles(joined), cornerTriangles(whole));
        const MeshCheck c = checkMesh(joined);
        EXPECT_EQ(c.boundaryEdges, g.boundaryEdgesLeft);
        EXPECT_TRUE(c.oriented());
        EXPECT_EQ(c.unreferencedVertices, 0u);
    }
}

TEST(GapClosing, APieceNoWiderThanTheFragmentSizeGoesHoweverManyTrianglesItHas) {
    // The island of 4 x 4 squares of KeepsAnOpenIslandOpen...: 32 triangles, 0.2 x 0.2 (a
    // diagonal of 0.28). Kept below that size, removed from it up.
    for (const double size : {0.0, 0.25, 0.3}) {
        TriangleMesh m = icosphere(3);
        const std::size_t sphere = m.triangleCount();
        addIsland(m, 4, 4, 0.05, 0.0);
        GapSettings s = limits(1.0);
        s.fragmentSize = size;
        const GapStats g = closeGaps(m, s);
        const bool gone = size >= 0.3;
        EXPECT_EQ(g.fragments, gone ? 1u : 0u) << size;
        EXPECT_EQ(g.fragmentTriangles, gone ? 32u : 0u) << size;
        EXPECT_EQ(m.triangleCount(), sphere + (gone ? 0 : 32)) << size;
    }
}

}  // namespace
}  // namespace vdbrecon
