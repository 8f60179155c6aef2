// The splat's steps 1 and 2, and the look-ups of step 3: points into cells, the leaves they
// reach, the points that reach one leaf (SplatParts.h).

#include <algorithm>
#include <atomic>
#include <bit>
#include <climits>
#include <cmath>
#include <cstring>
#include <string>

#include "splat/SplatParts.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"

namespace vdbrecon::detail::splat {

namespace {

std::uint8_t directionBin(const Vec3f& n) {
    const float a[3] = {std::abs(n[0]), std::abs(n[1]), std::abs(n[2])};
    const int axis = a[0] >= a[1] && a[0] >= a[2] ? 0 : (a[1] >= a[2] ? 1 : 2);
    // Thirds of the face: n[k] / |n[axis]| below -1/3, up to 1/3, above (no division).
    auto third = [&](int k) { return 3 * n[k] < -a[axis] ? 0 : (3 * n[k] <= a[axis] ? 1 : 2); };
    const int face = 2 * axis + (n[axis] < 0);
    return static_cast<std::uint8_t>(face * 9 + third((axis + 1) % 3) * 3 + third((axis + 2) % 3));
}

// The cell of index coordinate v = floor(p / h + shift), which must fit an int; and of p
// itself along axis a.
int cellOfIndex(double v) {
    return static_cast<int>(v) >> kCellShift;
}
int cellOf(float p, const Lattice& lattice, int a) {
    return cellOfIndex(std::floor(lattice.index(p, a)));
}

// The points' cells relative to the lowest cell along each axis, packed tight into keyBits()
// bits (x, then y, then z, as in gridKey): the radix sort's passes cover only these bits.
struct CellFrame {
    int lo[3];
    int bits[3];
    int keyBits() const { return bits[0] + bits[1] + bits[2]; }
    std::uint64_t key(const int cell[3]) const {
        return static_cast<std::uint64_t>(cell[0] - lo[0]) << (bits[1] + bits[2]) |
               static_cast<std::uint64_t>(cell[1] - lo[1]) << bits[2] |
               static_cast<std::uint64_t>(cell[2] - lo[2]);
    }
    std::uint64_t gridKeyOf(std::uint64_t key) const {
        const auto low = [&](std::uint64_t k, int b) {
            return static_cast<int>(k & ((std::uint64_t(1) << b) - 1));
        };
        return gridKey(static_cast<int>(key >> (bits[1] + bits[2])) + lo[0],
                       low(key >> bits[2], bits[1]) + lo[1], low(key, bits[2]) + lo[2]);
    }
};

// The frame of the points' cells. Throws InputError naming the first point that is not finite
// or lies so far from the origin (2^22 voxels, less `reach` and a leaf) that gridKey cannot
// hold the cells and leaves around it.
CellFrame cellFrame(bool threaded, std::span<const Vec3f> positions, const Lattice& lattice,
                    float reach) {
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
                    const double v = std::floor(lattice.index(positions[i][a], a));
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
                throw InputError(
                    "splat: point " + std::to_string(b.bad) + " at (" + std::to_string(p[0]) +
                    ", " + std::to_string(p[1]) + ", " + std::to_string(p[2]) +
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
    std::uint32_t point(Entry e) const {
        return static_cast<std::uint32_t>(e & ((std::uint64_t(1) << pointBits) - 1));
    }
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

// The first bucket in [first, last) whose key is not below `key`, searched outward from
// `first` (exponentially, then by halves): cheap when it lies near, as the next column of
// cells near a leaf does; a search over all buckets would touch a score of distant ones.
Buffer<Bucket>::const_iterator gallop(Buffer<Bucket>::const_iterator first,
                                      Buffer<Bucket>::const_iterator last, std::uint64_t key) {
    std::ptrdiff_t step = 1;
    while (step < last - first && first[step - 1].key < key) {
        first += step;
        step *= 2;
    }
    return std::lower_bound(first, first + std::min(step, last - first), key,
                            [](const Bucket& b, std::uint64_t k) { return b.key < k; });
}

// Each bucket's bounds, direction bins and stretch, and (step 2) its box of the leaves within
// `reach` times its stretch.
void finishBuckets(bool threaded, float reach, BucketedPoints& out) {
    out.bins = Buffer<std::uint8_t>(out.points.size());
    out.reachCount = Buffer<std::uint32_t>(out.buckets.size() + 1);
    out.reachCount[0] = 0;
    out.reachBox = Buffer<std::array<int, 6>>(out.buckets.size());
    detail::forRange(
        threaded, out.buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t bi = r.begin(); bi != r.end(); ++bi) {
                Bucket& b = out.buckets[bi];
                const int cell[3] = {keyAxis(b.key, 42), keyAxis(b.key, 21), keyAxis(b.key, 0)};
                std::fill(std::begin(b.lo), std::end(b.lo), INFINITY);
                std::fill(std::begin(b.hi), std::end(b.hi), -INFINITY);
                bool mixed = false;
                b.stretch = 1;
                for (std::uint32_t e = b.begin; e < b.end; ++e) {
                    const LocalPoint& p = out.points[e];
                    for (int a = 0; a < 3; ++a) {
                        b.lo[a] = std::min(b.lo[a], p.q[a]);
                        b.hi[a] = std::max(b.hi[a], p.q[a]);
                    }
                    b.stretch = std::max(b.stretch, p.stretch);
                    out.bins[e] = directionBin(Vec3f{p.n[0], p.n[1], p.n[2]});
                    mixed |= out.bins[e] != out.bins[b.begin];
                }
                b.bin = mixed ? kMixedBins : out.bins[b.begin];
                // Step 2: the leaves this bucket's points reach.
                std::uint32_t c = 1;
                const float own = reach * b.stretch;
                for (int a = 0; a < 3; ++a) {
                    out.reachBox[bi][2 * a] =
                        (cell[a] * kCellDim + static_cast<int>(std::ceil(b.lo[a] - own))) >> 3;
                    out.reachBox[bi][2 * a + 1] =
                        (cell[a] * kCellDim + static_cast<int>(std::floor(b.hi[a] + own))) >> 3;
                    c *= static_cast<std::uint32_t>(out.reachBox[bi][2 * a + 1] -
                                                    out.reachBox[bi][2 * a] + 1);
                }
                out.reachCount[bi + 1] = c;
            }
        });
}

// Step 1: bucket the points by their own cell (a sort by (cell, point)), order each bucket by
// its points' values, then copy them in bucket order, relative to their cell, for sequential
// reads in step 3. Buffers (no zero-filling): every element is written by the parallel passes.
template <typename Layout>
void bucketInLayout(const Layout& layout, const CellFrame& frame, std::span<const Vec3f> positions,
                    std::span<const Vec3f> normals, const Lattice& lattice, float reach,
                    bool threaded, BucketedPoints& out) {
    using Entry = typename Layout::Entry;
    const std::size_t n = positions.size();
    Buffer<Entry> entries(n);
    detail::forRange(threaded, n, 8192, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            const int cell[3] = {cellOf(positions[i][0], lattice, 0),
                                 cellOf(positions[i][1], lattice, 1),
                                 cellOf(positions[i][2], lattice, 2)};
            entries[i] = layout.make(frame.key(cell), static_cast<std::uint32_t>(i));
        }
    });
    detail::radixSort(threaded, entries, frame.keyBits(),
                      [&](const Entry& e) { return layout.key(e); });
    for (std::size_t e = 0; e < n; ++e) {
        const std::uint64_t key = layout.key(entries[e]);
        if (e == 0 || key != layout.key(entries[e - 1])) {
            out.buckets.push_back(
                {frame.gridKeyOf(key), static_cast<std::uint32_t>(e), 0, {}, {}, kMixedBins, 1.0f});
        }
        out.buckets.back().end = static_cast<std::uint32_t>(e + 1);
    }
    // The points go to bucket order from file order: reads in sequence and scattered writes,
    // which do not stall, rather than scattered reads (which stall on unsorted input).
    // place[i]: point i's position in bucket order.
    Buffer<std::uint32_t> place(n);
    detail::forRange(threaded, n, 8192, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t e = r.begin(); e != r.end(); ++e)
            place[layout.point(entries[e])] = static_cast<std::uint32_t>(e);
    });
    entries = Buffer<Entry>();  // frees it (assigning {} would keep the capacity)
    out.points = Buffer<LocalPoint>(n);
    detail::forRange(threaded, n, 8192, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            LocalPoint p;
            for (int a = 0; a < 3; ++a) {
                // Relative to the point's own cell, the cell of its key.
                const int cell = cellOf(positions[i][a], lattice, a);
                p.q[a] = static_cast<float>(lattice.index(positions[i][a], a) - cell * kCellDim);
                p.n[a] = normals[i][a];
            }
            p.k = 0;  // step 1b's
            p.noisy = 1;
            p.aniso[0] = p.aniso[1] = 0;
            p.stretch = 1;
            out.points[place[i]] = p;
        }
    });
    place = Buffer<std::uint32_t>();
    // A bucket's points in the order of the bits of their local coordinates and normals: every
    // sum is then made in an order that does not depend on the order of the input, so neither
    // does the grid (points with equal bits have equal terms, curvature included).
    auto byBits = [](const LocalPoint& a, const LocalPoint& b) {
        std::array<std::uint32_t, 6> x, y;
        static_assert(sizeof x == sizeof a.q + sizeof a.n);
        std::memcpy(x.data(), a.q, sizeof a.q);
        std::memcpy(x.data() + 3, a.n, sizeof a.n);
        std::memcpy(y.data(), b.q, sizeof b.q);
        std::memcpy(y.data() + 3, b.n, sizeof b.n);
        return x < y;
    };
    detail::forRange(
        threaded, out.buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t bi = r.begin(); bi != r.end(); ++bi) {
                const Bucket& b = out.buckets[bi];
                std::sort(out.points.begin() + b.begin, out.points.begin() + b.end, byBits);
            }
        });
    finishBuckets(threaded, reach, out);
}

}  // namespace

