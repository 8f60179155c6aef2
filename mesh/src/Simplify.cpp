#include "vdbrecon/mesh/Simplify.h"

#include <meshoptimizer.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numeric>
#include <optional>
#include <span>
#include <tuple>
#include <vector>

#include "DisjointSets.h"
#include "TriangleGrid.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Morton.h"

namespace vdbrecon {

namespace {

using Triangle = std::array<std::uint32_t, 3>;

constexpr std::uint32_t kNone = 0xffffffffu;
constexpr std::size_t kUnknown = ~std::size_t{0};
// Rounds of simplifyParts() before the parts still failing are kept as they came (valid, not
// simplified). The parts of the first pass converge in two to four; the second pass's single
// part of a whole segment does too up to a few million triangles, but on larger meshes each
// round's new collapses fail elsewhere, and the seams of the first pass stay.
constexpr int kRounds = 12;
// The share of the error bound that meshoptimizer's own estimate (a mean of squared
// distances to the planes of the triangles merged, which the true distance exceeds several
// times over) may reach. checkError() enforces the bound; a smaller share spends less time
// on vertices frozen for it, a larger one leaves fewer triangles.
constexpr double kEstimateShare = 0.5;

// What the triangles around a vertex form.
enum LinkKind : std::uint8_t { kUnused, kHalfDisc, kDisc, kBroken };

// Each vertex's LinkKind in @p triangles (ids of @p positions). Its link (the edges opposite
// it, each directed as its triangle runs) is one directed path (a half-disc: the vertex is on
// an open border), one directed cycle (a disc), or anything else (broken): a non-manifold
// edge, a duplicate or flipped triangle, a pinched vertex or a zero-area triangle shows at one
// of its corners.
std::vector<std::uint8_t> linkKinds(const std::vector<Triangle>& triangles,
                                    std::span<const Vec3f> positions) {
    const std::size_t n = positions.size();
    std::vector<std::uint32_t> offset(n + 1, 0);
    for (const Triangle& t : triangles) {
        for (const std::uint32_t v : t) ++offset[v + 1];
    }
    std::partial_sum(offset.begin(), offset.end(), offset.begin());
    // Each corner's link edge: (next, previous) around its triangle.
    std::vector<std::pair<std::uint32_t, std::uint32_t>> link(offset[n]);
    std::vector<std::uint32_t> at(offset.begin(), offset.end() - 1);
    std::vector<std::uint8_t> kind(n, kUnused);
    for (const Triangle& t : triangles) {
        const Vec3f &a = positions[t[0]], &b = positions[t[1]], &c = positions[t[2]];
        const double ux = double(b[0]) - a[0], uy = double(b[1]) - a[1], uz = double(b[2]) - a[2];
        const double vx = double(c[0]) - a[0], vy = double(c[1]) - a[1], vz = double(c[2]) - a[2];
        const double cx = uy * vz - uz * vy, cy = uz * vx - ux * vz, cz = ux * vy - uy * vx;
        const bool flat = cx == 0.0 && cy == 0.0 && cz == 0.0;
        for (int corner = 0; corner < 3; ++corner) {
            const std::uint32_t v = t[corner];
            link[at[v]++] = {t[(corner + 1) % 3], t[(corner + 2) % 3]};
            if (flat || t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) kind[v] = kBroken;
        }
    }
    std::vector<std::pair<std::uint32_t, std::uint32_t>> edges;
    std::vector<std::uint32_t> ends;
    for (std::uint32_t v = 0; v < n; ++v) {
        if (kind[v] == kBroken || offset[v] == offset[v + 1]) continue;
        edges.assign(link.begin() + offset[v], link.begin() + offset[v + 1]);
        std::sort(edges.begin(), edges.end());
        ends.clear();
        for (const auto& e : edges) ends.push_back(e.second);
        std::sort(ends.begin(), ends.end());
        // At most one edge leaves and one enters each ring vertex, and at most one path starts.
        bool ok = std::adjacent_find(ends.begin(), ends.end()) == ends.end();
        std::size_t starts = 0, start = 0;
        for (std::size_t e = 0; e < edges.size() && ok; ++e) {
            if (e > 0 && edges[e].first == edges[e - 1].first) ok = false;
            if (!std::binary_search(ends.begin(), ends.end(), edges[e].first)) {
                ++starts;
                start = e;
            }
        }
        if (ok && starts > 1) ok = false;
        if (ok) {
            // One walk from the path's start (or anywhere on a cycle) must cover every edge.
            std::size_t e = start, steps = 0;
            const std::uint32_t first = edges[e].first;
            while (steps < edges.size()) {
                ++steps;
                const std::uint32_t next = edges[e].second;
                if (next == first) break;
                const auto it = std::lower_bound(edges.begin(), edges.end(),
                                                 std::make_pair(next, std::uint32_t{0}));
                if (it == edges.end() || it->first != next) break;
                e = static_cast<std::size_t>(it - edges.begin());
            }
            ok = steps == edges.size();
        }
        // A cycle of two edges is a pillow: two triangles on the same three corners.
        if (ok && starts == 0 && edges.size() < 3) ok = false;
        kind[v] = !ok ? kBroken : starts == 1 ? kHalfDisc : kDisc;
    }
    return kind;
}

// One piece of the mesh simplified on its own: its open borders, against the rest of the mesh
// or the mesh's own, are locked, and so are the rings of its frozen vertices, whose triangles
// it keeps as they came.
struct Part {
    std::vector<Triangle> input;        // mesh vertex ids
    std::vector<Triangle> reference;    // the surface to stay within the error of; empty: input
    std::size_t target = 0;             // triangles; 0: as few as the error allows
    std::vector<std::uint32_t> frozen;  // mesh vertex ids, ascending
    bool freezeBorder = false;          // freeze the vertices on the part's open borders too
    std::size_t segment = 0;            // which of the mesh's segments it is of
    std::vector<Triangle> output;
    std::vector<std::uint32_t> tooFar;  // vertices to freeze for the error bound
    // What the rounds of simplifyParts() share: the part's local numbering and what follows
    // from its input and reference alone, which the rounds do not change.
    struct Local {
        std::vector<std::uint32_t> global;       // mesh vertex ids, by local id
        std::vector<Triangle> input, reference;  // local ids; reference empty: input
        std::vector<Vec3f> positions;
        std::vector<std::uint8_t> border;  // on the part's open border
        std::vector<detail::D3> points;
        std::optional<detail::SparseTriangleGrid> referenceGrid;
        // The result triangles found within the error of the reference in an earlier round,
        // ascending: the reference does not change, so neither does their answer.
        std::vector<Triangle> verified;
        std::optional<detail::TriangleGrid> inputGrid;
    };
    std::shared_ptr<Local> local;
};

// A mesh-sized map from mesh vertex ids to a part's local ones, per thread: filled for one
// part and cleared after it, so that a part costs its own size, not the mesh's.
using LocalIds = tbb::enumerable_thread_specific<std::vector<std::uint32_t>>;

// A triangle's corners and, for each, a triangle of a surface within the error of it.
struct Probe {
    detail::D3 corner[3];
    std::size_t near[3];
};

// A point of withinError()'s lattice: where it is, a triangle of the surface near it, and its
// distance to that triangle, an upper bound of its distance to the surface.
struct LatticePoint {
    detail::D3 at;
    std::size_t triangle;
    double bound;
};

// withinError()'s working memory: the pieces to decide and the lattice points met, by their
// place in the triangle's lattice (i << 16 | j, of kSide steps a side).
struct ProbeScratch {
    struct Piece {
        std::array<std::uint32_t, 3> at;
        int level;
    };
    std::vector<Piece> stack;
    std::vector<LatticePoint> points;
    // Open addressing from a place to its point: place << 32 | (index + 1), 0 for none.
    std::vector<std::uint64_t> table = std::vector<std::uint64_t>(64, 0);

