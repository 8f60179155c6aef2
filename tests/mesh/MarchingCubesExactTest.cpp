// Topologically exact marching cubes: every variant of the exact table is checked for what a
// cube's patch must be, and the variant chosen for given corner values is checked against the
// trilinear interpolant's isosurface, found independently by resampling the cube finely and
// extracting the samples with the unambiguous table (MarchingCubesTableTest checks that one).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <random>
#include <set>

#include "vdbrecon/mesh/MarchingCubes.h"
#include "vdbrecon/mesh/MarchingCubesTable.h"

using namespace vdbrecon::mc;
using vdbrecon::extractSurface;
using vdbrecon::MarchingCubesSettings;
using vdbrecon::TriangleMesh;

namespace {

int coord(int corner, int axis) {
    return (corner >> axis) & 1;
}

bool edgeOnFace(int e, int axis, int side) {
    const auto& ec = kEdgeCorners[e];
    return coord(ec[0], axis) == side && coord(ec[1], axis) == side;
}

int find(std::vector<int>& parent, int a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
}

// What the tests compare: per component of the surface in the cube, the crossing edges on it
// and its Euler characteristic; and the face curves as directed pairs of crossing edges.
struct Topology {
    std::multiset<std::pair<std::set<int>, int>> components;
    std::set<std::pair<int, int>> curves;
    bool operator==(const Topology& o) const {
        return components == o.components && curves == o.curves;
    }
};

std::string describe(const Topology& t) {
    std::string s = "components:";
    for (const auto& [edges, chi] : t.components) {
        s += " {";
        for (int e : edges) s += std::to_string(e) + " ";
        s += "chi " + std::to_string(chi) + "}";
    }
    s += " curves:";
    for (const auto& [a, b] : t.curves) s += " " + std::to_string(a) + ">" + std::to_string(b);
    return s;
}

// Topology of triangles over vertices 0 .. n-1, of which `marked` are the cube's crossing
// edges (vertex marked[e] for edge e, -1 for none): components with their Euler
// characteristic, and the boundary walked from each marked vertex to the next one.
Topology topologyOf(int n, const std::vector<std::array<int, 3>>& triangles,
                    const std::array<int, kEdges>& marked) {
    std::vector<int> parent(n);
    std::iota(parent.begin(), parent.end(), 0);
    std::vector<std::uint64_t> directed;
    for (const auto& t : triangles) {
        for (int k = 0; k < 3; ++k) {
            directed.push_back(std::uint64_t(t[k]) << 32 | std::uint32_t(t[(k + 1) % 3]));
            parent[find(parent, t[k])] = find(parent, t[(k + 1) % 3]);
        }
    }
    std::sort(directed.begin(), directed.end());
    // Per component: vertices, twice the edges, faces.
    std::vector<std::array<long, 3>> vef(n, {0, 0, 0});
    std::vector<bool> used(n, false);
    for (const auto& t : triangles) {
        for (int v : t) used[v] = true;
        ++vef[find(parent, t[0])][2];
    }
    for (int v = 0; v < n; ++v) {
        if (used[v]) ++vef[find(parent, v)][0];
    }
    std::vector<int> nextOnBoundary(n, -1);  // boundary edges a -> b, the patch's direction
    for (const std::uint64_t d : directed) {
        const int a = static_cast<int>(d >> 32), b = static_cast<int>(d & 0xFFFFFFFFu);
        const bool interior = std::binary_search(directed.begin(), directed.end(),
                                                 std::uint64_t(b) << 32 | std::uint32_t(a));
        vef[find(parent, a)][1] += interior ? 1 : 2;
        if (!interior) nextOnBoundary[a] = b;
    }
    std::vector<int> edgeOfVertex(n, -1);
    for (int e = 0; e < kEdges; ++e) {
        if (marked[e] >= 0) edgeOfVertex[marked[e]] = e;
    }
    Topology out;
    std::map<int, std::set<int>> edgesOf;
    for (int e = 0; e < kEdges; ++e) {
        if (marked[e] >= 0) edgesOf[find(parent, marked[e])].insert(e);
    }
    for (int v = 0; v < n; ++v) {
        if (!used[v] || find(parent, v) != v) continue;
        out.components.insert(
            {edgesOf[v], static_cast<int>(vef[v][0] - vef[v][1] / 2 + vef[v][2])});
    }
    for (int e = 0; e < kEdges; ++e) {
        if (marked[e] < 0) continue;
        int w = marked[e];
        for (int steps = 0; steps <= n; ++steps) {
            w = nextOnBoundary[w];
            if (w < 0) break;
            if (edgeOfVertex[w] >= 0) {
                out.curves.insert({e, edgeOfVertex[w]});
                break;
            }
        }
    }
    return out;
}

Topology topologyOf(const ExactVariant& v) {
    std::vector<std::array<int, 3>> triangles;
    for (int t = 0; t < v.triangleCount; ++t) {
        triangles.push_back({v.triangles[3 * t], v.triangles[3 * t + 1], v.triangles[3 * t + 2]});
    }
    std::array<int, kEdges> marked;
    marked.fill(-1);
    for (const auto& t : triangles) {
        for (int e : t) {
            if (e < kEdges) marked[e] = e;
        }
    }
    return topologyOf(kEdges + kMaxCentres, triangles, marked);
}

double trilinear(const std::array<double, kCorners>& d, double x, double y, double z) {
    double f = 0.0;
    for (int c = 0; c < kCorners; ++c) {
        f += d[c] * (coord(c, 0) ? x : 1 - x) * (coord(c, 1) ? y : 1 - y) *
             (coord(c, 2) ? z : 1 - z);
    }
    return f;
}

// The oracle: the interpolant sampled at (n + 1)^3 points and meshed with cubeCases(), whose
// cubes at this scale are almost never ambiguous; vertices welded per fine edge.
Topology resampled(const std::array<double, kCorners>& d, int n) {
    const int m = n + 1;
    std::vector<double> f(m * m * m);
    for (int i = 0; i < m; ++i) {
        for (int j = 0; j < m; ++j) {
            for (int k = 0; k < m; ++k) {
                f[(i * m + j) * m + k] = trilinear(d, double(i) / n, double(j) / n, double(k) / n);
            }
        }
    }
    // Vertex per fine edge (lower end, axis), numbered as made.
    std::vector<int> vertexOf(3 * m * m * m, -1);
    int vertices = 0;
    std::vector<std::array<int, 3>> triangles;
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            for (int k = 0; k < n; ++k) {
                int c = 0;
                for (int q = 0; q < kCorners; ++q) {
                    const double v =
                        f[((i + coord(q, 0)) * m + j + coord(q, 1)) * m + k + coord(q, 2)];
                    c |= (v >= 0.0) << q;
                }
                const CubeCase& cc = cubeCases()[c];
                for (int t = 0; t < cc.triangleCount; ++t) {
                    std::array<int, 3> tri;
                    for (int s = 0; s < 3; ++s) {
                        const int e = cc.triangles[3 * t + s];
                        const int lo = kEdgeCorners[e][0];
                        const int key =
                            (((i + coord(lo, 0)) * m + j + coord(lo, 1)) * m + k + coord(lo, 2)) *
                                3 +
                            e / 4;
                        if (vertexOf[key] < 0) vertexOf[key] = vertices++;
                        tri[s] = vertexOf[key];
                    }
                    triangles.push_back(tri);
                }
            }
        }
    }
    // Each crossing edge of the cube is linear, so its one crossing is one fine vertex.
    std::array<int, kEdges> marked;
    marked.fill(-1);
    for (int e = 0; e < kEdges; ++e) {
        const int lo = kEdgeCorners[e][0];
        int key = 0;
        for (int a = 0; a < 3; ++a) key = key * m + (e / 4 != a && coord(lo, a) ? n : 0);
        for (int x = 0; x < n; ++x) {
            int at = key;
            if (e / 4 == 0) at += x * m * m;
            if (e / 4 == 1) at += x * m;
            if (e / 4 == 2) at += x;
            if (vertexOf[at * 3 + e / 4] >= 0) marked[e] = vertexOf[at * 3 + e / 4];
        }
    }
    return topologyOf(vertices, triangles, marked);
}

}  // namespace