void bucketPoints(bool threaded, std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                  const Lattice& lattice, float reach, float farthest, BucketedPoints& out) {
    const CellFrame frame = cellFrame(threaded, positions, lattice, farthest);
    const int pointBits = std::bit_width(positions.size() - 1);
    if (pointBits + frame.keyBits() <= 64) {
        bucketInLayout(PackedLayout{pointBits}, frame, positions, normals, lattice, reach, threaded,
                       out);
    } else {
        bucketInLayout(WideLayout{}, frame, positions, normals, lattice, reach, threaded, out);
    }
}

void dropPoints(bool threaded, const Buffer<std::uint8_t>& keep, float reach, BucketedPoints& out) {
    if (keep.empty()) {
        finishBuckets(threaded, reach, out);
        return;
    }
    std::size_t kept = 0, buckets = 0;
    for (const Bucket& b : out.buckets) {
        const auto begin = static_cast<std::uint32_t>(kept);
        for (std::uint32_t i = b.begin; i < b.end; ++i) {
            if (keep[i]) out.points[kept++] = out.points[i];
        }
        if (kept > begin) {
            out.buckets[buckets++] = {b.key,      begin, static_cast<std::uint32_t>(kept), {}, {},
                                      kMixedBins, 1.0f};
        }
    }
    out.points.resize(kept);
    out.buckets.resize(buckets);
    finishBuckets(threaded, reach, out);
}

