// Generation of the marching cubes tables: the 256-case table from base patterns, rotations,
// complement and the face rule that makes neighbouring cubes agree, and the exact table of
// face decisions, loops and their discs and tubes (see MarchingCubesTable.h).
#include "vdbrecon/mesh/MarchingCubesTable.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <span>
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

// The crossing edges lying on face (axis, side), in edge order.
std::vector<int> crossingsOnFace(int labels, int axis, int side) {
    std::vector<int> crossing;
    for (int e = 0; e < kEdges; ++e) {
        const auto& ec = kEdgeCorners[e];
        if (edgeOnFace(e, axis, side) && ((labels >> ec[0]) & 1) != ((labels >> ec[1]) & 1)) {
            crossing.push_back(e);
        }
    }
    return crossing;
}

// The face curves of one labelling as a successor per crossing edge. On an ambiguous face
// (four crossings) whose bit is set in @p joined (bit 2 * axis + side), the label-1 corners
// join across the face and each label-0 corner is cut off; otherwise each label-1 corner is
// cut off. Curves are oriented so that, seen from outside the cube, (normal x direction)
// points to the label-1 side.
std::array<int, kEdges> faceCurves(int labels, int joined) {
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
            // A segment between crossing edges e0 and e1, with label-1 corner c on its
            // label-1 side.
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
            const std::vector<int> crossing = crossingsOnFace(labels, axis, side);
            if (crossing.size() == 2) {
                const int one = *std::find_if(faceCorners.begin(), faceCorners.end(),
                                              [&](int c) { return label(c) == 1; });
                addSegment(crossing[0], crossing[1], one);
            } else if (crossing.size() == 4) {
                // Ambiguous face: the corners of the label not joined across it are cut off
                // one by one, by the curve joining the crossings on their own face edges.
                const int cutLabel = (joined >> (2 * axis + side)) & 1 ? 0 : 1;
                for (int c : faceCorners) {
                    if (label(c) != cutLabel) continue;
                    std::vector<int> own;
                    for (int e : crossing) {
                        if (kEdgeCorners[e][0] == c || kEdgeCorners[e][1] == c) own.push_back(e);
                    }
                    // The label-1 side: c itself, or a neighbour of c on the face.
                    int one = c;
                    if (cutLabel == 0) one = kEdgeCorners[own[0]][0] ^ kEdgeCorners[own[0]][1] ^ c;
                    addSegment(own[0], own[1], one);
                }
            }
        }
    }
    return next;
}

// The face curves chained into closed loops, each in its direction.
std::vector<std::vector<int>> chainLoops(const std::array<int, kEdges>& next) {
    std::vector<std::vector<int>> loops;
    std::array<bool, kEdges> visited{};
    for (int start = 0; start < kEdges; ++start) {
        if (next[start] < 0 || visited[start]) continue;
        std::vector<int> loop;
        for (int e = start; !visited[e]; e = next[e]) {
            visited[e] = true;
            loop.push_back(e);
            if (next[e] < 0) throw std::logic_error("open face curve");
        }
        loops.push_back(std::move(loop));
    }
    return loops;
}