TEST(MarchingCubesExact, EveryVariantIsAnOrientedManifoldPatchOnItsFaceCurves) {
    const ExactTable& table = exactTable();
    int variants = 0;
    for (int c = 0; c < 256; ++c) {
        const ExactCase& ec = table.cases[c];
        const int k = std::popcount(static_cast<unsigned>(ec.ambiguousFaces));
        for (int bits = 0; bits < (1 << k); ++bits) {
            const FaceResolution& r = table.resolutions[ec.firstResolution + bits];
            ASSERT_GE(r.variantCount, 1);
            // The face curves this decision draws, by the rule written out again here: on a
            // face with two crossings one curve; with four, the corners of the label that the
            // decision does not join are each cut off.
            std::set<std::pair<int, int>> expected;
            for (int f = 0, j = 0; f < kFaces; ++f) {
                std::vector<int> crossing;
                for (int e = 0; e < kEdges; ++e) {
                    const auto& ends = kEdgeCorners[e];
                    if (edgeOnFace(e, f / 2, f % 2) && ((c >> ends[0]) & 1) != ((c >> ends[1]) & 1))
                        crossing.push_back(e);
                }
                if (crossing.size() == 2) expected.insert({crossing[0], crossing[1]});
                if (crossing.size() != 4) continue;
                const int joined = (bits >> j++) & 1;
                for (int q = 0; q < kCorners; ++q) {
                    if (coord(q, f / 2) != f % 2 || ((c >> q) & 1) == joined) continue;
                    std::vector<int> own;
                    for (int e : crossing) {
                        if (kEdgeCorners[e][0] == q || kEdgeCorners[e][1] == q) own.push_back(e);
                    }
                    expected.insert({own[0], own[1]});
                }
            }
            for (int v = 0; v < r.variantCount; ++v) {
                const ExactVariant& var = table.variants[r.firstVariant + v];
                ++variants;
                std::map<std::pair<int, int>, int> directed;
                std::set<int> vertices;
                for (int t = 0; t < var.triangleCount; ++t) {
                    for (int s = 0; s < 3; ++s) {
                        const int a = var.triangles[3 * t + s],
                                  b = var.triangles[3 * t + (s + 1) % 3];
                        ++directed[{a, b}];
                        vertices.insert(a);
                    }
                }
                std::set<std::pair<int, int>> boundary;
                for (const auto& [d, count] : directed) {
                    ASSERT_EQ(count, 1) << "case " << c << ": a directed edge twice";
                    if (directed.count({d.second, d.first})) {
                        // Inside the patch: never between two crossings of one face, where
                        // the neighbour across could draw it too (an edge of four triangles).
                        if (d.first < kEdges && d.second < kEdges) {
                            for (int axis = 0; axis < 3; ++axis) {
                                for (int side = 0; side < 2; ++side) {
                                    EXPECT_FALSE(edgeOnFace(d.first, axis, side) &&
                                                 edgeOnFace(d.second, axis, side))
                                        << "case " << c << " edge " << d.first << "-" << d.second;
                                }
                            }
                        }
                    } else {
                        boundary.insert({std::min(d.first, d.second), std::max(d.first, d.second)});
                    }
                }
                EXPECT_EQ(boundary, expected) << "case " << c << " faces " << bits;
                int signChanges = 0;
                for (int e = 0; e < kEdges; ++e) {
                    const auto& ends = kEdgeCorners[e];
                    const bool change = ((c >> ends[0]) & 1) != ((c >> ends[1]) & 1);
                    signChanges += change;
                    EXPECT_EQ(change, vertices.count(e) == 1) << "case " << c << " edge " << e;
                }
                // Vertices inside the cube: each used, each the mean of crossings.
                for (int inside = 0; inside < var.centreCount; ++inside) {
                    EXPECT_EQ(vertices.count(kCentreVertex + inside), 1u) << "case " << c;
                    EXPECT_NE(var.centreEdges[inside], 0) << "case " << c;
                    for (int e = 0; e < kEdges; ++e) {
                        if ((var.centreEdges[inside] >> e) & 1) {
                            EXPECT_EQ(vertices.count(e), 1u);
                        }
                    }
                }
                EXPECT_EQ(vertices.size(), static_cast<std::size_t>(signChanges + var.centreCount));
                // Components: one disc per loop, one tube (Euler characteristic 0) per pair.
                const Topology topo = topologyOf(var);
                const int tubes = std::popcount(static_cast<unsigned>(var.tubes));
                EXPECT_EQ(static_cast<int>(topo.components.size()), r.loopCount - tubes);
                for (const auto& [edges, chi] : topo.components) EXPECT_TRUE(chi == 1 || chi == 0);
            }
        }
    }
    EXPECT_GT(variants, 256);
}

