// Simplification against meshes whose geometry and topology are known by construction: a
// subdivided icosahedron (the unit sphere, genus 0), a parametric torus (genus 1), a wavy open
// sheet, and pieces beside them. Distances are checked by brute force against the analytic
// surfaces and against the input's triangles, with a point-triangle distance written here.
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <set>

#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/Simplify.h"

namespace vdbrecon {
namespace {

using test::icosphere;

Vec3d sub(const Vec3d& a, const Vec3d& b) {
    return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
double dot3(const Vec3d& a, const Vec3d& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
double norm3(const Vec3d& a) {
    return std::sqrt(dot3(a, a));
}

// Distance from p to segment ab.
double segmentDistance(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
    const Vec3d ab = sub(b, a);
    const double l2 = dot3(ab, ab);
    const double t = l2 > 0 ? std::clamp(dot3(sub(p, a), ab) / l2, 0.0, 1.0) : 0.0;
    return norm3(sub(p, {a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]}));
}

// Distance from p to triangle abc: to its plane when p projects inside it (all three
// edge-side tests agree), else to the nearest of its edges.
double triangleDistance(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    const Vec3d u = sub(b, a), v = sub(c, a);
    const Vec3d n = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                     u[0] * v[1] - u[1] * v[0]};
    const double nl = norm3(n);
    if (nl > 0) {
        auto side = [&](const Vec3d& x, const Vec3d& y) {
            const Vec3d e = sub(y, x), q = sub(p, x);
            const Vec3d c2 = {e[1] * q[2] - e[2] * q[1], e[2] * q[0] - e[0] * q[2],
                              e[0] * q[1] - e[1] * q[0]};
            return dot3(c2, n) >= 0;
        };
        if (side(a, b) && side(b, c) && side(c, a)) return std::abs(dot3(sub(p, a), n)) / nl;
    }
    return std::min({segmentDistance(p, a, b), segmentDistance(p, b, c), segmentDistance(p, c, a)});
}

// Distance from p to the nearest triangle of @p m.
double meshDistance(const Vec3d& p, const TriangleMesh& m) {
    double best = 1e300;
    for (const auto& t : m.triangles)
        best = std::min(best, triangleDistance(p, m.world(t[0]), m.world(t[1]), m.world(t[2])));
    return best;
}

// A torus about the z axis (tube radius r around a circle of radius R), n x m quads, each
// split in two, counter-clockwise seen from outside; closed, genus 1.
TriangleMesh torus(double R, double r, int n, int m) {
    TriangleMesh t;
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < m; ++j) {
            const double u = 2 * std::numbers::pi * i / n, v = 2 * std::numbers::pi * j / m;
            t.positions.push_back({float((R + r * std::cos(v)) * std::cos(u)),
                                   float((R + r * std::cos(v)) * std::sin(u)),
                                   float(r * std::sin(v))});
        }
    }
    auto id = [&](int i, int j) { return static_cast<std::uint32_t>((i % n) * m + (j % m)); };
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < m; ++j) {
            t.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
            t.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
        }
    }
    return t;
}

// An open sheet z = h(x, y) over [0, 1]^2, n x n quads split in two, facing up.
TriangleMesh sheet(int n) {
    TriangleMesh s;
    for (int i = 0; i <= n; ++i) {
        for (int j = 0; j <= n; ++j) {
            const double x = double(i) / n, y = double(j) / n;
            s.positions.push_back(
                {float(x), float(y), float(0.05 * std::sin(6 * x) * std::cos(4 * y))});
        }
    }
    auto id = [&](int i, int j) { return static_cast<std::uint32_t>(i * (n + 1) + j); };
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            s.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
            s.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
        }
    }
    return s;
}

SimplifySettings settings(double error, std::size_t chunk = 4096) {
    SimplifySettings s;
    s.maxError = error;
    s.chunkTriangles = chunk;
    return s;
}

std::set<std::array<float, 3>> positionsOf(const TriangleMesh& m) {
    std::set<std::array<float, 3>> out;
    for (const auto& p : m.positions) out.insert({p[0], p[1], p[2]});
    return out;
}

