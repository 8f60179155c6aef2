#include "vdbrecon/volume/Splat.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <array>
#include <bit>
#include <climits>
#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tree/LeafManager.h>

#include "vdbrecon/base/Memory.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

namespace {

using Leaf = openvdb::FloatTree::LeafNodeType;
constexpr int kLeafDim = 8;
// Points are bucketed by cells of kCellDim^3 voxels, a leaf's eighth: a leaf then visits only
// the cells within reach of it, not whole neighbour leaves, most of whose points would miss it.
constexpr int kCellDim = 4;
constexpr int kCellShift = 2;

// Leaf or cell coordinates (index >> 3 or >> 2) packed into one key, 21 bits per axis offset
// to be non-negative: sorting by key orders them by x, then y, then z.
constexpr std::int64_t kKeyBias = 1 << 20;
std::uint64_t gridKey(int lx, int ly, int lz) {
    return (static_cast<std::uint64_t>(lx + kKeyBias) << 42) | (static_cast<std::uint64_t>(ly + kKeyBias) << 21) |
           static_cast<std::uint64_t>(lz + kKeyBias);
}
int keyAxis(std::uint64_t key, int shift) {
    return static_cast<int>(static_cast<std::int64_t>((key >> shift) & ((1u << 21) - 1)) - kKeyBias);
}

// The points whose own cell (the cell holding floor(p / h)) is `key`: points[begin, end), with
// their bounds in index units relative to that cell's origin, and the direction bin all their
// normals share (kMixedBins when they do not).
struct Bucket {
    std::uint64_t key;
    std::uint32_t begin, end;
    float lo[3], hi[3];
    std::uint32_t bin;
};
constexpr std::uint32_t kMixedBins = 0xffffffffu;

// A point in bucket order, in index units relative to its own cell's origin (so in [0, 4)),
// with its unit normal: the kernel reads these sequentially. (Its direction bin is kept in an
// array of its own, read only for leaves at creases.)
struct LocalPoint {
    float q[3];
    float n[3];
};

// Normal directions fall in 54 bins: the cube face the normal points through, cut 3 x 3.
// A leaf's points are grouped by merging bins whose mean normals are close (see leafGroups).
constexpr int kBins = 54;
std::uint8_t directionBin(const Vec3f& n) {
    const float a[3] = {std::abs(n[0]), std::abs(n[1]), std::abs(n[2])};
    const int axis = a[0] >= a[1] && a[0] >= a[2] ? 0 : (a[1] >= a[2] ? 1 : 2);
    // Thirds of the face: n[k] / |n[axis]| below -1/3, up to 1/3, above (no division).
    auto third = [&](int k) { return 3 * n[k] < -a[axis] ? 0 : (3 * n[k] <= a[axis] ? 1 : 2); };
    const int face = 2 * axis + (n[axis] < 0);
    return static_cast<std::uint8_t>(face * 9 + third((axis + 1) % 3) * 3 + third((axis + 2) % 3));
}

// Sorts leaf keys: integers, so the parallel sort's result does not depend on the threads.
template <typename It>
void sortKeys(bool threaded, It first, It last) {
    if (threaded) {
        tbb::parallel_sort(first, last);
    } else {
        std::sort(first, last);
    }
}

// Index coordinates (voxels) a point may have: its cell and every leaf and cell within its
// reach must fit gridKey's 21 bits per axis.
constexpr double kIndexLimit = double(kKeyBias) * kCellDim;
constexpr double kMaxReachVoxels = 256;

// The cell of index coordinate v = floor(p / h), which must fit an int; and of p itself.
int cellOfIndex(double v) { return static_cast<int>(v) >> kCellShift; }
int cellOf(float p, double invH) { return cellOfIndex(std::floor(p * invH)); }

// The points' cells relative to the lowest cell along each axis, packed tight into keyBits()
// bits (x, then y, then z, as in gridKey): the radix sort's passes cover only these bits.
struct CellFrame {
    int lo[3];
    int bits[3];
    int keyBits() const { return bits[0] + bits[1] + bits[2]; }
    std::uint64_t key(const int cell[3]) const {
        return static_cast<std::uint64_t>(cell[0] - lo[0]) << (bits[1] + bits[2]) |
               static_cast<std::uint64_t>(cell[1] - lo[1]) << bits[2] | static_cast<std::uint64_t>(cell[2] - lo[2]);
    }
    std::uint64_t gridKeyOf(std::uint64_t key) const {
        const auto low = [&](std::uint64_t k, int b) { return static_cast<int>(k & ((std::uint64_t(1) << b) - 1)); };
        return gridKey(static_cast<int>(key >> (bits[1] + bits[2])) + lo[0], low(key >> bits[2], bits[1]) + lo[1],
                       low(key, bits[2]) + lo[2]);
    }
};

// The frame of the points' cells. Throws InputError naming the first point that is not finite
// or lies so far from the origin (2^22 voxels, less `reach` and a leaf) that gridKey cannot
// hold the cells and leaves around it.
CellFrame cellFrame(bool threaded, std::span<const Vec3f> positions, double invH, float reach) {
    const std::size_t n = positions.size();
    constexpr std::size_t kChunk = std::size_t(1) << 16;
    struct Bounds {
        int lo[3] = {INT_MAX, INT_MAX, INT_MAX}, hi[3] = {INT_MIN, INT_MIN, INT_MIN};
        std::size_t bad = SIZE_MAX;  // the chunk's first point out of range
    };
    std::vector<Bounds> chunks((n + kChunk - 1) / kChunk);
    const double limit = kIndexLimit - reach - kLeafDim;
    detail::forRange(threaded, chunks.size(), 1, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t c = r.begin(); c != r.end(); ++c) {
            Bounds& b = chunks[c];
            for (std::size_t i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i) {
                for (int a = 0; a < 3; ++a) {
                    const double v = std::floor(positions[i][a] * invH);
                    if (!(std::abs(v) < limit)) {  // also when not finite
                        b.bad = std::min(b.bad, i);
                        continue;
                    }
                    const int cell = cellOfIndex(v);
                    b.lo[a] = std::min(b.lo[a], cell);
                    b.hi[a] = std::max(b.hi[a], cell);
                }
            }
        }
    });
    CellFrame f;
    for (int a = 0; a < 3; ++a) {
        int hi = INT_MIN;
        f.lo[a] = INT_MAX;
        for (const Bounds& b : chunks) {
            if (b.bad != SIZE_MAX) {
                const Vec3f& p = positions[b.bad];
                throw InputError("splat: point " + std::to_string(b.bad) + " at (" + std::to_string(p[0]) + ", " +
                                 std::to_string(p[1]) + ", " + std::to_string(p[2]) +
                                 ") from the origin is not finite or too far: points must lie within " +
                                 std::to_string(static_cast<long long>(limit)) +
                                 " voxels of the origin along each axis; use a larger voxel size");
            }
            f.lo[a] = std::min(f.lo[a], b.lo[a]);
            hi = std::max(hi, b.hi[a]);
        }
        f.bits[a] = std::bit_width(static_cast<unsigned>(hi - f.lo[a]));
    }
    return f;
}

