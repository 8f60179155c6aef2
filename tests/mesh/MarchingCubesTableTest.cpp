// Exhaustive checks of the generated 256-case table.
#include "vdbrecon/mesh/MarchingCubesTable.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

using namespace vdbrecon::mc;

namespace {

int coord(int corner, int axis) {
    return (corner >> axis) & 1;
}

std::array<double, 3> midpoint(int e) {
    const auto& ec = kEdgeCorners[e];
    return {0.5 * (coord(ec[0], 0) + coord(ec[1], 0)), 0.5 * (coord(ec[0], 1) + coord(ec[1], 1)),
            0.5 * (coord(ec[0], 2) + coord(ec[1], 2))};
}

bool edgeOnFace(int e, int axis, int side) {
    const auto& ec = kEdgeCorners[e];
    return coord(ec[0], axis) == side && coord(ec[1], axis) == side;
}

// Directed triangle edges (vertex = cube edge index) of a case.
std::vector<std::pair<int, int>> directedEdges(int c) {
    const CubeCase& cc = cubeCases()[c];
    std::vector<std::pair<int, int>> out;
    for (int t = 0; t < cc.triangleCount; ++t) {
        for (int k = 0; k < 3; ++k) {
            out.emplace_back(cc.triangles[3 * t + k], cc.triangles[3 * t + (k + 1) % 3]);
        }
    }
    return out;
}

// The patch's boundary: directed edges whose reverse the cube does not use itself.
std::vector<std::pair<int, int>> boundaryEdges(int c) {
    const auto all = directedEdges(c);
    const std::set<std::pair<int, int>> set(all.begin(), all.end());
    std::vector<std::pair<int, int>> out;
    for (const auto& [a, b] : all) {
        if (!set.count({b, a})) out.emplace_back(a, b);
    }
    return out;
}

// Position of a cube edge after moving the cube by one along an axis: edges on the shared
// face are named by their midpoint, which both cubes agree on.
std::array<double, 3> shifted(std::array<double, 3> p, int axis, int by) {
    p[axis] += by;
    return p;
}

}  // namespace

TEST(MarchingCubesTable, RotationsAreTwentyFourDistinctPermutations) {
    const auto& r = cubeRotations();
    std::set<std::array<std::uint8_t, 8>> distinct(r.begin(), r.end());
    EXPECT_EQ(distinct.size(), 24u);
    for (const auto& p : r) {
        std::set<int> image(p.begin(), p.end());
        EXPECT_EQ(image.size(), 8u);
        // Rotations keep edges edges: corners one step apart stay one step apart.
        for (const auto& e : kEdgeCorners) {
            const int x = p[e[0]] ^ p[e[1]];
            EXPECT_TRUE(x == 1 || x == 2 || x == 4);
        }
    }
}

TEST(MarchingCubesTable, EveryCaseIsARotatedBasePatternOrItsComplement) {
    std::map<int, int> orbitSize;
    for (int c = 0; c < 256; ++c) {
        const CubeCase& cc = cubeCases()[c];
        ASSERT_LT(cc.basePattern, kBasePatterns.size());
        const int base =
            cc.complemented ? 255 ^ kBasePatterns[cc.basePattern] : kBasePatterns[cc.basePattern];
        int image = 0;
        for (int k = 0; k < 8; ++k) {
            if ((base >> k) & 1) image |= 1 << cubeRotations()[cc.rotation][k];
        }
        EXPECT_EQ(image, c);
        ++orbitSize[cc.basePattern];
    }
    // Orbit sizes under rotation and complement (Lorensen and Cline's 15 classes).
    const std::map<int, int> expected = {{0, 2},  {1, 16},  {2, 24},  {3, 24}, {4, 8},
                                         {5, 48}, {6, 48},  {7, 16},  {8, 6},  {9, 8},
                                         {10, 6}, {11, 12}, {12, 24}, {13, 2}, {14, 12}};
    EXPECT_EQ(orbitSize, expected);
}

TEST(MarchingCubesTable, BasePatternsAndComplementsHaveTheirTriangleCounts) {
    // Complements differ from their base where label-0 corners join across an ambiguous
    // face (patterns 3, 6, 7): there the surface is a band, not separate corner caps.
    const int base[15] = {0, 1, 2, 2, 2, 3, 3, 3, 2, 4, 4, 4, 4, 4, 4};
    const int complement[15] = {0, 1, 2, 4, 2, 3, 5, 5, 2, 4, 4, 4, 4, 4, 4};
    for (int b = 0; b < 15; ++b) {
        EXPECT_EQ(cubeCases()[kBasePatterns[b]].triangleCount, base[b]) << "pattern " << b;
        EXPECT_EQ(cubeCases()[255 ^ kBasePatterns[b]].triangleCount, complement[b])
            << "pattern " << b;
    }
}

TEST(MarchingCubesTable, TrianglesUseExactlyTheSignChangingEdges) {
    for (int c = 0; c < 256; ++c) {
        const CubeCase& cc = cubeCases()[c];
        std::uint16_t used = 0;
        for (int i = 0; i < 3 * cc.triangleCount; ++i) {
            const int e = cc.triangles[i];
            ASSERT_LT(e, kEdges);
            const auto& ec = kEdgeCorners[e];
            EXPECT_NE((c >> ec[0]) & 1, (c >> ec[1]) & 1) << "case " << c << " edge " << e;
            used |= static_cast<std::uint16_t>(1u << e);
        }
        EXPECT_EQ(used, cc.edgeMask) << "case " << c;
        if (c == 0 || c == 255) {
            EXPECT_EQ(cc.triangleCount, 0);
        }
        for (int t = 0; t < cc.triangleCount; ++t) {
            const auto* v = &cc.triangles[3 * t];
            EXPECT_TRUE(v[0] != v[1] && v[1] != v[2] && v[0] != v[2]) << "case " << c;
        }
    }
}

