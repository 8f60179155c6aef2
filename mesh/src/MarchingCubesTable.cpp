// Generation of the marching cubes table: base patterns, rotations, complement, and the
// face rule that makes neighbouring cubes agree (see MarchingCubesTable.h).
#include "vdbrecon/mesh/MarchingCubesTable.h"

#include <algorithm>
#include <stdexcept>
#include <vector>

namespace vdbrecon::mc {

namespace {

using Rotations = std::array<std::array<std::uint8_t, kCorners>, 24>;

int cornerCoord(int corner, int axis) {
    return (corner >> axis) & 1;
}

Rotations makeRotations() {
    // The proper rotations are the signed axis permutations with determinant +1, acting on
    // corner coordinates about the cube centre.
    Rotations rotations{};
    int count = 0;
    const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    const int parity[6] = {1, -1, -1, 1, 1, -1};
    for (int p = 0; p < 6; ++p) {
        for (int signs = 0; signs < 8; ++signs) {
            int det = parity[p];
            for (int a = 0; a < 3; ++a) det *= (signs >> a) & 1 ? -1 : 1;
            if (det != 1) continue;
            for (int c = 0; c < kCorners; ++c) {
                int image = 0;
                for (int a = 0; a < 3; ++a) {
                    // New coordinate a is old coordinate perms[p][a], mirrored when negative.
                    int v = cornerCoord(c, perms[p][a]);
                    if ((signs >> a) & 1) v = 1 - v;
                    image |= v << a;
                }
                rotations[count][c] = static_cast<std::uint8_t>(image);
            }
            ++count;
        }
    }
    if (count != 24) throw std::logic_error("cube rotation count");
    return rotations;
}

int applyToCase(const std::array<std::uint8_t, kCorners>& rotation, int caseIndex) {
    int out = 0;
    for (int c = 0; c < kCorners; ++c) {
        if ((caseIndex >> c) & 1) out |= 1 << rotation[c];
    }
    return out;
}

int edgeBetween(int a, int b) {
    for (int e = 0; e < kEdges; ++e) {
        const auto& ec = kEdgeCorners[e];
        if ((ec[0] == a && ec[1] == b) || (ec[0] == b && ec[1] == a)) return e;
    }
    throw std::logic_error("corners not joined by an edge");
}

struct P3 {
    double x, y, z;
};
P3 edgeMidpoint(int e) {
    const auto& ec = kEdgeCorners[e];
    return {0.5 * (cornerCoord(ec[0], 0) + cornerCoord(ec[1], 0)),
            0.5 * (cornerCoord(ec[0], 1) + cornerCoord(ec[1], 1)),
            0.5 * (cornerCoord(ec[0], 2) + cornerCoord(ec[1], 2))};
}

bool edgeOnFace(int e, int axis, int side) {
    return cornerCoord(kEdgeCorners[e][0], axis) == side &&
           cornerCoord(kEdgeCorners[e][1], axis) == side;
}

// Whether three cube edges lie on one face of the cube.
bool onOneFace(int a, int b, int c) {
    for (int axis = 0; axis < 3; ++axis) {
        for (int side = 0; side < 2; ++side) {
            if (edgeOnFace(a, axis, side) && edgeOnFace(b, axis, side) &&
                edgeOnFace(c, axis, side)) {
                return true;
            }
        }
    }
    return false;
}

// Triangles (edge indices) of one labelling by the face rule: face curves cut off each
// label-1 corner; curves are oriented so that, seen from outside the cube, (normal x
// direction) points to the label-1 side; chained into loops and fanned.
std::vector<std::uint8_t> triangulate(int labels) {
    auto label = [&](int c) { return (labels >> c) & 1; };
    std::array<int, kEdges> next;
    next.fill(-1);
    for (int axis = 0; axis < 3; ++axis) {
        for (int side = 0; side < 2; ++side) {
            std::vector<int> faceCorners;
            for (int c = 0; c < kCorners; ++c) {
                if (cornerCoord(c, axis) == side) faceCorners.push_back(c);
            }
            const double n[3] = {axis == 0 ? (side ? 1.0 : -1.0) : 0.0,
                                 axis == 1 ? (side ? 1.0 : -1.0) : 0.0,
                                 axis == 2 ? (side ? 1.0 : -1.0) : 0.0};
            // A segment between crossing edges e0 and e1, oriented against label-1 corner c.
            auto addSegment = [&](int e0, int e1, int c) {
                const P3 m0 = edgeMidpoint(e0), m1 = edgeMidpoint(e1);
                const double d[3] = {m1.x - m0.x, m1.y - m0.y, m1.z - m0.z};
                const double nd[3] = {n[1] * d[2] - n[2] * d[1], n[2] * d[0] - n[0] * d[2],
                                      n[0] * d[1] - n[1] * d[0]};
                const double toCorner[3] = {cornerCoord(c, 0) - m0.x, cornerCoord(c, 1) - m0.y,
                                            cornerCoord(c, 2) - m0.z};
                const double s = nd[0] * toCorner[0] + nd[1] * toCorner[1] + nd[2] * toCorner[2];
                if (s > 0) {
                    next[e0] = e1;
                } else {
                    next[e1] = e0;
                }
            };
            std::vector<int> crossing;
            for (int e = 0; e < kEdges; ++e) {
                const auto& ec = kEdgeCorners[e];
                if (cornerCoord(ec[0], axis) == side && cornerCoord(ec[1], axis) == side &&
                    label(ec[0]) != label(ec[1])) {
                    crossing.push_back(e);
                }
            }
            if (crossing.size() == 2) {
                const int one = *std::find_if(faceCorners.begin(), faceCorners.end(),
                                              [&](int c) { return label(c) == 1; });
                addSegment(crossing[0], crossing[1], one);
            } else if (crossing.size() == 4) {
                // Ambiguous face: each label-1 corner is cut off by the curve joining the two
                // crossings on its own face edges.
                for (int c : faceCorners) {
                    if (label(c) != 1) continue;
                    std::vector<int> own;
                    for (int e : crossing) {
                        if (kEdgeCorners[e][0] == c || kEdgeCorners[e][1] == c) own.push_back(e);
                    }
                    addSegment(own[0], own[1], c);
                }
            }
        }
    }
    std::vector<std::uint8_t> triangles;
    std::array<bool, kEdges> visited{};
    for (int start = 0; start < kEdges; ++start) {
        if (next[start] < 0 || visited[start]) continue;
        std::vector<int> loop;
        for (int e = start; !visited[e]; e = next[e]) {
            visited[e] = true;
            loop.push_back(e);
            if (next[e] < 0) throw std::logic_error("open face curve");
        }
        // Fan from an apex such that no triangle lies in a cube face: a triangle with all
        // three corners on one face would coincide with one of the neighbouring cube's, so
        // the mesh would get a duplicated (non-manifold) triangle. Such a triangle arises
        // when a loop runs through both curves of an ambiguous face and the apex is on it.
        const std::size_t n = loop.size();
        std::size_t apex = 0;
        for (; apex < n; ++apex) {
            bool flat = false;
            for (std::size_t i = 1; i + 1 < n && !flat; ++i) {
                flat = onOneFace(loop[apex], loop[(apex + i) % n], loop[(apex + i + 1) % n]);
            }
            if (!flat) break;
        }
        if (apex == n) throw std::logic_error("no fan keeps off the cube faces");
        for (std::size_t i = 1; i + 1 < n; ++i) {
            triangles.push_back(static_cast<std::uint8_t>(loop[apex]));
            triangles.push_back(static_cast<std::uint8_t>(loop[(apex + i) % n]));
            triangles.push_back(static_cast<std::uint8_t>(loop[(apex + i + 1) % n]));
        }
    }
    return triangles;
}

std::array<CubeCase, 256> buildTable() {
    const Rotations& rotations = cubeRotations();
    // Edge images under each rotation, so base triangles can be carried to every case.
    std::array<std::array<std::uint8_t, kEdges>, 24> edgeImage{};
    for (int r = 0; r < 24; ++r) {
        for (int e = 0; e < kEdges; ++e) {
            edgeImage[r][e] = static_cast<std::uint8_t>(
                edgeBetween(rotations[r][kEdgeCorners[e][0]], rotations[r][kEdgeCorners[e][1]]));
        }
    }
    std::array<CubeCase, 256> table{};
    std::array<bool, 256> assigned{};
    for (std::size_t b = 0; b < kBasePatterns.size(); ++b) {
        for (int complemented = 0; complemented < 2; ++complemented) {
            const int labels = complemented ? 255 ^ kBasePatterns[b] : kBasePatterns[b];
            const std::vector<std::uint8_t> base = triangulate(labels);
            if (base.size() > 3 * kMaxTriangles) throw std::logic_error("kMaxTriangles too small");
            for (int r = 0; r < 24; ++r) {
                const int c = applyToCase(rotations[r], labels);
                if (assigned[c]) continue;
                assigned[c] = true;
                CubeCase& entry = table[c];
                entry.basePattern = static_cast<std::uint8_t>(b);
                entry.rotation = static_cast<std::uint8_t>(r);
                entry.complemented = complemented != 0;
                entry.triangleCount = static_cast<std::uint8_t>(base.size() / 3);
                for (std::size_t i = 0; i < base.size(); ++i)
                    entry.triangles[i] = edgeImage[r][base[i]];
                for (int e = 0; e < kEdges; ++e) {
                    const auto& ec = kEdgeCorners[e];
                    if (((c >> ec[0]) & 1) != ((c >> ec[1]) & 1)) entry.edgeMask |= 1u << e;
                }
            }
        }
    }
    if (std::find(assigned.begin(), assigned.end(), false) != assigned.end()) {
        throw std::logic_error("base patterns do not cover all 256 cases");
    }
    return table;
}

}  // namespace

const Rotations& cubeRotations() {
    static const Rotations rotations = makeRotations();
    return rotations;
}

const std::array<CubeCase, 256>& cubeCases() {
    static const std::array<CubeCase, 256> table = buildTable();
    return table;
}

}  // namespace vdbrecon::mc