// A sort entry: a point's key in the CellFrame and the point's index. PackedLayout holds both
// in one word, the key above the index, when they fit 64 bits (10 M points in cells that span
// 2^13 along each axis, say); WideLayout in two, for any frame.
struct PackedLayout {
    using Entry = std::uint64_t;
    int pointBits;
    Entry make(std::uint64_t key, std::uint32_t point) const { return key << pointBits | point; }
    std::uint64_t key(Entry e) const { return e >> pointBits; }
    std::uint32_t point(Entry e) const { return static_cast<std::uint32_t>(e & ((std::uint64_t(1) << pointBits) - 1)); }
};
struct WideLayout {
    struct Entry {
        std::uint64_t key;
        std::uint32_t point;
    };
    Entry make(std::uint64_t key, std::uint32_t point) const { return {key, point}; }
    std::uint64_t key(const Entry& e) const { return e.key; }
    std::uint32_t point(const Entry& e) const { return e.point; }
};

// Sorts entries whose points are in increasing order by key (keyBits bits), keeping equal keys
// in point order, by a parallel least-significant-digit radix sort: a few passes of at most 11
// bits instead of n log n comparisons. A stable sort has one result, so it does not depend on
// the threads.
template <typename Layout>
void radixSort(bool threaded, const Layout& layout, Buffer<typename Layout::Entry>& entries, int keyBits) {
    if (keyBits == 0) return;  // one cell: already in point order
    using Entry = typename Layout::Entry;
    const std::size_t n = entries.size();
    constexpr std::size_t kChunk = std::size_t(1) << 16;
    const std::size_t chunks = (n + kChunk - 1) / kChunk;
    auto chunkOf = [&](std::size_t c) { return std::pair(c * kChunk, std::min(n, (c + 1) * kChunk)); };
    // An even number of passes leaves the result in `entries`.
    const int passes = 2 * ((keyBits + 21) / 22), digit = (keyBits + passes - 1) / passes;
    const std::size_t radix = std::size_t(1) << digit;
    Buffer<Entry> scratch(n);
    Entry* from = entries.data();
    Entry* to = scratch.data();
    std::vector<std::uint32_t> offsets(chunks * radix);
    for (int pass = 0; pass < passes; ++pass) {
        const int shift = pass * digit;
        auto digitOf = [&](const Entry& e) { return static_cast<std::size_t>(layout.key(e) >> shift) & (radix - 1); };
        std::fill(offsets.begin(), offsets.end(), 0u);
        detail::forRange(threaded, chunks, 1, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t c = r.begin(); c != r.end(); ++c) {
                const auto [first, last] = chunkOf(c);
                for (std::size_t i = first; i < last; ++i) ++offsets[c * radix + digitOf(from[i])];
            }
        });
        std::uint32_t sum = 0;
        for (std::size_t d = 0; d < radix; ++d) {
            for (std::size_t c = 0; c < chunks; ++c) {
                const std::uint32_t count = offsets[c * radix + d];
                offsets[c * radix + d] = sum;
                sum += count;
            }
        }
        detail::forRange(threaded, chunks, 1, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t c = r.begin(); c != r.end(); ++c) {
                const auto [first, last] = chunkOf(c);
                for (std::size_t i = first; i < last; ++i) to[offsets[c * radix + digitOf(from[i])]++] = from[i];
            }
        });
        std::swap(from, to);
    }
}

// Eight floats, one leaf row along z, as a GCC/Clang vector: the compilers turn the row
// arithmetic into SIMD instructions of whatever width the target has.
using Row = float __attribute__((vector_size(32)));
using Mask = std::int32_t __attribute__((vector_size(32)));  // a Row comparison: all bits set where true

// At most this many normal groups per leaf; a leaf whose points fall in more (vegetation,
// clutter) is summed as one group.
constexpr int kMaxGroups = 4;

// Per-leaf sums, in index units, one Row per (x, y) of the leaf (offset x * 8 + y), per normal
// group. nearest2 (the squared distance to the nearest point of any group) is kept only when
// R > W, where a weight alone does not tell that a point lies within the band.
struct GroupSums {
    Row w[64];
    Row wd[64];
};
struct LeafSums {
    GroupSums group[kMaxGroups];
    Row nearest2[64];
};

// How many of a bucket's points reach a leaf, as far as its bounds tell.
enum class BucketReach { None, Some, All };

// The shift from a bucket's cell-relative coordinates to the leaf at `leaf` (index units,
// relative to the leaf's origin), and whether none, some or all of its points pass
// reachesLeaf: the bounds' test decides for every point when it fails (None) or passes (All)
// on both bounds, since rounding is monotonic.
BucketReach bucketShift(const Bucket& b, const int leaf[3], float reach, float shift[3]) {
    bool misses = false, all = true;
    for (int a = 0; a < 3; ++a) {
        shift[a] = static_cast<float>(keyAxis(b.key, 42 - 21 * a) * kCellDim - leaf[a] * kLeafDim);
        const float lo = b.lo[a] + shift[a], hi = b.hi[a] + shift[a];
        misses |= lo - reach > kLeafDim - 1 || hi + reach < 0;
        all &= hi - reach <= kLeafDim - 1 && lo + reach >= 0;
    }
    return misses ? BucketReach::None : all ? BucketReach::All : BucketReach::Some;
}

// Whether a point at q (relative to the leaf's origin) lies within `reach` of the leaf's
// voxels along every axis. (The others are farther than `reach` from every voxel.)
bool reachesLeaf(const float q[3], float reach) {
    for (int a = 0; a < 3; ++a) {
        if (q[a] - reach > kLeafDim - 1 || q[a] + reach < 0) return false;
    }
    return true;
}

// The points that reach one leaf, relative to the leaf's origin, in the leaf's fixed order
// (its cells in `near` order, each in its bucket's order), with their direction bins. Reused
// from leaf to leaf by one thread.
struct LeafPoints {
    Buffer<LocalPoint> points;    // the first `size` hold the leaf's points
    Buffer<std::uint8_t> bins;
    Buffer<std::uint32_t> slabs;  // scratch for the kernel's per-slab point lists
    std::size_t size = 0;
    bool oneBin = true;  // every bucket within reach holds points of one and the same bin
};

void gatherLeafPoints(const int leaf[3], const Bucket* const* near, int count, const LocalPoint* points,
                      const std::uint8_t* pointBins, float reach, LeafPoints& out) {
    std::size_t most = 0;
    for (int c = 0; c < count; ++c) most += near[c]->end - near[c]->begin;
    // Written by index; the vectors only grow, so a leaf allocates nothing.
    if (out.points.size() < most) {
        out.points.resize(most);
        out.bins.resize(most);
    }
    std::size_t k = 0;
    std::uint32_t only = kMixedBins;
    out.oneBin = true;
    for (int c = 0; c < count; ++c) {
        float shift[3];
        const BucketReach reached = bucketShift(*near[c], leaf, reach, shift);
        if (reached == BucketReach::None) continue;
        out.oneBin = out.oneBin && near[c]->bin != kMixedBins && (only == kMixedBins || near[c]->bin == only);
        only = near[c]->bin;
        const bool all = reached == BucketReach::All;
        for (std::uint32_t i = near[c]->begin; i < near[c]->end; ++i) {
            LocalPoint& p = out.points[k];
            for (int a = 0; a < 3; ++a) {
                p.q[a] = points[i].q[a] + shift[a];
                p.n[a] = points[i].n[a];
            }
            out.bins[k] = pointBins[i];
            k += all || reachesLeaf(p.q, reach);
        }
    }
    out.size = k;
}