TEST(MarchingCubesTable, EachCubePatchIsAnOrientedSurfaceBoundedByFaceCurves) {
    for (int c = 0; c < 256; ++c) {
        std::map<std::pair<int, int>, int> count;
        for (const auto& d : directedEdges(c)) ++count[d];
        for (const auto& [d, n] : count) {
            EXPECT_EQ(n, 1) << "case " << c << ": edge used twice in one direction";
            const bool interior = count.count({d.second, d.first}) > 0;
            if (interior) continue;
            // A boundary edge of the patch must lie on a cube face (it is a face curve).
            bool onFace = false;
            for (int axis = 0; axis < 3; ++axis) {
                for (int side = 0; side < 2; ++side) {
                    onFace |= edgeOnFace(d.first, axis, side) && edgeOnFace(d.second, axis, side);
                }
            }
            EXPECT_TRUE(onFace) << "case " << c << ": boundary edge inside the cube";
        }
    }
}

TEST(MarchingCubesTable, NormalsPointTowardValuesAboveTheIsovalue) {
    // Trilinear interpolant of +1 (label 1) and -1 (label 0) corner values; at each triangle's
    // centroid its gradient points to the label-1 side, and so must the triangle's normal.
    for (int c = 0; c < 256; ++c) {
        const CubeCase& cc = cubeCases()[c];
        for (int t = 0; t < cc.triangleCount; ++t) {
            const auto a = midpoint(cc.triangles[3 * t]), b = midpoint(cc.triangles[3 * t + 1]),
                       d = midpoint(cc.triangles[3 * t + 2]);
            const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
            const double v[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
            const double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                                 u[0] * v[1] - u[1] * v[0]};
            const double p[3] = {(a[0] + b[0] + d[0]) / 3, (a[1] + b[1] + d[1]) / 3,
                                 (a[2] + b[2] + d[2]) / 3};
            double g[3] = {0, 0, 0};
            for (int k = 0; k < 8; ++k) {
                const double value = (c >> k) & 1 ? 1.0 : -1.0;
                for (int axis = 0; axis < 3; ++axis) {
                    double w = coord(k, axis) ? 1.0 : -1.0;  // d/daxis of the corner weight
                    for (int o = 0; o < 3; ++o) {
                        if (o != axis) w *= coord(k, o) ? p[o] : 1.0 - p[o];
                    }
                    g[axis] += value * w;
                }
            }
            EXPECT_GT(n[0] * g[0] + n[1] * g[1] + n[2] * g[2], 0.0)
                << "case " << c << " triangle " << t;
        }
    }
}

TEST(MarchingCubesTable, NeighbouringCubesAgreeOnEveryFaceCurve) {
    // For every pair of cases that can sit side by side (equal labels on the shared face), the
    // curves the two cubes draw on that face coincide and run in opposite directions.
    int pairs = 0;
    for (int axis = 0; axis < 3; ++axis) {
        for (int a = 0; a < 256; ++a) {
            for (int b = 0; b < 256; ++b) {
                bool compatible = true;
                for (int k = 0; k < 8 && compatible; ++k) {
                    if (coord(k, axis) == 1) {
                        compatible = ((a >> k) & 1) == ((b >> (k ^ (1 << axis))) & 1);
                    }
                }
                if (!compatible) continue;
                ++pairs;
                using Seg = std::pair<std::array<double, 3>, std::array<double, 3>>;
                std::set<Seg> fromA, fromB;
                for (const auto& [e0, e1] : boundaryEdges(a)) {
                    if (edgeOnFace(e0, axis, 1) && edgeOnFace(e1, axis, 1)) {
                        fromA.insert({midpoint(e0), midpoint(e1)});
                    }
                }
                for (const auto& [e0, e1] : boundaryEdges(b)) {
                    if (edgeOnFace(e0, axis, 0) && edgeOnFace(e1, axis, 0)) {
                        // Reversed: B must traverse A's curve the other way.
                        fromB.insert(
                            {shifted(midpoint(e1), axis, 1), shifted(midpoint(e0), axis, 1)});
                    }
                }
                ASSERT_EQ(fromA, fromB) << "cases " << a << " | " << b << " along axis " << axis;
            }
        }
    }
    EXPECT_EQ(pairs, 3 * 256 * 16);
}

TEST(MarchingCubesTable, NoTriangleLiesInACubeFace) {
    // Such a triangle would coincide with one of the neighbouring cube's.
    for (int c = 0; c < 256; ++c) {
        const CubeCase& cc = cubeCases()[c];
        for (int t = 0; t < cc.triangleCount; ++t) {
            for (int axis = 0; axis < 3; ++axis) {
                for (int side = 0; side < 2; ++side) {
                    const bool flat = edgeOnFace(cc.triangles[3 * t], axis, side) &&
                                      edgeOnFace(cc.triangles[3 * t + 1], axis, side) &&
                                      edgeOnFace(cc.triangles[3 * t + 2], axis, side);
                    EXPECT_FALSE(flat) << "case " << c << " triangle " << t;
                }
            }
        }
    }
}
