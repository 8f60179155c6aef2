#include "vdbrecon/mesh/MeshCheck.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace vdbrecon;

namespace {

TriangleMesh tetrahedron() {
    TriangleMesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    m.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
    return m;
}

}  // namespace

TEST(MeshCheck, TetrahedronIsClosedManifoldOrientedWithEulerTwo) {
    const MeshCheck c = checkMesh(tetrahedron());
    EXPECT_EQ(c.vertices, 4u);
    EXPECT_EQ(c.edges, 6u);
    EXPECT_TRUE(c.closed());
    EXPECT_TRUE(c.manifold());
    EXPECT_TRUE(c.oriented());
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 2);
    EXPECT_NEAR(c.area, 1.5 + std::sqrt(3.0) / 2, 1e-6);
}

TEST(MeshCheck, DefectsAreCountedOneByOne) {
    TriangleMesh open = tetrahedron();
    open.triangles.pop_back();
    EXPECT_EQ(checkMesh(open).boundaryEdges, 3u);

    TriangleMesh flipped = tetrahedron();
    std::swap(flipped.triangles[3][1], flipped.triangles[3][2]);
    EXPECT_EQ(checkMesh(flipped).misorientedEdges, 3u);

    TriangleMesh fin = tetrahedron();  // a third triangle on edge 0-1
    fin.positions.push_back({0.5f, -1, 0});
    fin.triangles.push_back({0, 1, 4});
    EXPECT_EQ(checkMesh(fin).nonManifoldEdges, 1u);

    TriangleMesh bowtie;  // two triangles sharing only vertex 0, and an unused vertex
    bowtie.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}, {5, 5, 5}};
    bowtie.triangles = {{0, 1, 2}, {0, 3, 4}};
    const MeshCheck b = checkMesh(bowtie);
    EXPECT_EQ(b.nonManifoldVertices, 1u);
    EXPECT_EQ(b.unreferencedVertices, 1u);
    EXPECT_EQ(b.components, 2u);
    EXPECT_EQ(b.eulerCharacteristic, 5 - 6 + 2);

    TriangleMesh degenerate = tetrahedron();
    degenerate.positions.push_back({2, 2, 2});
    degenerate.triangles.push_back({4, 4, 1});  // repeated corner
    degenerate.positions.push_back({0.5f, 0, 0});
    degenerate.triangles.push_back({0, 5, 1});  // collinear: zero area
    EXPECT_EQ(checkMesh(degenerate).degenerateTriangles, 2u);
    EXPECT_EQ(checkMesh(degenerate).coincidentVertices, 0u);

    TriangleMesh apart = tetrahedron();  // a fourth corner split in two at one place
    apart.positions.push_back(apart.positions[3]);
    apart.triangles.back()[2] = 4;
    apart.positions.push_back(apart.positions[3]);  // unreferenced: not counted
    EXPECT_EQ(checkMesh(apart).coincidentVertices, 1u);

    TriangleMesh twice = tetrahedron();
    twice.triangles.push_back(twice.triangles[0]);
    EXPECT_EQ(checkMesh(twice).duplicateTriangles, 1u);
}

// A flat square whose corners lie on a pyramid over it: its vertices are all on the pyramid,
// so only points inside its triangles show the distance (0.98 at the centre, the apex's foot,
// to the pyramid's faces), as for a simplified mesh against the mesh it came from.
TEST(MeshCheck, PointsInsideTheTrianglesAreMeasuredBesidesTheVertices) {
    TriangleMesh flat, pyramid;
    flat.positions = {{0, 0, 0}, {10, 0, 0}, {10, 10, 0}, {0, 10, 0}};
    flat.triangles = {{0, 1, 2}, {0, 2, 3}};
    pyramid.positions = {{0, 0, 0}, {10, 0, 0}, {10, 10, 0}, {0, 10, 0}, {5, 5, 1}};
    pyramid.triangles = {{0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {3, 0, 4}};
    const double centre = 5.0 / std::sqrt(26.0);  // (5, 5, 0) to the plane of a face
    for (const std::size_t n : {std::size_t{3}, std::size_t{20000}}) {
        const MeshDistance d = compareMeshes(flat, pyramid, 0.1, n);
        EXPECT_GT(d.meshToReference, 0.0) << n;  // vertices alone would give 0
        EXPECT_LE(d.meshToReference, centre + 1e-9) << n;
        EXPECT_NEAR(d.referenceToMesh, 1.0, 1e-6) << n;  // the apex, a vertex
    }
    EXPECT_GT(compareMeshes(flat, pyramid, 0.1, 20000).meshToReference, 0.97 * centre);
}

TEST(MeshCheck, DistancesBetweenParallelPlanesAreTheirGap) {
    TriangleMesh a, b;
    a.positions = {{0, 0, 0}, {10, 0, 0}, {10, 10, 0}, {0, 10, 0}};
    a.triangles = {{0, 1, 2}, {0, 2, 3}};
    b = a;
    for (auto& p : b.positions) p[2] = 0.25f;
    const MeshDistance d = compareMeshes(a, b, 0.3, 5000);
    EXPECT_NEAR(d.chamfer, 0.25, 1e-6);
    EXPECT_NEAR(d.hausdorff, 0.25, 1e-6);
    EXPECT_EQ(d.fScore, 1.0);
    EXPECT_EQ(compareMeshes(a, b, 0.2, 5000).fScore, 0.0);
    EXPECT_NEAR(compareMeshes(a, a, 0.0, 5000).hausdorff, 0.0, 1e-12);
}