// The normal groups of one leaf, from the points that reach it (Splat.h states the rule).
// Bins holding fewer than kMinGroupPoints points join the group of the bin with the nearest
// mean normal; the others merge while their mean normals lie within 30 degrees of each other
// (transitively), so a smoothly curved surface stays one group and only creases, where the
// normals jump, give several. convex[a][b]: a and b meet in a convex crease. Sums run over
// the points in the leaf's fixed order (LeafPoints).
struct LeafGroups {
    int count = 1;
    std::uint8_t ofBin[kBins] = {};
    bool convex[kMaxGroups][kMaxGroups] = {};
};
constexpr std::uint32_t kMinGroupPoints = 8;
inline float dot3(const float a[3], const float b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
constexpr float kMergeCos = 0.866025f;      // cos 30 degrees
constexpr double kCoherentCos = 0.965926;  // cos 15 degrees
constexpr double kPlanarRms = 0.5;          // voxels
constexpr float kBehindSlack = 1.5f;        // voxels
constexpr float kOppositeCos = -0.707107f;  // cos 135 degrees

LeafGroups leafGroups(const LeafPoints& reaching) {
    // Most leaves see one bin only: then their buckets say so.
    if (reaching.oneBin) return LeafGroups{};
    struct BinSums {
        std::uint32_t points = 0;
        float n[3] = {}, q[3] = {}, qq[6] = {};  // qq: xx, xy, xz, yy, yz, zz
    };
    const std::size_t reached = reaching.size;
    BinSums bins[kBins];
    for (std::size_t i = 0; i < reached; ++i) {
        const LocalPoint& p = reaching.points[i];
        BinSums& b = bins[reaching.bins[i]];
        ++b.points;
        for (int a = 0; a < 3; ++a) {
            b.n[a] += p.n[a];
            b.q[a] += p.q[a];
        }
        for (int a = 0, k = 0; a < 3; ++a) {
            for (int e = a; e < 3; ++e) b.qq[k++] += p.q[a] * p.q[e];
        }
    }
    LeafGroups g;
    float mean[kBins][3];
    int root[kBins];
    int major = 0;
    for (int b = 0; b < kBins; ++b) {
        const float len = std::sqrt(dot3(bins[b].n, bins[b].n));
        for (int a = 0; a < 3; ++a) mean[b][a] = len > 0 ? bins[b].n[a] / len : 0.0f;
        root[b] = bins[b].points >= kMinGroupPoints && len > 0 ? b : -1;
        major += root[b] >= 0;
    }
    if (major < 2) return LeafGroups{};
    auto dot = [&](int a, int b) { return dot3(mean[a], mean[b]); };
    auto find = [&](int b) {
        while (root[b] != b) b = root[b];
        return b;
    };
    for (int a = 0; a < kBins; ++a) {
        if (root[a] < 0) continue;
        for (int b = a + 1; b < kBins; ++b) {
            if (root[b] >= 0 && dot(a, b) >= kMergeCos) {
                const int ra = find(a), rb = find(b);
                root[std::max(ra, rb)] = std::min(ra, rb);
            }
        }
    }
    int groupOfRoot[kBins];
    std::fill(std::begin(groupOfRoot), std::end(groupOfRoot), -1);
    int groups = 0;
    for (int b = 0; b < kBins; ++b) {
        if (root[b] < 0) continue;
        const int r = find(b);
        if (groupOfRoot[r] < 0) {
            if (groups == kMaxGroups) return LeafGroups{};
            groupOfRoot[r] = groups++;
        }
        g.ofBin[b] = static_cast<std::uint8_t>(groupOfRoot[r]);
    }
    if (groups < 2) return LeafGroups{};
    for (int b = 0; b < kBins; ++b) {
        if (root[b] >= 0 || bins[b].points == 0) continue;
        int best = -1;
        for (int m = 0; m < kBins; ++m) {
            if (root[m] >= 0 && (best < 0 || dot(b, m) > dot(b, best))) best = m;
        }
        g.ofBin[b] = g.ofBin[best];
    }
    // Each group's centroid, mean normal and second moments, from all its bins. A group must be
    // a plane: the mean of its unit normals at least kCoherentCos long and the points' RMS
    // distance to the mean plane at most kPlanarRms voxel. Else (curved or noisy surfaces,
    // where the max or min of the groups could dig pits) the leaf is one group.
    double n[kMaxGroups][3] = {}, c[kMaxGroups][3] = {}, cc[kMaxGroups][6] = {}, total[kMaxGroups] = {};
    for (int b = 0; b < kBins; ++b) {
        const int k = g.ofBin[b];
        total[k] += bins[b].points;
        for (int a = 0; a < 3; ++a) {
            n[k][a] += bins[b].n[a];
            c[k][a] += bins[b].q[a];
        }
        for (int a = 0; a < 6; ++a) cc[k][a] += bins[b].qq[a];
    }
    float unit[kMaxGroups][3], centre[kMaxGroups][3];
    for (int k = 0; k < groups; ++k) {
        const double len = std::sqrt(n[k][0] * n[k][0] + n[k][1] * n[k][1] + n[k][2] * n[k][2]);
        if (len < kCoherentCos * total[k]) return LeafGroups{};
        const double u[3] = {n[k][0] / len, n[k][1] / len, n[k][2] / len};
        const double m[3] = {c[k][0] / total[k], c[k][1] / total[k], c[k][2] / total[k]};
        double variance = 0;
        for (int a = 0, e = 0; a < 3; ++a) {
            for (int b = a; b < 3; ++b, ++e) {
                const double cov = cc[k][e] / total[k] - m[a] * m[b];
                variance += (a == b ? 1.0 : 2.0) * u[a] * u[b] * cov;
            }
        }
        if (variance > kPlanarRms * kPlanarRms) return LeafGroups{};
        for (int a = 0; a < 3; ++a) {
            unit[k][a] = static_cast<float>(u[a]);
            centre[k][a] = static_cast<float>(m[a]);
        }
    }
    // Groups facing nearly opposite ways are the two sides of a thin sheet, or normals
    // flipped by noise: the plain average handles both.
    for (int a = 0; a < groups; ++a) {
        for (int b = a + 1; b < groups; ++b) {
            if (dot3(unit[a], unit[b]) < kOppositeCos) return LeafGroups{};
        }
    }
    // front[k][a]: how far group k's frontmost point lies in front of group a's plane. Two
    // groups meet in a convex crease when each lies behind the other's plane (but for
    // kBehindSlack voxels of noise); else they meet in a concave one, or one overhangs the
    // other, and the max of their planes would carve one with the other.
    float front[kMaxGroups][kMaxGroups];
    std::fill(&front[0][0], &front[0][0] + kMaxGroups * kMaxGroups, -INFINITY);
    for (std::size_t i = 0; i < reached; ++i) {
        const float* q = reaching.points[i].q;
        const int own = g.ofBin[reaching.bins[i]];
        for (int a = 0; a < groups; ++a) {
            const float offset[3] = {q[0] - centre[a][0], q[1] - centre[a][1], q[2] - centre[a][2]};
            front[own][a] = std::max(front[own][a], dot3(unit[a], offset));
        }
    }
    for (int a = 0; a < groups; ++a) {
        for (int b = 0; b < groups; ++b) {
            g.convex[a][b] = a != b && front[b][a] <= kBehindSlack && front[a][b] <= kBehindSlack;
        }
    }
    g.count = groups;
    return g;
}

// The kernel. For each x of the leaf (a slab of 8 x 8 rows) it runs over the points that reach
// the slab and adds each to every voxel of the slab, the slab's sums held in registers: no
// per-row branches (which the CPU mispredicts at every sphere's rim) and no per-row loads and
// stores. Past R the weight is exactly zero, so the voxels out of a point's reach add nothing.
// Two widths make the same sums, lane for lane and in the same order: 16 lanes (rows (x, y)
// and (x, y + 1) side by side) for CPUs with AVX-512, and 8 lanes (one row) elsewhere, both
// taking a slab in halves of 4 rows (AVX2 has only 16 vector registers). This file is
// compiled without floating-point contraction, so every build rounds alike and the grid does
// not depend on the CPU.
using Row16 = float __attribute__((vector_size(64)));

// A slab's half: 4 rows of voxels, y from 4 * half to 4 * half + 3. The kernel takes the
// points of a slab half by half, so a point that reaches only one half (its y lies on that
// side) costs half as much.
constexpr int kHalves = 2;
constexpr int kLists = kHalves * kLeafDim;  // per (half, x): list (half * 8 + x)

// The points of normal group `group` that reach each slab half: within `reach` of one of its
// voxels, given how far the point lies outside the half along y and outside the leaf along z.
// lists holds 16 lists, `stride` apart (at least reaching.size); counts their lengths.
void slabLists(const LeafPoints& reaching, const LeafGroups& groups, int group, float reach, std::uint32_t* lists,
               std::size_t stride, int counts[kLists]) {
    const std::size_t n = reaching.size;
    for (int half = 0; half < kHalves; ++half) {
        const float lowY = static_cast<float>(4 * half), highY = lowY + 3;
        std::uint32_t* own = lists + static_cast<std::size_t>(half * kLeafDim) * stride;
        // The lengths live in eight locals (registers) while the loop runs, not in memory.
        int c0 = 0, c1 = 0, c2 = 0, c3 = 0, c4 = 0, c5 = 0, c6 = 0, c7 = 0;
        for (std::size_t i = 0; i < n; ++i) {
            if (groups.count > 1 && groups.ofBin[reaching.bins[i]] != group) continue;
            const float* q = reaching.points[i].q;
            const float gapY = std::max({0.0f, q[1] - highY, lowY - q[1]});
            const float gapZ = std::max({0.0f, q[2] - (kLeafDim - 1), -q[2]});
            const float limit = reach * reach - gapY * gapY - gapZ * gapZ;
            const auto index = static_cast<std::uint32_t>(i);
            // No branch: whether a point reaches a slab is unpredictable.
            auto add = [&](int x, int& count) {
                const float dx = static_cast<float>(x) - q[0];
                own[static_cast<std::size_t>(x) * stride + static_cast<std::size_t>(count)] = index;
                count += dx * dx <= limit;
            };
            add(0, c0), add(1, c1), add(2, c2), add(3, c3), add(4, c4), add(5, c5), add(6, c6), add(7, c7);
        }
        const int lengths[kLeafDim] = {c0, c1, c2, c3, c4, c5, c6, c7};
        std::copy(std::begin(lengths), std::end(lengths), counts + half * kLeafDim);
    }
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define VDBRECON_SPLAT_AVX512 1
// slabLists for a leaf of one normal group, 16 points at a time: the same test in the same
// float operations (this file is built without contraction), and each list takes the indices
// of the points that pass, packed in order (vpcompressd), in one 16-lane store. So the lists
// are the same as slabLists', with one store per list and 16 points instead of one per point
// (slabLists took a seventh of the splat's time). The stores write 16 lanes wherever fewer
// pass: `stride` must leave 16 entries of room past reaching.size.
__attribute__((target("avx512f"))) void slabLists16(const LeafPoints& reaching, float reach, std::uint32_t* lists,
                                                     std::size_t stride, int counts[kLists]) {
    const std::size_t n = reaching.size;
    const float* base = reaching.points.data()->q;
    constexpr int kFloats = sizeof(LocalPoint) / sizeof(float);
    const __m512 zero = _mm512_setzero_ps(), reach2 = _mm512_set1_ps(reach * reach);
    const __m512 lastZ = _mm512_set1_ps(static_cast<float>(kLeafDim - 1));
    const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    int count[kLists] = {};
    for (std::size_t i = 0; i < n; i += 16) {
        const __mmask16 valid = n - i >= 16 ? __mmask16(0xffff) : __mmask16((1u << (n - i)) - 1);
        const __m512i index = _mm512_add_epi32(lane, _mm512_set1_epi32(static_cast<int>(i)));
        const __m512i at = _mm512_mullo_epi32(index, _mm512_set1_epi32(kFloats));
        const __m512 qx = _mm512_mask_i32gather_ps(zero, valid, at, base, 4);
        const __m512 qy = _mm512_mask_i32gather_ps(zero, valid, at, base + 1, 4);
        const __m512 qz = _mm512_mask_i32gather_ps(zero, valid, at, base + 2, 4);
        // std::max({0, a, b}) lane by lane, as vector selects.
        const __m512 aboveZ = qz - lastZ, belowZ = zero - qz;
        const __m512 outZ = aboveZ < belowZ ? belowZ : aboveZ;
        const __m512 gapZ = outZ < zero ? zero : outZ;
        for (int half = 0; half < kHalves; ++half) {
            const __m512 lowY = _mm512_set1_ps(static_cast<float>(4 * half)), highY = _mm512_set1_ps(4.0f * half + 3);
            const __m512 aboveY = qy - highY, belowY = lowY - qy;
            const __m512 outY = aboveY < belowY ? belowY : aboveY;
            const __m512 gapY = outY < zero ? zero : outY;
            const __m512 limit = reach2 - gapY * gapY - gapZ * gapZ;
            for (int x = 0; x < kLeafDim; ++x) {
                const __m512 dx = _mm512_set1_ps(static_cast<float>(x)) - qx;
                const __mmask16 in = _mm512_mask_cmp_ps_mask(valid, dx * dx, limit, _CMP_LE_OQ);
                const int l = half * kLeafDim + x;
                std::uint32_t* out = lists + static_cast<std::size_t>(l) * stride + count[l];
                _mm512_storeu_si512(out, _mm512_maskz_compress_epi32(in, index));
                count[l] += __builtin_popcount(in);
            }
        }
    }
    std::copy(std::begin(count), std::end(count), counts);
}
#endif

// slabLists, or slabLists16 where it is built, `compress` asks for it and the leaf has one
// normal group: the same lists either way.
void buildSlabLists(bool compress, const LeafPoints& reaching, const LeafGroups& groups, int group, float reach,
                    std::uint32_t* lists, std::size_t stride, int counts[kLists]) {
#ifdef VDBRECON_SPLAT_AVX512
    if (compress && groups.count == 1) {
        slabLists16(reaching, reach, lists, stride, counts);
        return;
    }
#else
    (void)compress;
#endif
    slabLists(reaching, groups, group, reach, lists, stride, counts);
}

// One point's terms for one vector of voxels: w += weight, wd += weight * distance to the
// point's plane, near = min(near, r^2). dy is the rows' y offsets (a vector, or one float for
// a whole row); both kernels use this, so they round alike.
template <bool TrackNearest, typename V, typename Y>
[[gnu::always_inline]] inline void addTerms(V& w, V& wd, V& near, const LocalPoint& p, float dx2, float ndx, Y dy,
                                            const V& dz2, const V& ndz, float invR2) {
    const V zero = {};
    const V r2 = (dx2 + dy * dy) + dz2;
    V t = 1.0f - r2 * invR2;
    t = t > zero ? t : zero;
    const V weight = t * t;
    w += weight;
    wd += weight * ((ndx + p.n[1] * dy) + ndz);
    if constexpr (TrackNearest) near = r2 < near ? r2 : near;
}

// Adds the listed points to every voxel of their slab halves, with V a Row (one row of 8
// voxels per vector) or a Row16 (two rows).
template <typename V, bool TrackNearest>
[[gnu::always_inline]] inline void addSlabs(GroupSums& sums, Row* nearest2, const LocalPoint* points,
                                            const std::uint32_t* lists, std::size_t capacity,
                                            const int counts[kLists], float invR2) {
    constexpr int kLanes = sizeof(V) / sizeof(float), kRowsPerVector = kLanes / kLeafDim;
    constexpr int kVectors = 4 / kRowsPerVector;  // per half slab
    V z, rowY;  // each lane's z, and its row's y within the vector
    for (int i = 0; i < kLanes; ++i) {
        z[i] = static_cast<float>(i % kLeafDim);
        rowY[i] = static_cast<float>(i / kLeafDim);
    }
    for (int half = 0; half < kHalves; ++half) {
        for (int x = 0; x < kLeafDim; ++x) {
            auto rowOf = [&](int k) { return x * kLeafDim + 4 * half + kRowsPerVector * k; };
            V w[kVectors], wd[kVectors], near[kVectors];
            for (int k = 0; k < kVectors; ++k) {
                std::memcpy(&w[k], &sums.w[rowOf(k)], sizeof(V));
                std::memcpy(&wd[k], &sums.wd[rowOf(k)], sizeof(V));
                if constexpr (TrackNearest) std::memcpy(&near[k], &nearest2[rowOf(k)], sizeof(V));
            }
            const int l = half * kLeafDim + x;
            const std::uint32_t* list = lists + static_cast<std::size_t>(l) * capacity;
            for (int j = 0; j < counts[l]; ++j) {
                const LocalPoint& p = points[list[j]];
                const float dx = static_cast<float>(x) - p.q[0];
                const float dx2 = dx * dx, ndx = p.n[0] * dx;
                const V dz = z - p.q[2];
                const V dz2 = dz * dz, ndz = p.n[2] * dz;
                for (int k = 0; k < kVectors; ++k) {
                    const float y = static_cast<float>(rowOf(k) - x * kLeafDim);
                    if constexpr (kRowsPerVector == 1) {
                        addTerms<TrackNearest>(w[k], wd[k], near[k], p, dx2, ndx, y - p.q[1], dz2, ndz, invR2);
                    } else {
                        const V dy = (rowY + y) - p.q[1];
                        addTerms<TrackNearest>(w[k], wd[k], near[k], p, dx2, ndx, dy, dz2, ndz, invR2);
                    }
                }
            }
            for (int k = 0; k < kVectors; ++k) {
                std::memcpy(&sums.w[rowOf(k)], &w[k], sizeof(V));
                std::memcpy(&sums.wd[rowOf(k)], &wd[k], sizeof(V));
                if constexpr (TrackNearest) std::memcpy(&nearest2[rowOf(k)], &near[k], sizeof(V));
            }
        }
    }
}

// On x86-64 the 8-lane kernel is also built for x86-64-v3 (AVX2) and the 16-lane one for
// x86-64-v4 (AVX-512), each picked at run time; the kernels are inlined into these builds.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define VDBRECON_SPLAT_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#define VDBRECON_SPLAT_WIDE_CLONES __attribute__((target_clones("arch=x86-64-v4", "default")))
#else
#define VDBRECON_SPLAT_CLONES
#define VDBRECON_SPLAT_WIDE_CLONES
#endif

VDBRECON_SPLAT_CLONES
void accumulateSlabs8(GroupSums& sums, Row* nearest2, bool trackNearest, const LocalPoint* points,
                      const std::uint32_t* lists, std::size_t capacity, const int counts[kLists], float invR2) {
    if (trackNearest) {
        addSlabs<Row, true>(sums, nearest2, points, lists, capacity, counts, invR2);
    } else {
        addSlabs<Row, false>(sums, nearest2, points, lists, capacity, counts, invR2);
    }
}

VDBRECON_SPLAT_WIDE_CLONES
void accumulateSlabs16(GroupSums& sums, Row* nearest2, bool trackNearest, const LocalPoint* points,
                       const std::uint32_t* lists, std::size_t capacity, const int counts[kLists], float invR2) {
    if (trackNearest) {
        addSlabs<Row16, true>(sums, nearest2, points, lists, capacity, counts, invR2);
    } else {
        addSlabs<Row16, false>(sums, nearest2, points, lists, capacity, counts, invR2);
    }
}

// The kernel's width for SplatSettings::simdLanes: 16 lanes where the CPU has AVX-512 (all of
// x86-64-v4), else 8.
int kernelLanes(int requested) {
    if (requested != 0) return requested;
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    __builtin_cpu_init();
    return __builtin_cpu_supports("x86-64-v4") ? 16 : 8;
#else
    return 8;
#endif
}

// The signed distance of one row of voxels from several normal groups (see Splat.h): each
// group's own weighted average D_g, combined as the union (min) over groups a of the
// intersection (max) of a with the groups convex to it, so that a convex crease is the max of
// its planes and a concave one their min. A group enters by its share s_g = w_g / (w_max / 2),
// capped at 1, so the value is continuous as groups come into reach. `present`: some weight.
// (Rows pass by reference: the default x86-64 ABI has no 32-byte vector registers.)
[[gnu::always_inline]] inline void combineGroups(const LeafSums& sums, const LeafGroups& groups, int row,
                                                 const Mask& present, Row& out) {
    const Row zero = {}, one = zero + 1.0f;
    Row D[kMaxGroups], S[kMaxGroups], M[kMaxGroups];
    Mask has[kMaxGroups];
    Row wmax = zero;
    for (int a = 0; a < groups.count; ++a) wmax = sums.group[a].w[row] > wmax ? sums.group[a].w[row] : wmax;
    const Row half = present ? 0.5f * wmax : one;
    for (int a = 0; a < groups.count; ++a) {
        const Row w = sums.group[a].w[row];
        has[a] = w > zero;
        D[a] = sums.group[a].wd[row] / (has[a] ? w : one);
        const Row s = w / half;
        S[a] = s < one ? s : one;
    }
    Row U = zero - INFINITY;
    for (int a = 0; a < groups.count; ++a) {
        Row m = D[a];
        for (int b = 0; b < groups.count; ++b) {
            if (!groups.convex[a][b]) continue;  // false for b == a
            const Row toward = D[a] + S[b] * (D[b] - D[a]);
            m = has[b] && toward > m ? toward : m;
        }
        M[a] = m;
        U = has[a] && m > U ? m : U;
    }
    Row best = U;
    for (int a = 0; a < groups.count; ++a) {
        const Row v = M[a] + (one - S[a]) * (U - M[a]);
        best = has[a] && v < best ? v : best;
    }
    out = present ? best : zero;
}

// A leaf's values (world units: voxels times h, clamped to the band W) and active mask (one
// 64-bit word per x) from its sums; false when no voxel is active. Built for each target like
// the kernel, since every step is a Row operation.
VDBRECON_SPLAT_CLONES
bool finishLeaf(const LeafSums& sums, const LeafGroups& groups, bool trackNearest, float W, float W2, float h,
                float background, float* values, std::uint64_t words[kLeafDim]) {
    const Row zero = {}, one = zero + 1.0f, Wf = zero + W;
    std::uint64_t any = 0;
    for (int x = 0; x < kLeafDim; ++x) {
        std::uint64_t word = 0;
        for (int y = 0; y < kLeafDim; ++y) {
            const int row = x * kLeafDim + y;
            Row sw = sums.group[0].w[row];
            for (int a = 1; a < groups.count; ++a) sw += sums.group[a].w[row];
            Mask on = sw > zero;
            if (trackNearest) on &= sums.nearest2[row] <= W2;
            Row d;
            if (groups.count == 1) {
                d = sums.group[0].wd[row] / (on ? sw : one);
            } else {
                combineGroups(sums, groups, row, on, d);
            }
            d = d < -Wf ? -Wf : d;
            d = d > Wf ? Wf : d;
            const Row v = on ? d * h : zero + background;
            std::memcpy(values + row * kLeafDim, &v, sizeof v);
            for (int z = 0; z < kLeafDim; ++z) word |= static_cast<std::uint64_t>(on[z] & 1) << (y * kLeafDim + z);
        }
        words[x] = word;
        any |= word;
    }
    return any != 0;
}

// The first bucket in [first, last) whose key is not below `key`, searched outward from
// `first` (exponentially, then by halves): cheap when it lies near, as the next column of
// cells near a leaf does; a search over all buckets would touch a score of distant ones.
Buffer<Bucket>::const_iterator gallop(Buffer<Bucket>::const_iterator first, Buffer<Bucket>::const_iterator last,
                                      std::uint64_t key) {
    std::ptrdiff_t step = 1;
    while (step < last - first && first[step - 1].key < key) {
        first += step;
        step *= 2;
    }
    return std::lower_bound(first, first + std::min(step, last - first), key,
                            [](const Bucket& b, std::uint64_t k) { return b.key < k; });
}

// Step 1's output for steps 2 and 3: the points' buckets in key order; the points in bucket
// order, relative to their cell, with their direction bins; and each bucket's box of the
// leaves its points reach (step 2), with reachCount[b + 1] the number of leaves in it.
struct BucketedPoints {
    Buffer<Bucket> buckets;
    Buffer<LocalPoint> points;
    Buffer<std::uint8_t> bins;
    Buffer<std::uint32_t> reachCount;
    Buffer<std::array<int, 6>> reachBox;
};

// Step 1: bucket the points by their own cell (a sort by (cell, point)), order each bucket by
// its points' values, then copy them in bucket order, relative to their cell, for sequential
// reads in step 3. Buffers (no zero-filling): every element is written by the parallel passes.
template <typename Layout>
void bucketPoints(const Layout& layout, const CellFrame& frame, std::span<const Vec3f> positions,
                  std::span<const Vec3f> normals, double invH, float reach, bool threaded, BucketedPoints& out) {
    using Entry = typename Layout::Entry;
    const std::size_t n = positions.size();
    Buffer<Entry> entries(n);
    detail::forRange(threaded, n, 8192, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            const int cell[3] = {cellOf(positions[i][0], invH), cellOf(positions[i][1], invH),
                                 cellOf(positions[i][2], invH)};
            entries[i] = layout.make(frame.key(cell), static_cast<std::uint32_t>(i));
        }
    });
    radixSort(threaded, layout, entries, frame.keyBits());
    for (std::size_t e = 0; e < n; ++e) {
        const std::uint64_t key = layout.key(entries[e]);
        if (e == 0 || key != layout.key(entries[e - 1])) {
            out.buckets.push_back({frame.gridKeyOf(key), static_cast<std::uint32_t>(e), 0, {}, {}, kMixedBins});
        }
        out.buckets.back().end = static_cast<std::uint32_t>(e + 1);
    }
    // The points go to bucket order from file order: reads in sequence and scattered writes,
    // which do not stall, rather than scattered reads (unsorted input made them a third of
    // this step). place[i]: point i's position in bucket order.
    Buffer<std::uint32_t> place(n);
    detail::forRange(threaded, n, 8192, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t e = r.begin(); e != r.end(); ++e) place[layout.point(entries[e])] = static_cast<std::uint32_t>(e);
    });
    entries = Buffer<Entry>();  // frees it (assigning {} would keep the capacity)
    out.points = Buffer<LocalPoint>(n);
    detail::forRange(threaded, n, 8192, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            LocalPoint p;
            for (int a = 0; a < 3; ++a) {
                // Relative to the point's own cell, the cell of its key.
                const int cell = cellOf(positions[i][a], invH);
                p.q[a] = static_cast<float>(positions[i][a] * invH - cell * kCellDim);
                p.n[a] = normals[i][a];
            }
            out.points[place[i]] = p;
        }
    });
    place = Buffer<std::uint32_t>();
    out.bins = Buffer<std::uint8_t>(n);
    out.reachCount = Buffer<std::uint32_t>(out.buckets.size() + 1);
    out.reachCount[0] = 0;
    out.reachBox = Buffer<std::array<int, 6>>(out.buckets.size());
    // A bucket's points in the order of the bits of their local coordinates and normals: every
    // sum is then made in an order that does not depend on the order of the input, so neither
    // does the grid (points with equal bits have equal terms).
    auto byBits = [](const LocalPoint& a, const LocalPoint& b) {
        std::array<std::uint32_t, 6> x, y;
        std::memcpy(x.data(), &a, sizeof a);
        std::memcpy(y.data(), &b, sizeof b);
        return x < y;
    };
    detail::forRange(threaded, out.buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t bi = r.begin(); bi != r.end(); ++bi) {
            Bucket& b = out.buckets[bi];
            const int cell[3] = {keyAxis(b.key, 42), keyAxis(b.key, 21), keyAxis(b.key, 0)};
            std::fill(std::begin(b.lo), std::end(b.lo), INFINITY);
            std::fill(std::begin(b.hi), std::end(b.hi), -INFINITY);
            for (std::uint32_t e = b.begin; e < b.end; ++e) {
                for (int a = 0; a < 3; ++a) {
                    b.lo[a] = std::min(b.lo[a], out.points[e].q[a]);
                    b.hi[a] = std::max(b.hi[a], out.points[e].q[a]);
                }
            }
            std::sort(out.points.begin() + b.begin, out.points.begin() + b.end, byBits);
            bool mixed = false;
            for (std::uint32_t e = b.begin; e < b.end; ++e) {
                const LocalPoint& p = out.points[e];
                out.bins[e] = directionBin(Vec3f{p.n[0], p.n[1], p.n[2]});
                mixed |= out.bins[e] != out.bins[b.begin];
            }
            b.bin = mixed ? kMixedBins : out.bins[b.begin];
            // Step 2: the leaves this bucket's points reach.
            std::uint32_t c = 1;
            for (int a = 0; a < 3; ++a) {
                out.reachBox[bi][2 * a] = (cell[a] * kCellDim + static_cast<int>(std::ceil(b.lo[a] - reach))) >> 3;
                out.reachBox[bi][2 * a + 1] = (cell[a] * kCellDim + static_cast<int>(std::floor(b.hi[a] + reach))) >> 3;
                c *= static_cast<std::uint32_t>(out.reachBox[bi][2 * a + 1] - out.reachBox[bi][2 * a] + 1);
            }
            out.reachCount[bi + 1] = c;
        }
    });
}