Buffer<std::uint64_t> reachedLeaves(bool threaded, BucketedPoints& bucketed) {
    const Buffer<Bucket>& buckets = bucketed.buckets;
    Buffer<std::uint32_t>& reachCount = bucketed.reachCount;
    const Buffer<std::array<int, 6>>& reachBox = bucketed.reachBox;
    // A bucket that reaches the same leaves as the one before it (often its neighbour along z)
    // adds no keys: the sort below would only drop them again.
    for (std::size_t b = 0; b < buckets.size(); ++b) {
        if (b > 0 && reachBox[b] == reachBox[b - 1]) reachCount[b + 1] = 0;
        reachCount[b + 1] += reachCount[b];
    }
    Buffer<std::uint64_t> leafKeys(reachCount.back());
    detail::forRange(threaded, buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t b = r.begin(); b != r.end(); ++b) {
            if (reachCount[b + 1] == reachCount[b]) continue;
            const auto& box = reachBox[b];
            std::uint32_t k = reachCount[b];
            for (int x = box[0]; x <= box[1]; ++x)
                for (int y = box[2]; y <= box[3]; ++y)
                    for (int z = box[4]; z <= box[5]; ++z) leafKeys[k++] = gridKey(x, y, z);
        }
    });
    // Sorted by a radix sort on the leaves' own frame (a CellFrame of leaf coordinates, each
    // axis in only the bits the leaves span): the same order as the keys', in a few linear
    // passes. Stretched buckets reach dozens of leaves each, and a comparison sort of so many
    // keys is a cost of its own.
    CellFrame leaves{{INT_MAX, INT_MAX, INT_MAX}, {0, 0, 0}};
    int hi[3] = {INT_MIN, INT_MIN, INT_MIN};
    for (const auto& box : reachBox) {
        for (int a = 0; a < 3; ++a) {
            leaves.lo[a] = std::min(leaves.lo[a], box[2 * a]);
            hi[a] = std::max(hi[a], box[2 * a + 1]);
        }
    }
    if (!leafKeys.empty()) {
        for (int a = 0; a < 3; ++a)
            leaves.bits[a] = std::bit_width(static_cast<unsigned>(hi[a] - leaves.lo[a]));
        detail::radixSort(threaded, leafKeys, leaves.keyBits(), [&](std::uint64_t k) {
            const int leaf[3] = {keyAxis(k, 42), keyAxis(k, 21), keyAxis(k, 0)};
            return leaves.key(leaf);
        });
    }
    leafKeys.erase(std::unique(leafKeys.begin(), leafKeys.end()), leafKeys.end());
    return leafKeys;
}