    static std::size_t slot(std::uint32_t place, std::size_t mask) {
        return (place * 0x9e3779b1u >> 7) & mask;
    }
    std::size_t find(std::uint32_t place) const {
        const std::size_t mask = table.size() - 1;
        for (std::size_t h = slot(place, mask);; h = (h + 1) & mask) {
            if (table[h] == 0) return kUnknown;
            if (table[h] >> 32 == place) return (table[h] & 0xffffffffu) - 1;
        }
    }
    std::size_t add(std::uint32_t place, const LatticePoint& p) {
        if (2 * (points.size() + 1) > table.size()) {
            std::vector<std::uint64_t> old(2 * table.size(), 0);
            old.swap(table);
            for (const std::uint64_t e : old) {
                if (e != 0) insert(e);
            }
        }
        points.push_back(p);
        places.push_back(place);
        insert(std::uint64_t{place} << 32 | points.size());
        return points.size() - 1;
    }
    void insert(std::uint64_t entry) {
        const std::size_t mask = table.size() - 1;
        std::size_t h = slot(static_cast<std::uint32_t>(entry >> 32), mask);
        while (table[h] != 0) h = (h + 1) & mask;
        table[h] = entry;
    }
    // Empties the slots used, not the whole table, which one large triangle may have grown.
    void clear() {
        const std::size_t mask = table.size() - 1;
        for (const std::uint32_t place : places) {
            std::size_t h = slot(place, mask);
            while (table[h] >> 32 != place) h = (h + 1) & mask;
            table[h] = 0;
        }
        places.clear();
        points.clear();
    }
    std::vector<std::uint32_t> places;
};

// Whether every point of the triangle lies within @p error of @p surface's triangles. Two
// facts decide a piece of it without looking inside:
// - the distance to one triangle is a convex function, so a triangle of the surface within
//   the error of all three corners is within it of every point;
// - the distance to a surface changes no faster than the point moves, and every point of a
//   triangle lies within its longest edge over sqrt(3), s, of a corner: corners within
//   error - s of the surface bound every point within the error.
// Where neither holds, the piece is split in four at its edges' midpoints, whose slack s is
// half as large. It fails at a point with no triangle within the error, or at a piece that
// neither fact decides and that is too small to split (sides under the error over kFinest):
// such a piece is not known to be within the error.
constexpr double kFinest = 16.0;
constexpr int kLevels = 12;
constexpr std::uint32_t kSide = 1u << kLevels;

bool withinError(const detail::SparseTriangleGrid& surface, const Probe& triangle, double error,
                 ProbeScratch& scratch) {
    using detail::D3;
    constexpr double kSqrt3 = 1.7320508075688772;
    const D3 &a = triangle.corner[0], &b = triangle.corner[1], &c = triangle.corner[2];
    for (int k = 0; k < 3; ++k) {
        const std::size_t n = triangle.near[k];
        if (surface.near(triangle.corner[(k + 1) % 3], error, n) &&
            surface.near(triangle.corner[(k + 2) % 3], error, n))
            return true;
    }
    const double longest = std::max({length(b - a), length(c - b), length(a - c)});
    auto& points = scratch.points;
    scratch.clear();
    const std::uint32_t corners[3] = {0u, kSide << 16, kSide};
    for (int k = 0; k < 3; ++k) {
        const std::size_t n = triangle.near[k];
        scratch.add(corners[k], {triangle.corner[k], n, surface.distanceTo(triangle.corner[k], n)});
    }
    // Tightens the point's bound to `radius` where a triangle lies that near.
    auto within = [&](LatticePoint& p, double radius) {
        if (p.bound <= radius) return true;
        std::size_t found = 0;
        if (radius < 0.0 || !surface.within(p.at, radius, &found)) return false;
        p.triangle = found;
        p.bound = surface.distanceTo(p.at, found);
        return true;
    };
    auto& stack = scratch.stack;
    stack.clear();
    stack.push_back({{corners[0], corners[1], corners[2]}, 0});
    while (!stack.empty()) {
        const ProbeScratch::Piece piece = stack.back();
        stack.pop_back();
        const double side = longest / double(1u << piece.level);
        const double radius = error - side / kSqrt3;
        const std::size_t q[3] = {scratch.find(piece.at[0]), scratch.find(piece.at[1]),
                                  scratch.find(piece.at[2])};
        LatticePoint* p[3] = {&points[q[0]], &points[q[1]], &points[q[2]]};
        if (radius >= 0.0 && within(*p[0], radius) && within(*p[1], radius) &&
            within(*p[2], radius))
            continue;
        bool shared = piece.level == 0;  // tried above
        for (int k = 0; k < 3 && !shared; ++k) {
            const std::size_t n = p[k]->triangle;
            shared = surface.near(p[(k + 1) % 3]->at, error, n) &&
                     surface.near(p[(k + 2) % 3]->at, error, n);
        }
        if (shared && piece.level > 0) continue;
        if (side * kFinest < error || piece.level == kLevels) return false;
        // The midpoints of bc, ca and ab, near the triangle of the nearer end, and the four
        // pieces.
        std::uint32_t mid[3];
        for (int k = 0; k < 3; ++k) {
            const int i = (k + 1) % 3, j = (k + 2) % 3;
            const std::uint32_t u = ((piece.at[i] >> 16) + (piece.at[j] >> 16)) / 2,
                                v = ((piece.at[i] & 0xffffu) + (piece.at[j] & 0xffffu)) / 2;
            mid[k] = u << 16 | v;
            if (scratch.find(mid[k]) != kUnknown) continue;
            const LatticePoint &pi = points[q[i]], &pj = points[q[j]];
            const std::size_t n = pi.bound <= pj.bound ? pi.triangle : pj.triangle;
            const D3 at = a + (b - a) * (double(u) / kSide) + (c - a) * (double(v) / kSide);
            LatticePoint m{at, n, surface.distanceTo(at, n)};
            // No triangle within the error: the triangle is too far here.
            if (!within(m, error)) return false;
            scratch.add(mid[k], m);
        }
        const int level = piece.level + 1;
        for (int k = 0; k < 3; ++k)  // corner k with the midpoints of its two edges
            stack.push_back({{piece.at[k], mid[(k + 2) % 3], mid[(k + 1) % 3]}, level});
        stack.push_back({{mid[0], mid[1], mid[2]}, level});
    }
    return true;
}

// Where the part's output leaves the error bound, as input vertices to freeze into
// part.tooFar: every point of the reference must lie within the error of the output, and
// every point of the output within it of the reference (withinError(), triangle by
// triangle). For a reference triangle too far, the input triangle nearest to it is frozen (in
// the first pass the reference is the input, so that is the triangle itself); for an output
// triangle, its corners.
void checkError(Part::Local& l, const std::vector<Triangle>& output, double error,
                std::vector<std::uint32_t>& tooFar) {
    using detail::D3;
    const std::vector<D3>& points = l.points;
    const std::vector<Triangle>& input = l.input;
    const std::vector<Triangle>& reference = l.reference.empty() ? l.input : l.reference;
    const std::vector<std::uint32_t>& global = l.global;
    const detail::SparseTriangleGrid out(points, output);
    if (!l.referenceGrid) l.referenceGrid.emplace(points, reference);
    const detail::SparseTriangleGrid& ref = *l.referenceGrid;
    ProbeScratch scratch;
    // For each vertex, an output triangle within the error of it (one of its own for the
    // output's vertices), or kNone where there is none.
    std::vector<std::size_t> nearOutput(points.size(), kUnknown);
    for (std::size_t t = 0; t < output.size(); ++t) {
        for (const std::uint32_t v : output[t]) nearOutput[v] = t;
    }
    std::size_t hint = output.size();
    for (const Triangle& t : reference) {
        Probe probe;
        bool far = false;
        for (int k = 0; k < 3; ++k) {
            const std::uint32_t v = t[k];
            if (nearOutput[v] == kUnknown) {
                // Neighbouring vertices come one after the other, and so mostly near the same
                // output triangle: the last one found is tried first.
                std::size_t found = kNone;
                if (hint < output.size() && out.near(points[v], error, hint)) {
                    found = hint;
                } else if (!out.within(points[v], error, &found)) {
                    found = kNone;
                }
                nearOutput[v] = found;
            }
            if (nearOutput[v] == kNone) {
                far = true;
                break;
            }
            probe.corner[k] = points[v];
            probe.near[k] = hint = nearOutput[v];
        }
        if (!far && withinError(out, probe, error, scratch)) continue;
        if (l.reference.empty()) {
            tooFar.insert(tooFar.end(), {global[t[0]], global[t[1]], global[t[2]]});
            continue;
        }
        if (!l.inputGrid) l.inputGrid.emplace(points, input);
        std::size_t nearest = 0;
        l.inputGrid->distance((points[t[0]] + points[t[1]] + points[t[2]]) * (1.0 / 3.0), &nearest);
        for (const std::uint32_t w : input[nearest]) tooFar.push_back(global[w]);
    }
    // Each output vertex is a reference vertex, on triangles of its own.
    std::vector<std::size_t> ownReference(points.size(), 0);
    for (std::size_t t = 0; t < reference.size(); ++t) {
        for (const std::uint32_t v : reference[t]) ownReference[v] = t;
    }
    std::vector<Triangle> verified;
    for (const Triangle& t : output) {
        if (std::binary_search(l.verified.begin(), l.verified.end(), t)) {
            verified.push_back(t);
            continue;
        }
        Probe probe;
        for (int k = 0; k < 3; ++k) {
            probe.corner[k] = points[t[k]];
            probe.near[k] = ownReference[t[k]];
        }
        if (withinError(ref, probe, error, scratch)) {
            verified.push_back(t);
        } else {
            tooFar.insert(tooFar.end(), {global[t[0]], global[t[1]], global[t[2]]});
        }
    }
    std::sort(verified.begin(), verified.end());
    l.verified = std::move(verified);
}

// The part's local numbering (its vertices in the order its triangles reach them) and what
// follows from it alone.
std::shared_ptr<Part::Local> localOf(std::span<const Vec3f> meshPositions, LocalIds& ids,
                                     const Part& part) {
    auto l = std::make_shared<Part::Local>();
    std::vector<std::uint32_t>& localId = ids.local();
    if (localId.size() != meshPositions.size()) localId.assign(meshPositions.size(), kNone);
    auto reach = [&](const std::vector<Triangle>& triangles) {
        std::vector<Triangle> out(triangles.size());
        for (std::size_t i = 0; i < triangles.size(); ++i) {
            for (int c = 0; c < 3; ++c) {
                const std::uint32_t v = triangles[i][c];
                if (localId[v] == kNone) {
                    localId[v] = static_cast<std::uint32_t>(l->global.size());
                    l->global.push_back(v);
                }
                out[i][c] = localId[v];
            }
        }
        return out;
    };
    l->input = reach(part.input);
    if (!part.reference.empty()) l->reference = reach(part.reference);
    for (const std::uint32_t v : l->global) localId[v] = kNone;
    const std::size_t n = l->global.size();
    l->positions.resize(n);
    l->points.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const Vec3f& p = meshPositions[l->global[i]];
        l->positions[i] = p;
        l->points[i] = {p[0], p[1], p[2]};
    }
    l->border.assign(n, 0);
    if (part.freezeBorder) {
        // An edge that one triangle of the part has: its ends are on the part's border.
        std::vector<std::uint64_t> edges;
        edges.reserve(3 * l->input.size());
        for (const Triangle& t : l->input) {
            for (int e = 0; e < 3; ++e) {
                const std::uint64_t a = t[e], b = t[(e + 1) % 3];
                edges.push_back(std::min(a, b) << 32 | std::max(a, b));
            }
        }
        std::sort(edges.begin(), edges.end());
        for (std::size_t e = 0; e < edges.size();) {
            std::size_t end = e + 1;
            while (end < edges.size() && edges[end] == edges[e]) ++end;
            if (end - e == 1) l->border[edges[e] >> 32] = l->border[edges[e] & 0xffffffffu] = 1;
            e = end;
        }
    }
    return l;
}

void simplifyPart(std::span<const Vec3f> meshPositions, const std::vector<std::uint8_t>& kindIn,
                  LocalIds& ids, Part& part, const SimplifySettings& s) {
    if (!part.local) part.local = localOf(meshPositions, ids, part);
    Part::Local& l = *part.local;
    const std::vector<Triangle>& input = l.input;
    const std::vector<std::uint32_t>& global = l.global;
    std::vector<std::uint8_t> frozen(global.size(), 0);
    for (std::size_t i = 0; i < global.size(); ++i)
        frozen[i] = kindIn[global[i]] == kBroken || l.border[i];
    if (!part.frozen.empty()) {
        std::vector<std::uint32_t>& localId = ids.local();
        if (localId.size() != meshPositions.size()) localId.assign(meshPositions.size(), kNone);
        for (std::size_t i = 0; i < global.size(); ++i)
            localId[global[i]] = static_cast<std::uint32_t>(i);
        for (const std::uint32_t v : part.frozen) {
            if (localId[v] != kNone) frozen[localId[v]] = 1;
        }
        for (const std::uint32_t v : global) localId[v] = kNone;
    }
    std::vector<Triangle> output;
    std::vector<unsigned int> indices;
    indices.reserve(3 * input.size());
    for (const Triangle& t : input) {
        if (frozen[t[0]] || frozen[t[1]] || frozen[t[2]]) {
            output.push_back(t);
        } else {
            indices.insert(indices.end(), t.begin(), t.end());
        }
    }
    // The simplifier's errors are relative to the part's extent.
    const std::vector<Vec3f>& positions = l.positions;
    const float scale =
        meshopt_simplifyScale(positions.data()->data(), positions.size(), sizeof(Vec3f));
    part.tooFar.clear();
    if (scale > 0.0f && !indices.empty()) {
        // The frozen triangles count toward the target.
        const std::size_t goal =
            std::min(indices.size(), part.target > output.size() ? 3 * (part.target - output.size())
                                                                 : std::size_t{0});
        std::vector<unsigned int> kept(indices.size());
        const std::size_t count = meshopt_simplify(
            kept.data(), indices.data(), indices.size(), positions.data()->data(), positions.size(),
            sizeof(Vec3f), goal, static_cast<float>(s.maxError * kEstimateShare / scale),
            meshopt_SimplifyLockBorder, nullptr);
        for (std::size_t i = 0; i + 2 < count; i += 3)
            output.push_back({kept[i], kept[i + 1], kept[i + 2]});
        checkError(l, output, s.maxError, part.tooFar);
    } else {
        output = input;
    }
    part.output.resize(output.size());
    for (std::size_t i = 0; i < output.size(); ++i)
        part.output[i] = {global[output[i][0]], global[output[i][1]], global[output[i][2]]};
}

// Each vertex's edge-connected component in @p parts' input, as a representative vertex
// (kNone for a vertex no triangle uses).
std::vector<std::uint32_t> componentsOf(std::size_t vertices, const std::vector<Part>& parts) {
    detail::DisjointSets<std::uint32_t> sets(vertices);
    std::vector<std::uint32_t> component(vertices, kNone);
    for (const Part& p : parts) {
        for (const Triangle& t : p.input) {
            sets.unite(t[0], t[1]);
            sets.unite(t[0], t[2]);
            component[t[0]] = component[t[1]] = component[t[2]] = 0;
        }
    }
    for (std::uint32_t v = 0; v < vertices; ++v) {
        if (component[v] != kNone) component[v] = sets.find(v);
    }
    return component;
}

// Simplifies @p parts (in parallel; the parts, not the threads, fix the result) until their
// union keeps the error bound (checkError()) and the input's topology: no vertex's disc or
// half-disc changed or broken that the input had whole (@p kindIn), and no
// component gone (a closed piece too small for the error collapses to nothing). Each round
// freezes, in the parts concerned, the vertices too far, the newly broken ones and every vertex
// of a vanished component, and simplifies those parts again. A vertex frozen in every part
// that has it keeps its input triangles, so the rounds end.
void simplifyParts(std::span<const Vec3f> positions, const std::vector<std::uint8_t>& kindIn,
                   std::vector<Part>& parts, const SimplifySettings& s) {
    const std::vector<std::uint32_t> component = componentsOf(positions.size(), parts);
    std::vector<std::uint8_t> dirty(parts.size(), 1);
    LocalIds ids;
    for (int round = 0;; ++round) {
        if (round == kRounds) {
            // The parts still failing are kept as they came (kRounds).
            for (std::size_t p = 0; p < parts.size(); ++p) {
                if (dirty[p]) parts[p].output = parts[p].input;
            }
            return;
        }
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, parts.size(), 1),
                          [&](const auto& range) {
                              for (std::size_t p = range.begin(); p != range.end(); ++p) {
                                  if (dirty[p]) simplifyPart(positions, kindIn, ids, parts[p], s);
                              }
                          });
        std::vector<Triangle> all;
        for (const Part& p : parts) all.insert(all.end(), p.output.begin(), p.output.end());
        std::vector<std::uint8_t> fresh(positions.size(), 0);
        bool any = false;
        // A vertex whose triangles changed from a disc to a half-disc or back opened or
        // closed a hole; one whose triangles broke, broke the manifold.
        const std::vector<std::uint8_t> kind = linkKinds(all, positions);
        for (std::size_t v = 0; v < kind.size(); ++v) {
            if (kind[v] != kUnused && kind[v] != kindIn[v] && kindIn[v] != kBroken)
                fresh[v] = any = 1;
        }
        // Components the output still has (by representative).
        std::vector<std::uint8_t> kept(positions.size(), 0);
        for (const Triangle& t : all) kept[component[t[0]]] = 1;
        for (std::uint32_t v = 0; v < positions.size(); ++v) {
            if (component[v] == v && !kept[v]) any = true;
        }
        for (const Part& p : parts) any = any || !p.tooFar.empty();