// The splat proper (no hole filling); the settings are checked by splatPoints. Once the points
// are copied into bucket order, `release` (when set) is called: the input is not read again.
openvdb::FloatGrid::Ptr splatOnce(std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                                  const Vec3d& origin, const SplatSettings& s,
                                  const std::function<void()>& release = {}) {
    const double h = s.voxelSize;
    // The kernel works in index units: voxel (i, j, k) sits at (i, j, k), a point at p / h.
    const double W = s.bandVoxels;
    const double R = s.radiusVoxels > 0 ? s.radiusVoxels : W + 1.0;
    const float reach = static_cast<float>(std::max(R, W));  // farthest voxel a point can influence
    // With R <= W a voxel has weight exactly when a point lies within R, so within the band.
    const bool trackNearest = R > W;
    const float invR2 = static_cast<float>(1.0 / (R * R));
    const int lanes = kernelLanes(s.simdLanes);
    // The 16-lane kernel on a CPU with AVX-512 (the 8-lane one keeps the scalar lists, so the
    // test that compares the two widths compares the two list builders too).
    const bool compressLists = lanes == 16 && kernelLanes(0) == 16;
    const float background = static_cast<float>(W * h);

    auto grid = openvdb::FloatGrid::create(background);
    openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(h);
    xform->postTranslate(openvdb::Vec3d(origin[0], origin[1], origin[2]));
    grid->setTransform(xform);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setName("surface");
    const std::size_t n = positions.size();
    if (n == 0) return grid;
    const double invH = 1.0 / h;
    const CellFrame frame = cellFrame(s.threaded, positions, invH, reach);
    BucketedPoints bucketed;
    const int pointBits = std::bit_width(n - 1);
    if (pointBits + frame.keyBits() <= 64) {
        bucketPoints(PackedLayout{pointBits}, frame, positions, normals, invH, reach, s.threaded, bucketed);
    } else {
        bucketPoints(WideLayout{}, frame, positions, normals, invH, reach, s.threaded, bucketed);
    }
    const Buffer<Bucket>& buckets = bucketed.buckets;
    const Buffer<LocalPoint>& points = bucketed.points;
    const Buffer<std::uint8_t>& pointBins = bucketed.bins;
    Buffer<std::uint32_t>& reachCount = bucketed.reachCount;
    const Buffer<std::array<int, 6>>& reachBox = bucketed.reachBox;
    if (release) release();
    // A bucket that reaches the same leaves as the one before it (often its neighbour along z)
    // adds no keys: the sort below would only drop them again.
    for (std::size_t b = 0; b < buckets.size(); ++b) {
        if (b > 0 && reachBox[b] == reachBox[b - 1]) reachCount[b + 1] = 0;
        reachCount[b + 1] += reachCount[b];
    }
    Buffer<std::uint64_t> leafKeys(reachCount.back());
    detail::forRange(s.threaded, buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t b = r.begin(); b != r.end(); ++b) {
            if (reachCount[b + 1] == reachCount[b]) continue;
            const auto& box = reachBox[b];
            std::uint32_t k = reachCount[b];
            for (int x = box[0]; x <= box[1]; ++x)
                for (int y = box[2]; y <= box[3]; ++y)
                    for (int z = box[4]; z <= box[5]; ++z) leafKeys[k++] = gridKey(x, y, z);
        }
    });
    sortKeys(s.threaded, leafKeys.begin(), leafKeys.end());
    leafKeys.erase(std::unique(leafKeys.begin(), leafKeys.end()), leafKeys.end());
    // The cells whose voxels lie within `reach` of a leaf: cell coordinates from
    // (8 l - reach) / 4 to (8 l + 7 + reach) / 4 along each axis, rounded down.
    const int reachVoxels = static_cast<int>(std::ceil(reach));
    const int cellsPerAxis = ((kLeafDim - 1 + 2 * reachVoxels) >> kCellShift) + 2;

    // Step 3: each leaf on its own, from the cells within reach in a fixed order (x, y, z, and
    // each cell in its bucket's order), so every sum is made in the same order for any number
    // of threads.
    const Row zero = {};
    std::vector<std::unique_ptr<Leaf>> built(leafKeys.size());
    detail::forRange(s.threaded, leafKeys.size(), 8, [&](const tbb::blocked_range<std::size_t>& r) {
        alignas(64) LeafSums sums;
        LeafPoints reaching;
        std::vector<const Bucket*> near(static_cast<std::size_t>(cellsPerAxis * cellsPerAxis * cellsPerAxis));
        for (std::size_t g = r.begin(); g != r.end(); ++g) {
            const int leaf[3] = {keyAxis(leafKeys[g], 42), keyAxis(leafKeys[g], 21), keyAxis(leafKeys[g], 0)};
            int lo[3], hi[3];
            for (int a = 0; a < 3; ++a) {
                lo[a] = (leaf[a] * kLeafDim - reachVoxels) >> kCellShift;
                hi[a] = (leaf[a] * kLeafDim + kLeafDim - 1 + reachVoxels) >> kCellShift;
            }
            int count = 0;
            // Keys with one (x, y) and z in [lo, hi] are contiguous in the sorted buckets, and
            // the columns come in increasing key order: each search starts where the last ended.
            Buffer<Bucket>::const_iterator it = buckets.cbegin();
            for (int x = lo[0]; x <= hi[0]; ++x)
                for (int y = lo[1]; y <= hi[1]; ++y) {
                    const std::uint64_t last = gridKey(x, y, hi[2]);
                    it = gallop(it, buckets.cend(), gridKey(x, y, lo[2]));
                    for (; it != buckets.cend() && it->key <= last; ++it) near[static_cast<std::size_t>(count++)] = &*it;
                }
            gatherLeafPoints(leaf, near.data(), count, points.data(), pointBins.data(), reach, reaching);
            if (reaching.size == 0) continue;
            const LeafGroups groups = leafGroups(reaching);
            const Row far = zero + INFINITY;
            if (trackNearest) std::fill(std::begin(sums.nearest2), std::end(sums.nearest2), far);
            // Room for 16 more entries per list: slabLists16 stores 16 at a time.
            const std::size_t capacity = reaching.size + 16;
            if (reaching.slabs.size() < kLists * capacity) reaching.slabs.resize(kLists * capacity);
            for (int a = 0; a < groups.count; ++a) {
                std::fill(std::begin(sums.group[a].w), std::end(sums.group[a].w), zero);
                std::fill(std::begin(sums.group[a].wd), std::end(sums.group[a].wd), zero);
                int counts[kLists];
                buildSlabLists(compressLists, reaching, groups, a, reach, reaching.slabs.data(), capacity, counts);
                (lanes == 16 ? accumulateSlabs16 : accumulateSlabs8)(sums.group[a], sums.nearest2, trackNearest,
                                                                    reaching.points.data(), reaching.slabs.data(),
                                                                    capacity, counts, invR2);
            }
            alignas(64) float values[Leaf::SIZE];
            std::uint64_t words[Leaf::SIZE / 64];
            if (!finishLeaf(sums, groups, trackNearest, static_cast<float>(W), static_cast<float>(W * W),
                            static_cast<float>(h), background, values, words)) {
                continue;
            }
            // A partial leaf: its buffer is allocated by data(), not filled with the background.
            auto out = std::make_unique<Leaf>(
                openvdb::PartialCreate(), openvdb::Coord(leaf[0] * kLeafDim, leaf[1] * kLeafDim, leaf[2] * kLeafDim),
                background, false);
            std::memcpy(out->buffer().data(), values, sizeof values);
            openvdb::util::NodeMask<3> mask;
            for (openvdb::Index w = 0; w < Leaf::SIZE / 64; ++w) mask.getWord<std::uint64_t>(w) = words[w];
            out->setValueMask(mask);
            built[g] = std::move(out);
        }
    });


    // Step 4: leaves join the tree in key order; then inactive voxels get their sign.
    openvdb::FloatTree& tree = grid->tree();
    for (auto& leaf : built) {
        if (leaf) tree.addLeaf(leaf.release());
    }
    openvdb::tools::signedFloodFill(tree, s.threaded);
    return grid;
}