Buffer<float> leafStretches(bool threaded, const BucketedPoints& bucketed,
                            const Buffer<std::uint64_t>& leafKeys) {
    // Positive floats order as their bits do: the largest is an integer max, the same for
    // any order of the updates.
    std::vector<std::atomic<std::uint32_t>> most(leafKeys.size());
    const std::uint32_t one = std::bit_cast<std::uint32_t>(1.0f);
    for (auto& m : most) m.store(one, std::memory_order_relaxed);
    const Buffer<Bucket>& buckets = bucketed.buckets;
    detail::forRange(threaded, buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t b = r.begin(); b != r.end(); ++b) {
            if (!(buckets[b].stretch > 1.0f)) continue;
            const std::uint32_t bits = std::bit_cast<std::uint32_t>(buckets[b].stretch);
            const auto& box = bucketed.reachBox[b];
            for (int x = box[0]; x <= box[1]; ++x)
                for (int y = box[2]; y <= box[3]; ++y) {
                    // The leaves of one (x, y) column are contiguous in key order.
                    auto it =
                        std::lower_bound(leafKeys.begin(), leafKeys.end(), gridKey(x, y, box[4]));
                    for (; it != leafKeys.end() && *it <= gridKey(x, y, box[5]); ++it) {
                        std::atomic<std::uint32_t>& m = most[it - leafKeys.begin()];
                        std::uint32_t seen = m.load(std::memory_order_relaxed);
                        while (seen < bits && !m.compare_exchange_weak(seen, bits)) {
                        }
                    }
                }
        }
    });
    Buffer<float> out(leafKeys.size());
    for (std::size_t g = 0; g < out.size(); ++g)
        out[g] = std::bit_cast<float>(most[g].load(std::memory_order_relaxed));
    return out;
}