TEST(MarchingCubesExact, TopologyOfEachCubeIsThatOfTheTrilinearInterpolant) {
    // Random corner values for every case that decides, and the surface of the chosen variant
    // compared with the resampled interpolant's: its components (which crossing edges each
    // holds, and its Euler characteristic) and its face curves (which crossings they join, in
    // which direction). Of 4,000 draws per case (magnitudes uniform, or cubed to reach the
    // rarer configurations), the first three of each configuration the table tells apart (face
    // decisions and tubes) are compared, so that every configuration the draws reach is. Values
    // too near a tie for the resampling are left out, and counted.
    std::mt19937 rng(2212);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    const ExactTable& table = exactTable();
    std::map<std::pair<int, int>, int> comparedOf;  // (resolution, tubes): cubes compared
    std::set<std::pair<int, int>> reached;
    int compared = 0, unresolved = 0, tubes = 0, centres = 0;
    for (int c = 0; c < 256; ++c) {
        if (!table.cases[c].decides) continue;
        for (int draw = 0; draw < 4000; ++draw) {
            std::array<double, kCorners> d;
            for (int q = 0; q < kCorners; ++q) {
                double m = unit(rng);
                if (draw % 2) m = m * m * m;
                d[q] = ((c >> q) & 1 ? 1.0 : -1.0) * (0.005 + m);
            }
            const int res = table.cases[c].firstResolution + decideFaces(c, d);
            const ExactVariant& v = exactVariant(c, d);
            const std::pair<int, int> key(res, v.tubes);
            reached.insert(key);
            if (comparedOf[key] >= 3) continue;
            // Near a tie (a face or interior saddle within reach of the isovalue) the
            // resampling errs, at both resolutions alike. The topology changes only where the
            // isovalue passes such a value, so values whose resampled topology changes when
            // the isovalue moves by kShift either way are left out.
            constexpr double kShift = 2e-3;
            std::array<double, kCorners> below = d, above = d;
            for (int q = 0; q < kCorners; ++q) {
                below[q] += kShift;
                above[q] -= kShift;
            }
            const Topology fine = resampled(d, 41);
            if (!(resampled(below, 24) == fine) || !(resampled(above, 24) == fine)) {
                ++unresolved;
                continue;
            }
            const Topology ours = topologyOf(v);
            ++comparedOf[key];
            ++compared;
            tubes += v.tubes != 0;
            centres += v.centreCount != 0;
            std::string values;
            for (double x : d) values += std::to_string(x) + " ";
            EXPECT_TRUE(ours == fine)
                << "case " << c << " values " << values << "\n ours: " << describe(ours)
                << "\n interpolant: " << describe(fine);
        }
    }
    std::cout << compared << " cubes compared (" << tubes << " with tubes, " << centres
              << " with vertices inside), " << unresolved << " left out; " << comparedOf.size()
              << " of the " << reached.size() << " configurations reached compared, of "
              << table.variants.size() << " in the table\n";
    EXPECT_GE(comparedOf.size() * 100, reached.size() * 97);
}