// The settings of hole filling's wide splat (see fillHoles).
SplatSettings wideSettings(const SplatSettings& s) {
    SplatSettings wide = s;
    const double grow = 0.5 * s.fillHolesVoxels;
    wide.bandVoxels = s.bandVoxels + grow;
    wide.radiusVoxels = (s.radiusVoxels > 0 ? s.radiusVoxels : s.bandVoxels + 1.0) + grow;
    return wide;
}

// Checks the settings and the sizes, for both overloads of splatPoints.
void checkSplat(std::size_t positions, std::size_t normals, const SplatSettings& s) {
    if (positions != normals) throw InputError("splat: one normal per point is required");
    if (!(s.voxelSize > 0) || !(s.bandVoxels >= 1)) throw InputError("splat: voxel size must be > 0 and band >= 1 voxel");
    if (!(s.fillHolesVoxels >= 0)) throw InputError("splat: the hole size must be >= 0 voxels");
    if (s.simdLanes != 0 && s.simdLanes != 8 && s.simdLanes != 16) throw InputError("splat: SIMD lanes must be 0, 8 or 16");
    if (positions > 0xffffffffu) throw InputError("splat: more than 2^32 points; tile the input");
    // Each leaf looks up the cells within reach of it: a reach of thousands of voxels would
    // need billions of them.
    const SplatSettings wide = wideSettings(s);
    if (std::max(wide.bandVoxels, wide.radiusVoxels) > kMaxReachVoxels) {
        throw InputError("splat: the band, the radius and half the hole size add up to at most " +
                         std::to_string(static_cast<int>(kMaxReachVoxels)) + " voxels");
    }
}