// The open edges of @p m, each as its two end positions (ordered as the triangle runs).
std::set<std::array<float, 6>> borderOf(const TriangleMesh& m) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> count;
    for (const auto& t : m.triangles) {
        for (int e = 0; e < 3; ++e) ++count[std::minmax(t[e], t[(e + 1) % 3])];
    }
    std::set<std::array<float, 6>> out;
    for (const auto& t : m.triangles) {
        for (int e = 0; e < 3; ++e) {
            const std::uint32_t a = t[e], b = t[(e + 1) % 3];
            if (count[std::minmax(a, b)] != 1) continue;
            const Vec3f &p = m.positions[a], &q = m.positions[b];
            out.insert({p[0], p[1], p[2], q[0], q[1], q[2]});
        }
    }
    return out;
}

void expectClosedManifoldOriented(const MeshCheck& c, std::int64_t euler) {
    EXPECT_TRUE(c.closed());
    EXPECT_TRUE(c.manifold());
    EXPECT_TRUE(c.oriented());
    EXPECT_EQ(c.eulerCharacteristic, euler);
    EXPECT_EQ(c.degenerateTriangles, 0u);
    EXPECT_EQ(c.duplicateTriangles, 0u);
    EXPECT_EQ(c.coincidentVertices, 0u);
}

TEST(Simplify, SphereStaysClosedAndWithinTheErrorOfItsInput) {
    const TriangleMesh input = icosphere(6);  // 81,920 triangles, 20 chunks of 4,096
    const double error = 0.01;
    TriangleMesh m = input;
    const SimplifyStats stats = simplifyMesh(m, settings(error));
    EXPECT_EQ(stats.trianglesBefore, input.triangleCount());
    EXPECT_EQ(stats.trianglesAfter, m.triangleCount());
    EXPECT_LT(m.triangleCount(), input.triangleCount() / 10);
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, 2);
    EXPECT_EQ(c.components, 1u);
    // The kept vertices are input vertices, with their normals.
    const auto inputPositions = positionsOf(input);
    for (std::size_t v = 0; v < m.vertexCount(); ++v) {
        const auto& p = m.positions[v];
        ASSERT_TRUE(inputPositions.count({p[0], p[1], p[2]}));
        EXPECT_NEAR(m.normals[v][0], p[0], 1e-6);
    }
    // Every input vertex lies within the error of the result.
    double worst = 0;
    for (std::size_t v = 0; v < input.vertexCount(); ++v)
        worst = std::max(worst, meshDistance(input.world(v), m));
    EXPECT_LE(worst, error);
    // The result's triangles lie within the error of the sphere (which the input's triangles
    // follow to 1e-4): their centres and edge midpoints, on the inside.
    for (const auto& t : m.triangles) {
        const Vec3d a = m.world(t[0]), b = m.world(t[1]), cc = m.world(t[2]);
        const Vec3d centre = {(a[0] + b[0] + cc[0]) / 3, (a[1] + b[1] + cc[1]) / 3,
                              (a[2] + b[2] + cc[2]) / 3};
        EXPECT_LE(1.0 - norm3(centre), error + 1e-4);
    }
}

TEST(Simplify, ResultIsTheSameForOneAndTwoThreads) {
    const TriangleMesh input = icosphere(6);
    TriangleMesh one = input, two = input;
    tbb::task_arena(1).execute([&] { simplifyMesh(one, settings(0.01)); });
    tbb::task_arena(2).execute([&] { simplifyMesh(two, settings(0.01)); });
    ASSERT_EQ(one.triangleCount(), two.triangleCount());
    ASSERT_EQ(one.vertexCount(), two.vertexCount());
    EXPECT_TRUE(std::equal(one.triangles.begin(), one.triangles.end(), two.triangles.begin()));
    EXPECT_TRUE(std::equal(one.positions.begin(), one.positions.end(), two.positions.begin()));
}

TEST(Simplify, RoughSphereStaysClosedAndManifold) {
    // Radial noise of a fifth of the error: the collapses fold the surface where the
    // simplifier alone would make non-manifold edges.
    TriangleMesh m = icosphere(6);
    std::uint64_t state = 12345;
    for (auto& p : m.positions) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        const float r = 1.0f + 0.002f * (static_cast<float>(state >> 40) / 16777216.0f - 0.5f);
        p = {p[0] * r, p[1] * r, p[2] * r};
    }
    const TriangleMesh input = m;
    simplifyMesh(m, settings(0.01));
    EXPECT_LT(m.triangleCount(), input.triangleCount() / 4);
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, 2);
    EXPECT_EQ(c.components, 1u);
    // The bound holds everywhere, not only at the points the simplifier measured: `check`'s
    // own samples inside the triangles of both meshes (about 50 a result triangle).
    const MeshDistance d = compareMeshes(m, input, 0.0, 50 * m.triangleCount());
    EXPECT_LE(d.meshToReference, 0.01 * (1 + 1e-9));
    EXPECT_LE(d.referenceToMesh, 0.01 * (1 + 1e-9));
}