// Triangles (edge indices) of one labelling by the face rule: each loop fanned.
std::vector<std::uint8_t> triangulate(int labels) {
    std::vector<std::uint8_t> triangles;
    for (const std::vector<int>& loop : chainLoops(faceCurves(labels, 0))) {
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

constexpr double kNone = std::numeric_limits<double>::infinity();

// Whether two crossing edges lie on one face of the cube: a triangle edge between their
// vertices that is not a face curve would lie in that face, where the neighbouring cube could
// draw the same edge (a non-manifold edge), so the exact triangulations avoid such edges.
bool shareFace(int a, int b) {
    for (int axis = 0; axis < 3; ++axis) {
        for (int side = 0; side < 2; ++side) {
            if (edgeOnFace(a, axis, side) && edgeOnFace(b, axis, side)) return true;
        }
    }
    return false;
}

// Cost of a triangle edge between the vertices of crossing edges a and b that is not a face
// curve. An edge between two crossings of one face would lie in that face, where the cube on
// its other side could draw it too (an edge of four triangles): none is drawn.
double linkCostOf(int a, int b) {
    if (shareFace(a, b)) return kNone;
    const P3 p = edgeMidpoint(a), q = edgeMidpoint(b);
    return std::sqrt((p.x - q.x) * (p.x - q.x) + (p.y - q.y) * (p.y - q.y) +
                     (p.z - q.z) * (p.z - q.z));
}

double linkCost(int a, int b) {
    // The searches below ask for these millions of times: a table of the 144.
    static const std::array<double, kEdges* kEdges> kCost = [] {
        std::array<double, kEdges * kEdges> cost{};
        for (int i = 0; i < kEdges; ++i) {
            for (int j = 0; j < kEdges; ++j) cost[i * kEdges + j] = linkCostOf(i, j);
        }
        return cost;
    }();
    if (a >= kEdges || b >= kEdges) return 0.0;
    return kCost[static_cast<std::size_t>(a * kEdges + b)];
}

std::uint8_t u8(int v) {
    return static_cast<std::uint8_t>(v);
}

// A disc bounded by @p loop: the triangulation of the polygon with the least total length of
// diagonals (between edge midpoints), none in a face; or, where there is none (a loop of nine
// around three corners, base pattern 7 with two faces joining its label-1 corners), a fan
// around a vertex inside the cube @p centre (a vertex id) when it is not -1. Triangles follow the
// loop's direction.
bool discTriangles(const std::vector<int>& loop, int centre, std::vector<std::uint8_t>& out) {
    const int n = static_cast<int>(loop.size());
    std::vector<double> cost(n * n, 0.0);
    std::vector<int> split(n * n, -1);
    auto chord = [&](int i, int j) {
        if (j == i + 1 || (i == 0 && j == n - 1)) return 0.0;  // a face curve
        return linkCost(loop[i], loop[j]);
    };
    for (int len = 2; len < n; ++len) {
        for (int i = 0; i + len < n; ++i) {
            const int j = i + len;
            const double c = chord(i, j);
            double best = kNone;
            for (int k = i + 1; k < j; ++k) {
                const double total = cost[i * n + k] + cost[k * n + j];
                if (total < best) {
                    best = total;
                    split[i * n + j] = k;
                }
            }
            cost[i * n + j] = best + c;
        }
    }
    if (!(cost[n - 1] < kNone)) {
        if (centre < 0) return false;
        for (int i = 0; i < n; ++i)
            out.insert(out.end(), {u8(loop[i]), u8(loop[(i + 1) % n]), u8(centre)});
        return true;
    }
    std::vector<std::pair<int, int>> stack = {{0, n - 1}};
    while (!stack.empty()) {
        const auto [i, j] = stack.back();
        stack.pop_back();
        if (j - i < 2) continue;
        const int k = split[i * n + j];
        out.insert(out.end(), {u8(loop[i]), u8(loop[k]), u8(loop[j])});
        stack.push_back({i, k});
        stack.push_back({k, j});
    }
    return true;
}

// A tube between loops a and b, both oriented as the boundary of the tube (label-1 side to
// the left seen from it): a strip of triangles walking a forward and b backward from a bridge
// (a_0, b_0) back to it. A walk is a monotone path from (0, 0) to (n, m) over states (p, q),
// the strip edge (a_p, b_q); states equal modulo (n, m) are one edge, which the strip must not
// use twice. A step of the walk may go through a vertex inside the cube, c: from (p, q) to
// (p', q'), with triangles (b_q, a_p, c), a_p .. a_p' and b_q .. b_q' fanned around c, and
// (a_p', b_q', c), so that c's neighbours form one cycle; each such step has a vertex of its
// own. The walk of least total length of its strip edges wins, each vertex inside costing
// more than any walk with one fewer.
class TubeSearch {
public:
    TubeSearch(const std::vector<int>& a, const std::vector<int>& b, int centres, int firstCentre)
        : mA(a),
          mB(b),
          mN(static_cast<int>(a.size())),
          mM(static_cast<int>(b.size())),
          mCentres(centres),
          mFirstCentre(firstCentre) {}

    /// Appends the triangles; the vertices inside are firstCentre, firstCentre + 1, ..., and
    /// centreLinks gets, for each, the loop vertices around it.
    bool run(std::vector<std::uint8_t>& out, std::vector<std::uint16_t>& centreLinks) {
        for (mI0 = 0; mI0 < mN; ++mI0) {
            for (mJ0 = 0; mJ0 < mM; ++mJ0) {
                const double bridge = link(0, 0);
                if (!(bridge < kNone)) continue;
                mSeen.fill(false);
                mSeen[0] = true;
                walk(0, 0, bridge);
            }
        }
        if (!(mBest < kNone)) return false;
        out.insert(out.end(), mBestTriangles.begin(), mBestTriangles.end());
        centreLinks.insert(centreLinks.end(), mBestLinks.begin(), mBestLinks.end());
        return true;
    }

private:
    static constexpr double kThroughCentre = 100.0;

    int av(int p) const { return mA[(mI0 + p) % mN]; }
    int bv(int q) const { return mB[((mJ0 - q) % mM + mM) % mM]; }
    double link(int p, int q) const { return linkCost(av(p), bv(q)); }

    // Into state (p1, q1) with the triangles of the step; depth first.
    void step(int p1, int q1, std::span<const int> triangles, std::uint16_t centreLink,
              double cost) {
        const double c = link(p1, q1);
        if (!(c < kNone)) return;
        const bool end = p1 == mN && q1 == mM;
        const int key = (p1 % mN) * mM + q1 % mM;
        if (!end && mSeen[key]) return;
        const std::size_t size = mTriangles.size();
        for (int v : triangles) mTriangles.push_back(u8(v));
        if (centreLink) mLinks.push_back(centreLink);
        if (!end) mSeen[key] = true;
        walk(p1, q1, cost + c);
        if (!end) mSeen[key] = false;
        if (centreLink) mLinks.pop_back();
        mTriangles.resize(size);
    }

    void walk(int p, int q, double cost) {
        if (!(cost < mBest)) return;
        if (p == mN && q == mM) {
            mBest = cost;
            mBestTriangles = mTriangles;
            mBestLinks = mLinks;
            return;
        }
        if (p < mN) {
            const std::array<int, 3> tri = {av(p), av(p + 1), bv(q)};
            step(p + 1, q, tri, 0, cost);
        }
        if (q < mM) {
            const std::array<int, 3> tri = {av(p), bv(q + 1), bv(q)};
            step(p, q + 1, tri, 0, cost);
        }
        if (static_cast<int>(mLinks.size()) >= mCentres) return;
        const int c = mFirstCentre + static_cast<int>(mLinks.size());
        for (int dp = 0; dp < mN && p + dp <= mN; ++dp) {
            for (int dq = 0; dq < mM && q + dq <= mM; ++dq) {
                if (dp + dq < 2) continue;
                // 2 + dp + dq triangles, dp < n and dq < m, both at most 12.
                std::array<int, 3 * (2 + 2 * kEdges)> tris;
                std::size_t size = 0;
                auto add = [&](int u, int v, int w) {
                    tris[size++] = u;
                    tris[size++] = v;
                    tris[size++] = w;
                };
                add(bv(q), av(p), c);
                std::uint16_t around = static_cast<std::uint16_t>((1u << av(p)) | (1u << bv(q)));
                for (int k = p; k < p + dp; ++k) {
                    add(av(k), av(k + 1), c);
                    around |= static_cast<std::uint16_t>(1u << av(k + 1));
                }
                for (int k = q; k < q + dq; ++k) {
                    add(c, bv(k + 1), bv(k));
                    around |= static_cast<std::uint16_t>(1u << bv(k + 1));
                }
                add(av(p + dp), bv(q + dq), c);
                step(p + dp, q + dq, std::span<const int>(tris.data(), size), around,
                     cost + kThroughCentre);
            }
        }
    }

    const std::vector<int>& mA;
    const std::vector<int>& mB;
    int mN, mM;
    int mCentres, mFirstCentre;
    int mI0 = 0, mJ0 = 0;
    std::array<bool, kEdges * kEdges> mSeen{};
    std::vector<std::uint8_t> mTriangles, mBestTriangles;
    std::vector<std::uint16_t> mLinks, mBestLinks;
    double mBest = kNone;
};

int findClass(std::array<std::uint8_t, kCorners>& parent, int c) {
    while (parent[c] != c) c = parent[c] = parent[parent[c]];
    return c;
}

void joinClasses(std::array<std::uint8_t, kCorners>& parent, int a, int b) {
    a = findClass(parent, a);
    b = findClass(parent, b);
    if (a != b) parent[std::max(a, b)] = static_cast<std::uint8_t>(std::min(a, b));
}

// The corners of face f, in the order (u, v) = (0,0), (1,0), (0,1), (1,1) over its other two
// axes: diagonals are [0], [3] and [1], [2].
std::array<int, 4> faceCorners(int f) {
    const int axis = f / 2, side = f % 2;
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    std::array<int, 4> out{};
    for (int k = 0; k < 4; ++k) {
        out[k] = (side << axis) | ((k & 1) << u) | (((k >> 1) & 1) << v);
    }
    return out;
}

// Every way of joining loops into pairs (each loop in at most one), as loopPairBit masks.
void matchings(int loops, int first, int used, int mask, std::vector<int>& out) {
    while (first < loops && ((used >> first) & 1)) ++first;
    if (first >= loops) {
        out.push_back(mask);
        return;
    }
    matchings(loops, first + 1, used | (1 << first), mask, out);
    for (int j = first + 1; j < loops; ++j) {
        if ((used >> j) & 1) continue;
        matchings(loops, first + 1, used | (1 << first) | (1 << j),
                  mask | (1 << loopPairBit(first, j)), out);
    }
}

ExactTable buildExactTable() {
    ExactTable table;
    for (int c = 0; c < 256; ++c) {
        ExactCase& ec = table.cases[c];
        for (int f = 0; f < kFaces; ++f) {
            if (crossingsOnFace(c, f / 2, f % 2).size() == 4) ec.ambiguousFaces |= 1 << f;
        }
        ec.firstResolution = static_cast<std::uint16_t>(table.resolutions.size());
        const int k = std::popcount(static_cast<unsigned>(ec.ambiguousFaces));
        for (int bits = 0; bits < (1 << k); ++bits) {
            // Spread the decision bits onto the ambiguous faces.
            int joined = 0;
            for (int f = 0, j = 0; f < kFaces; ++f) {
                if ((ec.ambiguousFaces >> f) & 1) joined |= ((bits >> j++) & 1) << f;
            }
            const std::vector<std::vector<int>> loops = chainLoops(faceCurves(c, joined));
            if (loops.size() > kMaxLoops) throw std::logic_error("more loops than kMaxLoops");
            FaceResolution r;
            r.loopCount = static_cast<std::uint8_t>(loops.size());
            int at = 0;
            for (std::size_t l = 0; l < loops.size(); ++l) {
                const auto& e = kEdgeCorners[loops[l][0]];
                const bool firstIsOne = (c >> e[0]) & 1;
                r.oneCorner[l] = firstIsOne ? e[0] : e[1];
                r.zeroCorner[l] = firstIsOne ? e[1] : e[0];
                r.loopSize[l] = static_cast<std::uint8_t>(loops[l].size());
                for (int v : loops[l]) r.loopEdges[at++] = static_cast<std::uint8_t>(v);
            }
            // Corners joined on the boundary: by cube edges of one label, and across each
            // ambiguous face by the diagonal its decision joins.
            std::array<std::uint8_t, kCorners> parent;
            for (int q = 0; q < kCorners; ++q) parent[q] = static_cast<std::uint8_t>(q);
            for (int e = 0; e < kEdges; ++e) {
                const auto& ends = kEdgeCorners[e];
                if (((c >> ends[0]) & 1) == ((c >> ends[1]) & 1))
                    joinClasses(parent, ends[0], ends[1]);
            }
            for (int f = 0; f < kFaces; ++f) {
                if (!((ec.ambiguousFaces >> f) & 1)) continue;
                const std::array<int, 4> fc = faceCorners(f);
                const int want = (joined >> f) & 1;
                if (((c >> fc[0]) & 1) == want) {
                    joinClasses(parent, fc[0], fc[3]);
                } else {
                    joinClasses(parent, fc[1], fc[2]);
                }
            }
            for (int q = 0; q < kCorners; ++q) {
                r.boundaryClass[q] = static_cast<std::uint8_t>(findClass(parent, q));
            }
            r.firstVariant = static_cast<std::uint16_t>(table.variants.size());
            std::vector<int> masks;
            matchings(static_cast<int>(loops.size()), 0, 0, 0, masks);
            for (int mask : masks) {
                // Tubes first, then discs; vertices inside the cube only where a component
                // cannot do without, as few as will do, kMaxCentres in all.
                std::vector<std::uint8_t> triangles;
                std::vector<std::uint16_t> links;
                bool ok = true;
                std::vector<bool> inTube(loops.size(), false);
                for (int i = 0; i < r.loopCount && ok; ++i) {
                    for (int j = i + 1; j < r.loopCount && ok; ++j) {
                        if (!((mask >> loopPairBit(i, j)) & 1)) continue;
                        inTube[i] = inTube[j] = true;
                        ok = false;
                        for (int centres = 0;
                             !ok && centres + static_cast<int>(links.size()) <= kMaxCentres;
                             ++centres) {
                            ok = TubeSearch(loops[i], loops[j], centres,
                                            kCentreVertex + static_cast<int>(links.size()))
                                     .run(triangles, links);
                        }
                    }
                }
                for (int i = 0; i < r.loopCount && ok; ++i) {
                    if (inTube[i]) continue;
                    if (discTriangles(loops[i], -1, triangles)) continue;
                    ok = static_cast<int>(links.size()) < kMaxCentres &&
                         discTriangles(loops[i], kCentreVertex + static_cast<int>(links.size()),
                                       triangles);
                    std::uint16_t around = 0;
                    for (int e : loops[i]) around |= static_cast<std::uint16_t>(1u << e);
                    links.push_back(around);
                }
                if (!ok) {
                    if (mask == 0) throw std::logic_error("a loop without a disc");
                    continue;
                }
                if (triangles.size() > 3 * kMaxExactTriangles) {
                    throw std::logic_error("kMaxExactTriangles too small");
                }
                ExactVariant v;
                v.tubes = static_cast<std::uint8_t>(mask);
                v.centreCount = static_cast<std::uint8_t>(links.size());
                std::copy(links.begin(), links.end(), v.centreEdges.begin());
                v.triangleCount = static_cast<std::uint8_t>(triangles.size() / 3);
                std::copy(triangles.begin(), triangles.end(), v.triangles.begin());
                table.variants.push_back(v);
                ++r.variantCount;
            }
            table.resolutions.push_back(r);
            ec.decides = ec.decides || k > 0 || r.loopCount > 1;
        }
    }
    return table;
}

// Values of the slice at height t across z of vertical edge k (bottom corner k, 0 .. 3):
// exact at t = 0 and t = 1, the cube's bottom and top faces.
double sliceValue(const std::array<double, kCorners>& d, int k, double t) {
    return (1.0 - t) * d[k] + t * d[k + 4];
}

// Whether, in some slice across z, vertical edges x and y (diagonal in the slice) both have
// label @p one while the other two, u and w, have the other, and the slice's bilinear saddle
// joins x and y: the interior connection between them. The saddle joins label-1 corners when
// s_x s_y >= s_u s_w, label-0 corners when s_x s_y > s_u s_w (the tie rule of decideFaces()).
// q(t) = s_x s_y - s_u s_w is quadratic in t, so its largest value on the interval where the
// labels hold is at an end or at its vertex; the labels are checked again at each of those.
bool joinedInSlice(const std::array<double, kCorners>& d, int x, int y, int u, int w, bool one) {
    double lo = 0.0, hi = 1.0;
    for (int k : {x, y, u, w}) {
        const bool want = (k == x || k == y) == one;  // label 1 wanted at k
        const bool at0 = (d[k] >= 0.0) == want, at1 = (d[k + 4] >= 0.0) == want;
        if (!at0 && !at1) return false;
        if (at0 && at1) continue;
        const double root = d[k] / (d[k] - d[k + 4]);
        if (at0) {
            hi = std::min(hi, root);
        } else {
            lo = std::max(lo, root);
        }
    }
    if (lo > hi) return false;
    const double bx = d[x + 4] - d[x], by = d[y + 4] - d[y], bu = d[u + 4] - d[u],
                 bw = d[w + 4] - d[w];
    const double a2 = bx * by - bu * bw;
    const double a1 = d[x] * by + d[y] * bx - d[u] * bw - d[w] * bu;
    double candidates[4] = {lo, hi, 0.5 * (lo + hi), 0.5 * (lo + hi)};
    if (a2 < 0.0) candidates[3] = std::clamp(-a1 / (2.0 * a2), lo, hi);
    for (double t : candidates) {
        const double sx = sliceValue(d, x, t), sy = sliceValue(d, y, t);
        const double su = sliceValue(d, u, t), sw = sliceValue(d, w, t);
        if ((sx >= 0.0) != one || (sy >= 0.0) != one || (su >= 0.0) == one || (sw >= 0.0) == one) {
            continue;
        }
        const double q = sx * sy - su * sw;
        if (one ? q >= 0.0 : q > 0.0) return true;
    }
    return false;
}

}  // namespace

const ExactTable& exactTable() {
    static const ExactTable table = buildExactTable();
    return table;
}

int decideFaces(int caseIndex, const std::array<double, kCorners>& d) {
    const ExactCase& ec = exactTable().cases[caseIndex];
    int bits = 0;
    for (int f = 0, j = 0; f < kFaces; ++f) {
        if (!((ec.ambiguousFaces >> f) & 1)) continue;
        const std::array<int, 4> fc = faceCorners(f);
        // The label-1 diagonal is [0], [3] or [1], [2]; its product against the other's.
        const bool diagonal03 = d[fc[0]] >= 0.0;
        const double one = diagonal03 ? d[fc[0]] * d[fc[3]] : d[fc[1]] * d[fc[2]];
        const double zero = diagonal03 ? d[fc[1]] * d[fc[2]] : d[fc[0]] * d[fc[3]];
        bits |= (one >= zero ? 1 : 0) << j++;
    }
    return bits;
}

int decideTubes(const FaceResolution& r, const std::array<double, kCorners>& d) {
    if (r.loopCount < 2) return 0;
    std::array<std::uint8_t, kCorners> parent = r.boundaryClass;
    // Slice corners 0 .. 3 are the vertical edges at bottom corners 0 .. 3; the diagonals of
    // a slice are (0, 3) and (1, 2).
    for (const auto& [x, y, u, w] :
         {std::array<int, 4>{0, 3, 1, 2}, std::array<int, 4>{1, 2, 0, 3}}) {
        for (const bool one : {true, false}) {
            if (!joinedInSlice(d, x, y, u, w, one)) continue;
            // Join the corners of label `one` at both ends of both edges.
            int first = -1;
            for (int k : {x, x + 4, y, y + 4}) {
                if ((d[k] >= 0.0) != one) continue;
                if (first < 0) {
                    first = k;
                } else {
                    joinClasses(parent, first, k);
                }
            }
        }
    }
    int tubes = 0;
    for (int i = 0; i < r.loopCount; ++i) {
        for (int j = i + 1; j < r.loopCount; ++j) {
            if (findClass(parent, r.oneCorner[i]) == findClass(parent, r.oneCorner[j]) &&
                findClass(parent, r.zeroCorner[i]) == findClass(parent, r.zeroCorner[j])) {
                tubes |= 1 << loopPairBit(i, j);
            }
        }
    }
    return tubes;
}

const ExactVariant& exactVariant(int caseIndex, const std::array<double, kCorners>& d) {
    const ExactTable& table = exactTable();
    const FaceResolution& r =
        table.resolutions[table.cases[caseIndex].firstResolution + decideFaces(caseIndex, d)];
    const ExactVariant* first = &table.variants[r.firstVariant];
    if (r.variantCount == 1) return *first;
    const int tubes = decideTubes(r, d);
    for (int v = 0; v < r.variantCount; ++v) {
        if (first[v].tubes == tubes) return first[v];
    }
    // Joins that no pairing of loops makes (rounding at a near tie): discs.
    return *first;
}

const Rotations& cubeRotations() {
    static const Rotations rotations = makeRotations();
    return rotations;
}

const std::array<CubeCase, 256>& cubeCases() {
    static const std::array<CubeCase, 256> table = buildTable();
    return table;
}

}  // namespace vdbrecon::mc