// Holes: a second splat whose band and support are wider by half the hole size reaches
// across a hole from its rim, where the rim's tangent planes agree on a surface. It is
// used only where the fine splat has no value; its band holds every fine band voxel.
openvdb::FloatGrid::Ptr fillHoles(const openvdb::FloatGrid& fine, openvdb::FloatGrid::Ptr wide, const SplatSettings& s) {
    const float limit = static_cast<float>(s.bandVoxels * s.voxelSize);
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(wide->tree());
    const openvdb::FloatTree& fineTree = fine.tree();
    leaves.foreach(
        [&](Leaf& leaf, std::size_t) {
            const Leaf* f = fineTree.probeConstLeaf(leaf.origin());
            for (auto it = leaf.beginValueOn(); it; ++it) {
                if (f && f->isValueOn(it.pos())) {
                    it.setValue(f->getValue(it.pos()));
                } else {
                    it.setValue(std::clamp(*it, -limit, limit));
                }
            }
        },
        s.threaded);
    openvdb::tools::changeLevelSetBackground(leaves, limit, s.threaded);
    return wide;
}


// splatPoints for either overload: `release` (when set) is called once the last splat no
// longer reads the points.
openvdb::FloatGrid::Ptr splatChecked(std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                                     const Vec3d& origin, const SplatSettings& s,
                                     const std::function<void()>& release) {
    initializeOpenVdb();
    checkSplat(positions.size(), normals.size(), s);
    if (s.fillHolesVoxels == 0 || positions.empty()) return splatOnce(positions, normals, origin, s, release);
    openvdb::FloatGrid::Ptr fine = splatOnce(positions, normals, origin, s);
    return fillHoles(*fine, splatOnce(positions, normals, origin, wideSettings(s), release), s);
}

}  // namespace

openvdb::FloatGrid::Ptr splatPoints(std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                                    const Vec3d& origin, const SplatSettings& s) {
    return splatChecked(positions, normals, origin, s, {});
}

openvdb::FloatGrid::Ptr splatPoints(std::vector<Vec3f>&& positions, std::vector<Vec3f>&& normals, const Vec3d& origin,
                                    const SplatSettings& s) {
    std::vector<Vec3f> p = std::move(positions), n = std::move(normals);
    return splatChecked(p, n, origin, s, [&] {
        p = std::vector<Vec3f>();
        n = std::vector<Vec3f>();
    });
}

}  // namespace vdbrecon