        if (!any) {
            for (Part& p : parts) p.local.reset();
            return;
        }
        for (std::size_t p = 0; p < parts.size(); ++p) {
            std::vector<std::uint32_t> add = std::move(parts[p].tooFar);
            parts[p].tooFar.clear();
            for (const Triangle& t : parts[p].output) {
                for (const std::uint32_t v : t) {
                    if (fresh[v]) add.push_back(v);
                }
            }
            for (const Triangle& t : parts[p].input) {
                if (!kept[component[t[0]]]) add.insert(add.end(), t.begin(), t.end());
            }
            dirty[p] = !add.empty();
            if (add.empty()) {
                // Done unless a neighbour's repair reaches it: its grids go (they are most of
                // the memory) and are made again if needed.
                parts[p].local.reset();
                continue;
            }
            std::vector<std::uint32_t>& f = parts[p].frozen;
            f.insert(f.end(), add.begin(), add.end());
            std::sort(f.begin(), f.end());
            f.erase(std::unique(f.begin(), f.end()), f.end());
        }
    }
}

}  // namespace

namespace {

// Renumbers @p mesh's vertices in the order of their positions (then normals) and sorts its
// triangles by segment and corners, each turned to start at its least corner (the same
// orientation): the simplification then depends on the surface, not on how it is numbered.
// A tiled run's merged mesh holds an untiled run's vertices and triangles in another order,
// and gives the same result.
void canonicalOrder(TriangleMesh& mesh) {
    const std::size_t V = mesh.vertexCount(), T = mesh.triangleCount();
    const bool normals = !mesh.normals.empty(), segmented = !mesh.segments.empty();
    std::vector<std::uint32_t> order(V);
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
        const Vec3f &pa = mesh.positions[a], &pb = mesh.positions[b];
        if (pa != pb) return std::tie(pa[0], pa[1], pa[2]) < std::tie(pb[0], pb[1], pb[2]);
        if (!normals) return false;
        const Vec3f &na = mesh.normals[a], &nb = mesh.normals[b];
        return std::tie(na[0], na[1], na[2]) < std::tie(nb[0], nb[1], nb[2]);
    });
    std::vector<std::uint32_t> to(V);
    for (std::size_t i = 0; i < V; ++i) to[order[i]] = static_cast<std::uint32_t>(i);
    {
        std::vector<Vec3f> p(V);
        for (std::size_t i = 0; i < V; ++i) p[i] = mesh.positions[order[i]];
        mesh.positions.assign(p.begin(), p.end());
        if (normals) {
            for (std::size_t i = 0; i < V; ++i) p[i] = mesh.normals[order[i]];
            mesh.normals.assign(p.begin(), p.end());
        }
    }
    struct Keyed {
        std::int32_t segment;
        std::array<std::uint32_t, 3> t;
    };
    std::vector<Keyed> tris(T);
    for (std::size_t i = 0; i < T; ++i) {
        std::array<std::uint32_t, 3> t = {to[mesh.triangles[i][0]], to[mesh.triangles[i][1]],
                                          to[mesh.triangles[i][2]]};
        std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
        tris[i] = {segmented ? mesh.segments[i] : 0, t};
    }
    std::stable_sort(tris.begin(), tris.end(), [](const Keyed& a, const Keyed& b) {
        return std::tie(a.segment, a.t) < std::tie(b.segment, b.t);
    });
    for (std::size_t i = 0; i < T; ++i) {
        mesh.triangles[i] = tris[i].t;
        if (segmented) mesh.segments[i] = tris[i].segment;
    }
}

}  // namespace