// The cells whose voxels lie within `reach` of a leaf: cell coordinates from
// (8 l - reach) / 4 to (8 l + 7 + reach) / 4 along each axis, rounded down.
int nearCellsPerAxis(int reachVoxels) {
    return ((kLeafDim - 1 + 2 * reachVoxels) >> kCellShift) + 2;
}

int nearBuckets(const int leaf[3], const Buffer<Bucket>& buckets, int reachVoxels,
                std::vector<const Bucket*>& near) {
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = (leaf[a] * kLeafDim - reachVoxels) >> kCellShift;
        hi[a] = (leaf[a] * kLeafDim + kLeafDim - 1 + reachVoxels) >> kCellShift;
    }
    return bucketsInBox(lo, hi, buckets, near.data());
}

int bucketsInBox(const int lo[3], const int hi[3], const Buffer<Bucket>& buckets,
                 const Bucket** near) {
    int count = 0;
    // Keys with one (x, y) and z in [lo, hi] are contiguous in the sorted buckets, and the
    // columns come in increasing key order: each search starts where the last ended.
    Buffer<Bucket>::const_iterator it = buckets.cbegin();
    for (int x = lo[0]; x <= hi[0]; ++x)
        for (int y = lo[1]; y <= hi[1]; ++y) {
            const std::uint64_t last = gridKey(x, y, hi[2]);
            it = gallop(it, buckets.cend(), gridKey(x, y, lo[2]));
            for (; it != buckets.cend() && it->key <= last; ++it) near[count++] = &*it;
        }
    return count;
}

// How many of a bucket's points reach a leaf, as far as its bounds tell.
enum class BucketReach { None, Some, All };

// The shift from a bucket's cell-relative coordinates to the leaf at `leaf` (index units,
// relative to the leaf's origin), and whether none, some or all of its points pass
// reachesLeaf: the bounds' test decides for every point when it fails (None) or passes (All)
// on both bounds, since rounding is monotonic.
inline BucketReach bucketShift(const Bucket& b, const int leaf[3], float reach, float shift[3]) {
    bool misses = false, all = true;
    reach *= b.stretch;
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
inline bool reachesLeaf(const float q[3], float reach) {
    for (int a = 0; a < 3; ++a) {
        if (q[a] - reach > kLeafDim - 1 || q[a] + reach < 0) return false;
    }
    return true;
}

void gatherLeafPoints(const int leaf[3], const Bucket* const* near, int count,
                      const LocalPoint* points, const std::uint8_t* pointBins, float reach,
                      LeafPoints& out) {
    std::size_t most = 0;
    for (int c = 0; c < count; ++c) most += near[c]->end - near[c]->begin;
    // Written by index; the vectors only grow, so a leaf allocates nothing.
    if (out.points.size() < most) {
        out.points.resize(most);
        out.quadrics.resize(most);
        out.bins.resize(most);
    }
    std::size_t k = 0;
    std::uint32_t only = kMixedBins;
    out.oneBin = true;
    for (int c = 0; c < count; ++c) {
        float shift[3];
        const BucketReach reached = bucketShift(*near[c], leaf, reach, shift);
        if (reached == BucketReach::None) continue;
        out.oneBin = out.oneBin && near[c]->bin != kMixedBins &&
                     (only == kMixedBins || near[c]->bin == only);
        only = near[c]->bin;
        const bool all = reached == BucketReach::All;
        for (std::uint32_t i = near[c]->begin; i < near[c]->end; ++i) {
            LocalPoint& p = out.points[k];
            for (int a = 0; a < 3; ++a) {
                p.q[a] = points[i].q[a] + shift[a];
                p.n[a] = points[i].n[a];
            }
            p.k = points[i].k;
            p.noisy = points[i].noisy;
            p.aniso[0] = points[i].aniso[0];
            p.aniso[1] = points[i].aniso[1];
            p.stretch = points[i].stretch;
            out.bins[k] = pointBins[i];
            const bool reaches = all || reachesLeaf(p.q, reach * p.stretch);
            if (reaches) out.quadrics[k] = pointQuadric(p);
            k += reaches;
        }
    }
    out.size = k;
}

}  // namespace vdbrecon::detail::splat