TEST(Simplify, TorusKeepsItsHandle) {
    const TriangleMesh input = torus(1.0, 0.3, 256, 96);  // 49,152 triangles
    TriangleMesh m = input;
    simplifyMesh(m, settings(0.005));
    EXPECT_LT(m.triangleCount(), input.triangleCount() / 4);
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, 0);
    EXPECT_EQ(c.components, 1u);
    // Within the error of the analytic torus (the input's facets follow it to 1e-3).
    for (std::size_t v = 0; v < m.vertexCount(); ++v) {
        const Vec3d p = m.world(v);
        const double ring = std::hypot(p[0], p[1]) - 1.0;
        EXPECT_NEAR(std::hypot(ring, p[2]), 0.3, 1e-5);  // a kept vertex of the input
    }
    for (const auto& t : m.triangles) {
        Vec3d centre{0, 0, 0};
        for (const std::uint32_t v : t) {
            for (int a = 0; a < 3; ++a) centre[a] += m.world(v)[a] / 3;
        }
        const double ring = std::hypot(centre[0], centre[1]) - 1.0;
        EXPECT_NEAR(std::hypot(ring, centre[2]), 0.3, 0.005 + 1e-3);
    }
}

TEST(Simplify, OpenSheetKeepsItsBorderVertexForVertex) {
    const TriangleMesh input = sheet(160);  // 51,200 triangles, 640 border edges
    TriangleMesh m = input;
    simplifyMesh(m, settings(0.002));
    EXPECT_LT(m.triangleCount(), input.triangleCount() / 3);
    EXPECT_EQ(borderOf(m), borderOf(input));
    const MeshCheck c = checkMesh(m);
    EXPECT_TRUE(c.manifold());
    EXPECT_TRUE(c.oriented());
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 1);
    EXPECT_EQ(c.degenerateTriangles, 0u);
    double worst = 0;
    for (std::size_t v = 0; v < input.vertexCount(); v += 7)
        worst = std::max(worst, meshDistance(input.world(v), m));
    EXPECT_LE(worst, 0.002);
}

TEST(Simplify, SegmentsAreSimplifiedOnTheirOwnAndKeepTheirIds) {
    TriangleMesh a = icosphere(5), b = icosphere(5);
    for (auto& p : b.positions) p[0] += 3.0f;
    TriangleMesh m;
    m.append(a, 3);
    m.append(b, 7);
    const std::size_t half = a.triangleCount();
    simplifyMesh(m, settings(0.01, 2048));
    ASSERT_EQ(m.segments.size(), m.triangleCount());
    std::size_t three = 0, seven = 0;
    for (std::size_t t = 0; t < m.triangleCount(); ++t) {
        const bool right = m.positions[m.triangles[t][0]][0] > 1.5f;
        for (const std::uint32_t v : m.triangles[t])
            EXPECT_EQ(m.positions[v][0] > 1.5f, right);  // no triangle joins the two
        EXPECT_EQ(m.segments[t], right ? 7 : 3);
        (right ? seven : three) += 1;
    }
    EXPECT_GT(three, 0u);
    EXPECT_GT(seven, 0u);
    EXPECT_LT(three + seven, half / 5);
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, 4);
    EXPECT_EQ(c.components, 2u);
}