SimplifyStats simplifyMesh(TriangleMesh& mesh, const SimplifySettings& s) {
    if (!std::isfinite(s.maxError) || !(s.targetRatio >= 0.0 && s.targetRatio <= 1.0)) {
        throw InputError::ofSetting("simplify",
                                    "the error must be finite and the ratio within [0, 1]");
    }
    SimplifyStats stats;
    stats.trianglesBefore = stats.trianglesAfter = mesh.triangleCount();
    if (!(s.maxError > 0.0) || mesh.triangleCount() == 0) return stats;
    if (!mesh.consistent()) throw InputError("simplify: the mesh's indices are out of range");
    canonicalOrder(mesh);
    const std::size_t n = mesh.triangleCount();
    const bool segmented = !mesh.segments.empty();
    const std::span<const Vec3f> positions(mesh.positions.data(), mesh.positions.size());
    auto targetOf = [&](std::size_t triangles) {
        return s.targetRatio > 0.0
                   ? static_cast<std::size_t>(std::llround(s.targetRatio * double(triangles)))
                   : std::size_t{0};
    };
    // Where the input is no disc already (non-manifold, a zero-area triangle), it stays as it
    // is: those vertices (kBroken) are frozen from the start.
    const std::vector<std::uint8_t> kindIn =
        linkKinds({mesh.triangles.begin(), mesh.triangles.end()}, positions);

    // Triangles by (segment, Morton code of their centroid in the mesh's bounds), so that a
    // run of them is a compact piece of one segment's surface.
    Vec3f lo = mesh.positions[0], hi = lo;
    for (const Vec3f& p : mesh.positions) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
        }
    }
    std::vector<std::uint64_t> code(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1 << 14), [&](const auto& range) {
        for (std::size_t t = range.begin(); t != range.end(); ++t) {
            std::uint64_t key = 0;
            for (int a = 0; a < 3; ++a) {
                const double c = (double(mesh.positions[mesh.triangles[t][0]][a]) +
                                  mesh.positions[mesh.triangles[t][1]][a] +
                                  mesh.positions[mesh.triangles[t][2]][a]) /
                                 3.0;
                const double span = double(hi[a]) - lo[a];
                const double unit = span > 0.0 ? (c - lo[a]) / span : 0.0;
                const auto q =
                    static_cast<std::uint64_t>(std::clamp(unit * 2097151.0, 0.0, 2097151.0));
                key |= spreadBits(q) << a;
            }
            code[t] = key;
        }
    });
    std::vector<std::uint32_t> order(n);
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
        if (segmented && mesh.segments[a] != mesh.segments[b])
            return mesh.segments[a] < mesh.segments[b];
        return code[a] != code[b] ? code[a] < code[b] : a < b;
    });
    code = {};

    // Segments: [begin, end) runs of order.
    std::vector<std::pair<std::size_t, std::size_t>> segmentRuns;
    for (std::size_t begin = 0; begin < n;) {
        std::size_t end = begin + 1;
        while (end < n && (!segmented || mesh.segments[order[end]] == mesh.segments[order[begin]]))
            ++end;
        segmentRuns.push_back({begin, end});
        begin = end;
    }
    // First pass: runs of chunkTriangles of each segment.
    std::vector<Part> parts;
    for (std::size_t g = 0; g < segmentRuns.size(); ++g) {
        const auto [begin, end] = segmentRuns[g];
        const std::size_t chunk = std::max<std::size_t>(s.chunkTriangles, 1);
        const std::size_t count = (end - begin + chunk - 1) / chunk;
        for (std::size_t c = 0; c < count; ++c) {
            Part part;
            for (std::size_t i = begin + (end - begin) * c / count;
                 i != begin + (end - begin) * (c + 1) / count; ++i) {
                part.input.push_back(mesh.triangles[order[i]]);
            }
            part.target = targetOf(part.input.size());
            // Nothing new touches a vertex that other chunks share: their simplifications
            // cannot meet in a non-manifold edge.
            part.freezeBorder = count > 1;
            part.segment = g;
            parts.push_back(std::move(part));
        }
    }
    simplifyParts(positions, kindIn, parts, s);
    // Second pass: each segment whole, for the borders its chunks kept.
    std::vector<Part> whole(segmentRuns.size());
    for (std::size_t p = 0; p < parts.size(); ++p) {
        Part& w = whole[parts[p].segment];
        w.input.insert(w.input.end(), parts[p].output.begin(), parts[p].output.end());
    }
    parts = {};
    for (std::size_t g = 0; g < segmentRuns.size(); ++g) {
        whole[g].target = targetOf(segmentRuns[g].second - segmentRuns[g].first);
        whole[g].segment = g;
        // Within the error of the mesh as it came, not only of the first pass's result.
        for (std::size_t i = segmentRuns[g].first; i != segmentRuns[g].second; ++i)
            whole[g].reference.push_back(mesh.triangles[order[i]]);
    }
    simplifyParts(positions, kindIn, whole, s);
    std::vector<Triangle> triangles;
    std::vector<std::int32_t> segments;
    // One part a segment, in segment order.
    for (const Part& w : whole) {
        triangles.insert(triangles.end(), w.output.begin(), w.output.end());
        if (segmented)
            segments.resize(triangles.size(), mesh.segments[order[segmentRuns[w.segment].first]]);
    }
    whole = {};
    stats.error = s.maxError;
    // The vertices still used, in their order.
    std::vector<std::uint32_t> to(mesh.vertexCount(), 0);
    for (const Triangle& t : triangles) {
        for (const std::uint32_t v : t) to[v] = 1;
    }
    std::uint32_t kept = 0;
    const bool normals = !mesh.normals.empty();
    for (std::size_t v = 0; v < to.size(); ++v) {
        if (!to[v]) continue;
        mesh.positions[kept] = mesh.positions[v];
        if (normals) mesh.normals[kept] = mesh.normals[v];
        to[v] = kept++;
    }
    mesh.positions.resize(kept);
    if (normals) mesh.normals.resize(kept);
    mesh.triangles.resize(triangles.size());
    for (std::size_t t = 0; t < triangles.size(); ++t) {
        mesh.triangles[t] = {to[triangles[t][0]], to[triangles[t][1]], to[triangles[t][2]]};
    }
    if (segmented) {
        mesh.segments.resize(segments.size());
        std::copy(segments.begin(), segments.end(), mesh.segments.begin());
    }
    stats.trianglesAfter = mesh.triangleCount();
    return stats;
}

}  // namespace vdbrecon