TEST(MarchingCubesExact, EachCubeOfARandomFieldsMeshHasTheInterpolantsTopology) {
    // Through the extractor: a random field (a level set of 13^3 samples, so 12^3 cubes over
    // eight leaves), its mesh split back into cubes by where each triangle lies (its
    // centroid: no triangle lies in a cube face), and each cube's part compared with the
    // resampled interpolant of that cube's eight values, as above. A vertex belongs to a cube
    // edge when two of its coordinates are on the cube's lattice lines, else it is inside.
    openvdb::initialize();
    std::mt19937 rng(99);
    std::uniform_real_distribution<float> value(-1.0f, 1.0f);
    constexpr int kSamples = 13;
    int compared = 0, unresolved = 0, decided = 0;
    {
        const int run = 0;
        auto grid = openvdb::FloatGrid::create(1.0f);
        grid->setGridClass(openvdb::GRID_LEVEL_SET);
        for (int x = 0; x < kSamples; ++x)
            for (int y = 0; y < kSamples; ++y)
                for (int z = 0; z < kSamples; ++z)
                    grid->tree().setValueOn(openvdb::Coord(x, y, z), value(rng));
        MarchingCubesSettings settings;
        settings.origin = vdbrecon::Vec3d{0.0, 0.0, 0.0};
        const TriangleMesh m = extractSurface(*grid, settings);
        std::map<std::array<int, 3>, std::vector<std::array<std::uint32_t, 3>>> byCube;
        for (const auto& t : m.triangles) {
            std::array<int, 3> cube;
            for (int a = 0; a < 3; ++a) {
                const double c =
                    (double(m.positions[t[0]][a]) + m.positions[t[1]][a] + m.positions[t[2]][a]) /
                    3.0;
                cube[a] = static_cast<int>(std::floor(c));
            }
            byCube[cube].push_back(t);
        }
        const auto acc = grid->getConstAccessor();
        for (const auto& [cube, tris] : byCube) {
            std::array<double, kCorners> d;
            int caseIndex = 0;
            for (int q = 0; q < kCorners; ++q) {
                d[q] = acc.getValue(openvdb::Coord(cube[0] + coord(q, 0), cube[1] + coord(q, 1),
                                                   cube[2] + coord(q, 2)));
                caseIndex |= (d[q] >= 0.0) << q;
            }
            // Local vertex numbers: a cube edge's own index, inside vertices from 12 on.
            std::map<std::uint32_t, int> local;
            std::array<int, kEdges> marked;
            marked.fill(-1);
            int inside = kEdges;
            std::vector<std::array<int, 3>> triangles;
            for (const auto& t : tris) {
                std::array<int, 3> lt;
                for (int k = 0; k < 3; ++k) {
                    auto it = local.find(t[k]);
                    if (it == local.end()) {
                        int id = -1;
                        std::array<int, 3> lattice{};
                        int onLines = 0, along = -1;
                        for (int a = 0; a < 3; ++a) {
                            const double u = m.positions[t[k]][a] - cube[a];
                            if (std::abs(u) < 1e-5 || std::abs(u - 1.0) < 1e-5) {
                                lattice[a] = std::abs(u) < 1e-5 ? 0 : 1;
                                ++onLines;
                            } else {
                                along = a;
                            }
                        }
                        if (onLines == 2) {
                            int lower = 0;
                            for (int a = 0; a < 3; ++a) {
                                if (a != along) lower |= lattice[a] << a;
                            }
                            for (int e = 0; e < kEdges; ++e) {
                                if (e / 4 == along && kEdgeCorners[e][0] == lower) id = e;
                            }
                            marked[id] = id;
                        } else {
                            id = inside++;
                        }
                        it = local.emplace(t[k], id).first;
                    }
                    lt[k] = it->second;
                }
                triangles.push_back(lt);
            }
            decided += exactTable().cases[caseIndex].decides;
            std::array<double, kCorners> below = d, above = d;
            for (int q = 0; q < kCorners; ++q) {
                below[q] += 2e-3;
                above[q] -= 2e-3;
            }
            const Topology fine = resampled(d, 41);
            if (!(resampled(below, 24) == fine) || !(resampled(above, 24) == fine)) {
                ++unresolved;
                continue;
            }
            ++compared;
            const Topology ours = topologyOf(inside, triangles, marked);
            EXPECT_TRUE(ours == fine)
                << "run " << run << " cube " << cube[0] << " " << cube[1] << " " << cube[2]
                << "\n ours: " << describe(ours) << "\n interpolant: " << describe(fine);
        }
    }
    std::cout << compared << " cubes compared (" << decided << " whose case decides), "
              << unresolved << " left out\n";
    EXPECT_GT(decided, 600);
}