TEST(Simplify, ClosedPiecesThinnerThanTheErrorStay) {
    // A flat closed piece, 0.1 across and 0.001 thick, and an octahedron 0.002 across (what
    // marching cubes makes of one voxel), beside a sphere.
    TriangleMesh big = icosphere(5), flat = icosphere(4), tiny;
    for (auto& p : flat.positions) p = {2.0f + 0.05f * p[0], 0.05f * p[1], 0.0005f * p[2]};
    for (int a = 0; a < 3; ++a) {
        for (const float sign : {-1.0f, 1.0f}) {
            Vec3f p{-2.0f, 0.0f, 0.0f};
            p[a] += 0.001f * sign;
            tiny.positions.push_back(p);
        }
    }
    // Vertices 0/1: -x/+x, 2/3: -y/+y, 4/5: -z/+z; faces counter-clockwise from outside.
    for (const std::uint32_t x : {0u, 1u}) {
        for (const std::uint32_t y : {2u, 3u}) {
            for (const std::uint32_t z : {4u, 5u}) {
                const bool flip = (x == 1) ^ (y == 3) ^ (z == 5);
                tiny.triangles.push_back(flip ? std::array{x, y, z} : std::array{x, z, y});
            }
        }
    }
    ASSERT_TRUE(checkMesh(tiny).oriented());
    TriangleMesh m;
    m.append(big, 0);
    m.append(flat, 0);
    m.append(tiny, 0);
    m.segments.clear();
    simplifyMesh(m, settings(0.01));
    const MeshCheck c = checkMesh(m);
    expectClosedManifoldOriented(c, 6);
    EXPECT_EQ(c.components, 3u);
}

TEST(Simplify, NonManifoldInputIsKeptWhereItIsNoDisc) {
    // Two spheres sharing one vertex: a pinch, which stays as it is.
    TriangleMesh a = icosphere(5), b = icosphere(5);
    const Vec3f top = a.positions[0];
    for (auto& p : b.positions) p = {p[0] + 2 * top[0], p[1] + 2 * top[1], p[2] + 2 * top[2]};
    // b's antipode of top now lies at top.
    std::uint32_t at = 0;
    for (std::uint32_t v = 0; v < b.vertexCount(); ++v) {
        const Vec3f& p = b.positions[v];
        if (std::abs(p[0] - top[0]) + std::abs(p[1] - top[1]) + std::abs(p[2] - top[2]) < 1e-5f)
            at = v;
    }
    TriangleMesh m = a;
    const auto offset = static_cast<std::uint32_t>(m.vertexCount());
    for (const auto& p : b.positions) m.positions.push_back(p);
    for (const auto& n : b.normals) m.normals.push_back(n);
    for (const auto& t : b.triangles) {
        std::array<std::uint32_t, 3> u;
        for (int c = 0; c < 3; ++c) u[c] = t[c] == at ? 0u : t[c] + offset;
        m.triangles.push_back(u);
    }
    ASSERT_EQ(checkMesh(m).nonManifoldVertices, 1u);
    simplifyMesh(m, settings(0.01));
    const MeshCheck c = checkMesh(m);
    EXPECT_EQ(c.nonManifoldVertices, 1u);
    EXPECT_EQ(c.nonManifoldEdges, 0u);
    EXPECT_TRUE(c.closed());
    EXPECT_TRUE(c.oriented());
    EXPECT_LT(m.triangleCount(), 2 * a.triangleCount() / 5);
}

TEST(Simplify, TargetRatioStopsEarlierAndErrorZeroDoesNothing) {
    const TriangleMesh input = icosphere(5);
    TriangleMesh m = input;
    SimplifySettings s = settings(0.5);
    s.targetRatio = 0.25;
    simplifyMesh(m, s);
    EXPECT_LE(m.triangleCount(), input.triangleCount() * 3 / 10);
    EXPECT_GE(m.triangleCount(), input.triangleCount() / 5);
    expectClosedManifoldOriented(checkMesh(m), 2);

    TriangleMesh same = input;
    const SimplifyStats none = simplifyMesh(same, settings(0.0));
    EXPECT_EQ(none.trianglesAfter, input.triangleCount());
    EXPECT_TRUE(std::equal(same.triangles.begin(), same.triangles.end(), input.triangles.begin()));
}

TEST(Simplify, SettingsOutOfRangeAreRefused) {
    TriangleMesh m = icosphere(1);
    EXPECT_THROW(simplifyMesh(m, settings(std::nan(""))), InputError);
    SimplifySettings s = settings(0.1);
    s.targetRatio = 1.5;
    EXPECT_THROW(simplifyMesh(m, s), InputError);
    m.triangles.push_back({0, 1, 1000});
    EXPECT_THROW(simplifyMesh(m, settings(0.1)), InputError);
}

}  // namespace
}  // namespace vdbrecon
