#include "vdbrecon/engine/Normals.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <nanoflann.hpp>
#include <numeric>
#include <span>
#include <vector>

#include "pipeline/Settings.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"

namespace vdbrecon {

namespace {

// nanoflann's dataset interface over the cloud's float positions.
struct CloudAdaptor {
    const PointCloud& cloud;
    std::size_t kdtree_get_point_count() const { return cloud.size(); }
    float kdtree_get_pt(std::size_t i, std::size_t dim) const { return cloud.positions[i][dim]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
        return false;
    }
};

using KdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor>,
                                        CloudAdaptor, 3, std::uint32_t>;

// The squared distance as every user of the lists computes it: float, summed over x, y, z.
inline float distance2(const Vec3f& p, const Vec3f& q) {
    float d = 0.0f;
    for (int axis = 0; axis < 3; ++axis) {
        const float diff = p[axis] - q[axis];
        d += diff * diff;
    }
    return d;
}

// The lists of the points `queries` (all of them when empty) by the k-d tree: the point
// itself, then the others by distance and index. nanoflann orders equal distances as its
// tree meets them, so a coincident point could come before the point itself, or push it off
// the list: its k + 1 nearest are taken and put in that order.
void treeNeighbours(const PointCloud& cloud, const std::vector<std::uint32_t>& queries,
                    NeighbourGraph& g, bool threaded) {
    const std::size_t n = cloud.size(), k = g.k;
    const CloudAdaptor adaptor{cloud};
    // Leaves of 16 points suit k = 16 queries better than nanoflann's default of 10.
    const KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    // k + 1 found, so that k - 1 others remain even where equal points hide the point itself.
    const std::size_t want = std::min(n, k + 1);
    // All queries go in the tree's leaf order (its index permutation), so that consecutive
    // queries walk the same nodes and points from cache, whatever the file's order; a subset
    // comes in its own order (the grid's, spatial too).
    const std::size_t count = queries.empty() ? n : queries.size();
    detail::forRange(threaded, count, 1024, [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<std::uint32_t> found(want);
        std::vector<float> dist(want);
        std::vector<std::pair<float, std::uint32_t>> others;
        for (std::size_t t = r.begin(); t != r.end(); ++t) {
            const std::size_t i = queries.empty() ? tree.vAcc[t] : queries[t];
            const std::size_t got =
                tree.knnSearch(cloud.positions[i].data(), want, found.data(), dist.data());
            others.clear();
            for (std::size_t j = 0; j < got; ++j) {
                if (found[j] == i) continue;
                others.emplace_back(distance2(cloud.positions[i], cloud.positions[found[j]]),
                                    found[j]);
            }
            std::sort(others.begin(), others.end());
            std::uint32_t* row = &g.index[i * k];
            row[0] = static_cast<std::uint32_t>(i);
            std::size_t j = 1;
            for (; j < k && j - 1 < others.size(); ++j) row[j] = others[j - 1].second;
            for (; j < k; ++j) row[j] = static_cast<std::uint32_t>(i);
        }
    });
}

// The grid search: the points in cubic cells of side s, sorted by cell (x, then y, then z),
// so that the 3 x 3 x 3 cells around a point's own are nine runs of the sorted points. A
// point's list from those candidates is exact when its last entry lies nearer than the
// nearest face of the block: every point outside lies farther. s is a multiple of the mean
// spacing h chosen so that on a surface the k - 1 nearest lie within about s, so most lists
// are exact. The points left (the edges of the data, sparser parts, outliers) get further
// passes with blocks of 5, 9, 17 and 33 cells a side; what is left after them (the points of
// crowded blocks: more than a cap of candidates, a spacing far below the mean, or outliers
// farther than that from all others) goes to the tree, or when only a few are left, against
// every point.
// Every path gives the lists findNeighbours() states, exactly (the (distance, index) order),
// so the graph does not depend on which one answered, nor on the thread count.
constexpr std::size_t kMostCandidates = 1024;
// The widest block the grid tries, in cells from a point's own (a block of 33 a side).
constexpr std::int64_t kWidestReach = 16;

// The squared distances in float, as distance2() makes them, and the index, packed so that
// integer order is (distance, index) order (non-negative floats order as their bits).
inline std::uint64_t rankKey(float d2, std::uint32_t index) {
    return (static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(d2)) << 32) | index;
}

// The `want` least of the `count` distinct keys, in order, into `out` (`keys` may be
// reordered). For a few dozen keys, each key's rank among them, without branches, which
// costs less than a sort whose comparisons the CPU cannot predict; built for AVX2 and
// AVX-512 too, where the comparisons go eight or sixteen at a time. The ranks are of the
// distances alone (the keys' high halves, half the width) where none of the least `want`
// equals another: then each of them has its own rank below `want`. Where two are equal (a
// regular lattice), the whole keys rank again.
//
// Up to kRankedKeys keys are ranked where the CPU compares sixteen at a time (AVX-512), else
// up to kRankedNarrow: the ranks cost count^2 / lanes, a selection about count with
// mispredicted branches, and on AVX-512 the ranks stay the cheaper up to about 128 keys. Real
// scans' queries often have more than 48 candidates (docs/benchmarks.md).
constexpr std::size_t kRankedKeys = 128;
constexpr std::size_t kRankedNarrow = 48;
std::size_t rankedKeys() {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    static const bool wide = __builtin_cpu_supports("x86-64-v4");
    return wide ? kRankedKeys : kRankedNarrow;
#else
    return kRankedNarrow;
#endif
}
// Built for AVX2 and AVX-512 too, picked at run time (not under ThreadSanitizer, which
// instruments the clones' resolvers before its runtime exists).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_THREAD__)
#define VDBRECON_NORMALS_CLONES \
    __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define VDBRECON_NORMALS_CLONES
#endif
VDBRECON_NORMALS_CLONES
void leastKeys(std::uint64_t* keys, std::size_t count, std::size_t want, std::uint64_t* out,
               std::size_t ranked) {
    // The ranks would cost count^2; and `filled` below has a bit per rank below `want`.
    if (count > ranked || want >= 64) {
        std::nth_element(keys, keys + (want - 1), keys + count);
        std::sort(keys, keys + want);
        std::copy(keys, keys + want, out);
        return;
    }
    // Each key against all at once (a row of ranks, no sum across lanes), over a row padded
    // to whole vectors with distances no key is above.
    constexpr std::size_t kRow = 16;
    const std::size_t row = (count + kRow - 1) / kRow * kRow;
    alignas(64) std::uint32_t distance[kRankedKeys], index[kRankedKeys], rank[kRankedKeys];
    for (std::size_t j = 0; j < row; ++j) {
        distance[j] = j < count ? static_cast<std::uint32_t>(keys[j] >> 32) : 0xffffffffu;
        index[j] = j < count ? static_cast<std::uint32_t>(keys[j]) : 0u;
        rank[j] = 0;
    }
    for (std::size_t l = 0; l < count; ++l) {
        const std::uint32_t d = distance[l];
        for (std::size_t j = 0; j < row; ++j) rank[j] += d < distance[j];
    }
    // Each key into the place of its rank, without branches (which of them rank below `want`
    // is unpredictable); ranks are below count, so every place exists.
    alignas(64) std::uint64_t placed[kRankedKeys];
    std::uint64_t filled = 0;
    std::size_t kept = 0;
    for (std::size_t j = 0; j < count; ++j) {
        const bool least = rank[j] < want;
        placed[rank[j]] = keys[j];
        filled |= least ? std::uint64_t{1} << rank[j] : 0;
        kept += least;
    }
    if (kept != want || filled != (std::uint64_t{1} << want) - 1) {
        // Equal distances share a rank: a key's place among the whole keys is its rank plus
        // the keys of the same distance and a lower index. Only keys of rank below `want`
        // can have a place below it.
        for (std::size_t j = 0; j < count; ++j) {
            if (rank[j] >= want) continue;
            const std::uint32_t d = distance[j], own = index[j];
            std::uint32_t ties = 0;
            for (std::size_t l = 0; l < row; ++l) ties += (distance[l] == d) & (index[l] < own);
            const std::size_t place = rank[j] + ties;
            if (place < want) placed[place] = keys[j];
        }
    }
    std::copy(placed, placed + want, out);
}

// The candidates j < m within `limit` (a squared distance) of q, other than the point `self`,
// as keys rankKey(distance, id[j]) in candidate order, into `out` (room for m + 8 keys);
// returns how many. The distance is distance2()'s, operation for operation (no fused
// multiply-add), so that every path ranks alike.
constexpr std::uint32_t kNoPoint = 0xffffffffu;
struct Candidates {
    const float *x, *y, *z;
    const std::uint32_t* id;
    std::size_t m;
};
std::size_t nearKeysScalar(const Candidates& c, std::size_t from, const float q[3], float limit,
                           std::uint32_t self, std::uint64_t* out) {
    std::size_t count = 0;
    for (std::size_t j = from; j < c.m; ++j) {
        float d = 0.0f;
        const float ex = q[0] - c.x[j], ey = q[1] - c.y[j], ez = q[2] - c.z[j];
        d += ex * ex;
        d += ey * ey;
        d += ez * ez;
        out[count] = rankKey(d, c.id[j]);
        count += (d <= limit) & (c.id[j] != self);
    }
    return count;
}

#if defined(__x86_64__) && defined(__GNUC__)
// For each 8-bit mask, the lanes it keeps, first: the permutation that packs them.
struct PackTable {
    alignas(32) std::uint32_t lanes[256][8];
    constexpr PackTable() : lanes{} {
        for (unsigned mask = 0; mask < 256; ++mask) {
            unsigned at = 0;
            for (unsigned lane = 0; lane < 8; ++lane) {
                if (mask & (1u << lane)) lanes[mask][at++] = lane;
            }
            for (; at < 8; ++at) lanes[mask][at] = 0;
        }
    }
};
constexpr PackTable kPack;

// Eight candidates at a time: their distances, the mask of those kept, and the kept ones'
// keys packed to the front (a permutation from kPack), stored eight at a time.
__attribute__((target("avx2"))) std::size_t nearKeysAvx2(const Candidates& c, const float q[3],
                                                         float limit, std::uint32_t self,
                                                         std::uint64_t* out) {
    const __m256 qx = _mm256_set1_ps(q[0]), qy = _mm256_set1_ps(q[1]), qz = _mm256_set1_ps(q[2]);
    const __m256 bound = _mm256_set1_ps(limit);
    const __m256i me = _mm256_set1_epi32(static_cast<int>(self));
    std::size_t count = 0, j = 0;
    for (; j + 8 <= c.m; j += 8) {
        const __m256 ex = _mm256_sub_ps(qx, _mm256_loadu_ps(c.x + j));
        const __m256 ey = _mm256_sub_ps(qy, _mm256_loadu_ps(c.y + j));
        const __m256 ez = _mm256_sub_ps(qz, _mm256_loadu_ps(c.z + j));
        const __m256 d = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(ex, ex), _mm256_mul_ps(ey, ey)),
                                       _mm256_mul_ps(ez, ez));
        const __m256i id = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(c.id + j));
        const int near = _mm256_movemask_ps(_mm256_cmp_ps(d, bound, _CMP_LE_OQ));
        const int same = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(id, me)));
        const unsigned mask = static_cast<unsigned>(near & ~same);
        const __m256i pack = _mm256_load_si256(reinterpret_cast<const __m256i*>(kPack.lanes[mask]));
        const __m256i pd = _mm256_permutevar8x32_epi32(_mm256_castps_si256(d), pack);
        const __m256i pi = _mm256_permutevar8x32_epi32(id, pack);
        // (index, distance) pairs are the keys, little-endian: lanes 0-3, then 4-7.
        const __m256i low = _mm256_unpacklo_epi32(pi, pd), high = _mm256_unpackhi_epi32(pi, pd);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + count),
                            _mm256_permute2x128_si256(low, high, 0x20));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + count + 4),
                            _mm256_permute2x128_si256(low, high, 0x31));
        count += static_cast<std::size_t>(__builtin_popcount(mask));
    }
    return count + nearKeysScalar(c, j, q, limit, self, out + count);
}

// Sixteen at a time where the CPU has AVX-512: the kept keys packed in order (vpcompressq),
// eight per store, so the same keys in the same order as nearKeysAvx2's.
__attribute__((target("avx512f"))) std::size_t nearKeysAvx512(const Candidates& c, const float q[3],
                                                              float limit, std::uint32_t self,
                                                              std::uint64_t* out) {
    const __m512 qx = _mm512_set1_ps(q[0]), qy = _mm512_set1_ps(q[1]), qz = _mm512_set1_ps(q[2]);
    const __m512 bound = _mm512_set1_ps(limit);
    const __m512i me = _mm512_set1_epi32(static_cast<int>(self));
    // Keys (index, distance) little-endian: lanes 0-7 interleaved, then 8-15.
    const __m512i lowLanes =
        _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
    const __m512i highLanes =
        _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
    std::size_t count = 0, j = 0;
    for (; j + 16 <= c.m; j += 16) {
        const __m512 ex = _mm512_sub_ps(qx, _mm512_loadu_ps(c.x + j));
        const __m512 ey = _mm512_sub_ps(qy, _mm512_loadu_ps(c.y + j));
        const __m512 ez = _mm512_sub_ps(qz, _mm512_loadu_ps(c.z + j));
        const __m512 d = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(ex, ex), _mm512_mul_ps(ey, ey)),
                                       _mm512_mul_ps(ez, ez));
        const __m512i id = _mm512_loadu_si512(c.id + j);
        const __mmask16 keep =
            _mm512_cmp_ps_mask(d, bound, _CMP_LE_OQ) & _mm512_cmpneq_epi32_mask(id, me);
        const __m512i low = _mm512_permutex2var_epi32(id, lowLanes, _mm512_castps_si512(d));
        const __m512i high = _mm512_permutex2var_epi32(id, highLanes, _mm512_castps_si512(d));
        const auto first = static_cast<__mmask8>(keep), second = static_cast<__mmask8>(keep >> 8);
        _mm512_storeu_si512(out + count, _mm512_maskz_compress_epi64(first, low));
        count += static_cast<std::size_t>(__builtin_popcount(first));
        _mm512_storeu_si512(out + count, _mm512_maskz_compress_epi64(second, high));
        count += static_cast<std::size_t>(__builtin_popcount(second));
    }
    return count + nearKeysScalar(c, j, q, limit, self, out + count);
}
#endif

std::size_t nearKeys(const Candidates& c, const float q[3], float limit, std::uint32_t self,
                     std::uint64_t* out) {
#if defined(__x86_64__) && defined(__GNUC__)
    static const bool avx512 = __builtin_cpu_supports("avx512f");
    static const bool avx2 = __builtin_cpu_supports("avx2");
    if (avx512) return nearKeysAvx512(c, q, limit, self, out);
    if (avx2) return nearKeysAvx2(c, q, limit, self, out);
#endif
    return nearKeysScalar(c, 0, q, limit, self, out);
}

// The points in cubic cells of side `s` from `lo`, sorted by (cell, index), cells ordered by
// x, then y, then z: the cells (x, y, z - r .. z + r) are one run of the sorted points, so a
// block of cells around a point's own is (2 r + 1)^2 runs. The same order for any thread
// count.
struct CellGrid {
    double s = 0.0;
    Vec3f lo{};
    std::vector<std::uint64_t> keys;    // per cell
    std::vector<std::uint32_t> starts;  // per cell, its first sorted point; then the count
    std::vector<std::uint32_t> order;   // per sorted point, its index in the cloud
    std::vector<float> xs, ys, zs;      // per sorted point

    static std::uint64_t keyOf(std::int64_t x, std::int64_t y, std::int64_t z) {
        return static_cast<std::uint64_t>((x << 42) | (y << 21) | z);
    }
    std::int64_t coordinate(std::size_t c, int axis) const {
        return static_cast<std::int64_t>((keys[c] >> (42 - 21 * axis)) & 0x1fffff);
    }
    // Sorts a non-empty cloud into cells of side `side`, widened where `widen` and the cloud's
    // extent would need 2^20 cells or more a side. False, with nothing built, where `side` is
    // not positive and finite or (without `widen`) too narrow for the extent.
    bool build(const PointCloud& cloud, double side, bool widen, bool threaded) {
        const std::size_t n = cloud.size();
        if (!(side > 0) || !std::isfinite(side)) return false;
        const auto [low, high] = detail::localBounds(cloud);
        for (int a = 0; a < 3; ++a) {
            const double extent = double(high[a]) - low[a];
            if (widen) side = std::max(side, extent / double(1 << 19));
            if (!(extent / side < double(1 << 20))) return false;
        }
        s = side;
        lo = low;
        auto cellOf = [&](const Vec3f& p, int a) {
            return static_cast<std::int64_t>(std::floor((double(p[a]) - lo[a]) / s));
        };
        struct Entry {
            std::uint64_t key;
            std::uint32_t index;
        };
        Buffer<Entry> entries(n);
        detail::forRange(threaded, n, 4096, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t i = r.begin(); i != r.end(); ++i) {
                const Vec3f& p = cloud.positions[i];
                entries[i] = {keyOf(cellOf(p, 0), cellOf(p, 1), cellOf(p, 2)),
                              static_cast<std::uint32_t>(i)};
            }
        });
        // By (key, index): a stable sort of the entries, in index order, by the key with each
        // axis in only as many bits as its cells need (the same order as the key's).
        int bits[3];
        for (int a = 0; a < 3; ++a)
            bits[a] = std::bit_width(static_cast<std::uint64_t>(cellOf(high, a)));
        detail::radixSort(threaded, entries, bits[0] + bits[1] + bits[2], [&](const Entry& e) {
            constexpr std::uint64_t kAxis = 0x1fffff;
            return (e.key >> 42) << (bits[1] + bits[2]) | ((e.key >> 21) & kAxis) << bits[2] |
                   (e.key & kAxis);
        });
        xs.resize(n), ys.resize(n), zs.resize(n), order.resize(n);
        detail::forRange(threaded, n, 4096, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t t = r.begin(); t != r.end(); ++t) {
                order[t] = entries[t].index;
                const Vec3f& p = cloud.positions[order[t]];
                xs[t] = p[0], ys[t] = p[1], zs[t] = p[2];
            }
        });
        keys.clear(), starts.clear();
        for (std::size_t t = 0; t < n; ++t) {
            if (t == 0 || entries[t].key != keys.back()) {
                keys.push_back(entries[t].key);
                starts.push_back(static_cast<std::uint32_t>(t));
            }
        }
        starts.push_back(static_cast<std::uint32_t>(n));
        return true;
    }
    // Where the runs of the last cell a task asked for began, per (dx, dy) and reach: the
    // next cell's runs begin at or a little after them, so a search from there costs a few
    // steps where one over all cells costs twenty branches the CPU cannot predict.
    struct Hints {
        std::array<std::vector<std::size_t>, 8> at;
    };
    // The first cell at or after `key`, searched from `hint` outward.
    std::size_t firstCell(std::uint64_t key, std::size_t hint) const {
        const std::size_t n = keys.size();
        std::size_t from = 0, hi = n, step = 1;
        if (hint < n && keys[hint] < key) {
            // Forward in doubling steps: the answer lies at or past `from` and at or before the
            // first key tried that is not less.
            from = hint + 1;
            while (from + step - 1 < n && keys[from + step - 1] < key) from += step, step *= 2;
            hi = std::min(n, from + step);
        } else {
            // Backward: keys[hi] is not less (or hi = n).
            hi = std::min(hint, n);
            while (hi >= step && keys[hi - step] >= key) hi -= step, step *= 2;
            from = hi >= step ? hi - step + 1 : 0;
        }
        return static_cast<std::size_t>(std::lower_bound(keys.begin() + std::ptrdiff_t(from),
                                                         keys.begin() + std::ptrdiff_t(hi), key) -
                                        keys.begin());
    }
    // Calls run(from, to) for the sorted points of the cells within `reach` of cell c, until
    // it returns false.
    template <class Run>
    void eachRun(std::size_t c, std::int64_t reach, Hints& hints, const Run& run) const {
        const std::int64_t x = coordinate(c, 0), y = coordinate(c, 1), z = coordinate(c, 2);
        const auto side = static_cast<std::size_t>(2 * reach + 1);
        std::vector<std::size_t>* at = reach < static_cast<std::int64_t>(hints.at.size())
                                           ? &hints.at[std::size_t(reach)]
                                           : nullptr;
        if (at && at->size() != side * side) at->assign(side * side, keys.size());
        std::size_t slot = 0;
        for (std::int64_t dx = -reach; dx <= reach; ++dx) {
            for (std::int64_t dy = -reach; dy <= reach; ++dy, ++slot) {
                if (x + dx < 0 || y + dy < 0) continue;
                const std::uint64_t first =
                    keyOf(x + dx, y + dy, std::max<std::int64_t>(z - reach, 0));
                const std::uint64_t last = keyOf(x + dx, y + dy, z + reach);
                const std::size_t from = firstCell(first, at ? (*at)[slot] : keys.size());
                if (at) (*at)[slot] = from;
                std::size_t to = from;
                while (to < keys.size() && keys[to] <= last) ++to;
                if (!run(starts[from], starts[to])) return;
            }
        }
    }
};

// The cell side for the k nearest of a cloud of mean spacing h: on a surface the k - 1
// nearest lie within about h sqrt((k - 1) / pi).
double neighbourCell(std::size_t k, double spacing) {
    return 1.3 * spacing * std::sqrt(static_cast<double>(k) / 3.14159265358979);
}

// Fills the lists that the grid decides; returns the points it leaves, in the grid's order.
std::vector<std::uint32_t> gridNeighbours(const PointCloud& cloud, const CellGrid& grid,
                                          NeighbourGraph& g, bool threaded) {
    const std::size_t n = cloud.size(), k = g.k;
    std::vector<std::uint32_t> rest;
    const double s = grid.s;
    const Vec3f& lo = grid.lo;
    const auto& keys = grid.keys;
    const auto& starts = grid.starts;
    const auto& order = grid.order;
    const auto &xs = grid.xs, &ys = grid.ys, &zs = grid.zs;
    std::vector<std::uint8_t> decided(n, 0);
    // One pass over `todo` (cells), for their undecided points, with the candidates of the
    // cells within `reach` cells of theirs (a block of 2 reach + 1 cells a side): the lists
    // whose last entry lies nearer than the block's nearest face.
    const std::size_t ranked = rankedKeys();
    auto pass = [&](const std::vector<std::uint32_t>& todo, std::int64_t reach, std::size_t most) {
        detail::forRange(threaded, todo.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
            std::vector<float> cx, cy, cz;
            std::vector<std::uint32_t> ci;
            std::vector<std::uint64_t> best(k), picked;
            CellGrid::Hints hints;
            for (std::size_t w = r.begin(); w != r.end(); ++w) {
                const std::size_t c = todo[w];
                const std::int64_t x = grid.coordinate(c, 0), y = grid.coordinate(c, 1),
                                   z = grid.coordinate(c, 2);
                // The candidates: runs of cells (x + dx, y + dy, z - reach .. z + reach).
                cx.clear(), cy.clear(), cz.clear(), ci.clear();
                grid.eachRun(c, reach, hints, [&](std::uint32_t from, std::uint32_t to) {
                    for (std::uint32_t t = from; t < to; ++t) {
                        cx.push_back(xs[t]), cy.push_back(ys[t]), cz.push_back(zs[t]);
                        ci.push_back(order[t]);
                    }
                    return ci.size() <= most;
                });
                const std::size_t m = ci.size();
                if (m > most || m < k) continue;  // crowded, or too few: for the tree
                double cellLo[3], cellHi[3];
                const std::int64_t at[3] = {x, y, z};
                for (int a = 0; a < 3; ++a) {
                    cellLo[a] = lo[a] + s * static_cast<double>(at[a]);
                    cellHi[a] = cellLo[a] + s;
                }
                const double margin = s * static_cast<double>(reach);
                picked.resize(m + 8);
                // The previous query and its list, whose points bound this one's list: the
                // same candidates, so k - 1 of them (the point itself aside) lie within the
                // farthest of them from this one.
                bool previous = false;
                std::uint32_t prev = 0;
                for (std::uint32_t t = starts[c]; t < starts[c + 1]; ++t) {
                    const std::uint32_t i = order[t];
                    if (decided[i]) continue;
                    const float qx = xs[t], qy = ys[t], qz = zs[t];
                    // A list is exact when its last entry lies nearer than the block's nearest
                    // face (`reach` cells beyond the point's own cell's nearest face): every
                    // point outside lies farther. Less a margin for the rounding of float
                    // distances.
                    const float q[3] = {qx, qy, qz};
                    double face = INFINITY;
                    for (int a = 0; a < 3; ++a) {
                        face = std::min(
                            {face, margin + (q[a] - cellLo[a]), margin + (cellHi[a] - q[a])});
                    }
                    const double certain = face * face * (1.0 - 1e-5);
                    auto limit = static_cast<float>(certain);
                    if (previous) {
                        float farthest = distance2(cloud.positions[i], cloud.positions[prev]);
                        for (std::size_t j = 0; j + 1 < k; ++j) {
                            const auto other = static_cast<std::uint32_t>(best[j]);
                            if (other != i) {
                                farthest = std::max(farthest, distance2(cloud.positions[i],
                                                                        cloud.positions[other]));
                            }
                        }
                        limit = std::min(limit, farthest);
                    }
                    // The candidates within the bound (the point itself aside), keyed by
                    // (distance, index), and the k - 1 least of them.
                    const std::size_t count =
                        nearKeys({cx.data(), cy.data(), cz.data(), ci.data(), m}, q, limit, i,
                                 picked.data());
                    if (count < k - 1) {
                        previous = false;  // for a wider pass; the next query has no bound
                        continue;
                    }
                    leastKeys(picked.data(), count, k - 1, best.data(), ranked);
                    previous = true, prev = i;
                    const double last =
                        std::bit_cast<float>(static_cast<std::uint32_t>(best[k - 2] >> 32));
                    if (!(last < certain)) continue;
                    std::uint32_t* row = &g.index[std::size_t(i) * k];
                    row[0] = i;
                    for (std::size_t j = 1; j < k; ++j)
                        row[j] = static_cast<std::uint32_t>(best[j - 1]);
                    decided[i] = 1;
                }
            }
        });
    };
    std::vector<std::uint32_t> todo(keys.size());
    for (std::size_t c = 0; c < todo.size(); ++c) todo[c] = static_cast<std::uint32_t>(c);
    pass(todo, 1, kMostCandidates);
    // The undecided points' cells again, each pass reaching twice as far (the edges of the
    // data, its sparser parts, outliers): on scans a wider block decides the few points left,
    // which costs less than building the tree over the whole cloud for them
    // (docs/benchmarks.md). The candidates stay capped, so the cells of crowded blocks, which
    // no wider block decides, stop early and go to the tree.
    for (std::int64_t reach = 2; reach <= kWidestReach; reach *= 2) {
        std::vector<std::uint32_t> left;
        for (const std::uint32_t c : todo) {
            for (std::uint32_t t = starts[c]; t < starts[c + 1]; ++t) {
                if (!decided[order[t]]) {
                    left.push_back(c);
                    break;
                }
            }
        }
        if (left.empty()) break;
        todo.swap(left);
        const auto cap = static_cast<std::size_t>(std::min<std::int64_t>(reach * reach, 16));
        pass(todo, reach, cap * kMostCandidates);
    }
    for (std::size_t t = 0; t < n; ++t) {
        if (!decided[order[t]]) rest.push_back(order[t]);
    }
    return rest;
}

// A symmetric 3 x 3 matrix by its upper triangle.
struct Symmetric3 {
    double xx, xy, xz, yy, yz, zz;
};

// The eigenvalues of m, ascending, and a unit eigenvector of the least (a zero vector when
// m is zero), in closed form: the roots of the characteristic cubic by the trigonometric
// formula (Smith 1961) on m shifted by its mean eigenvalue and scaled to unit size, and the
// eigenvector as the longest cross product of two rows of m less that root, the direction
// both rows are normal to. A neighbourhood's normal needs only this vector, which is why it
// is not a general solver; in double it resolves the least eigenvalue to about 1e-15 of the
// largest.
void smallestEigenvector(const Symmetric3& m, double values[3], double vector[3]) {
    const double shift = (m.xx + m.yy + m.zz) / 3.0;
    const double a = m.xx - shift, b = m.yy - shift, c = m.zz - shift;
    const double scale = std::max(
        {std::abs(a), std::abs(b), std::abs(c), std::abs(m.xy), std::abs(m.xz), std::abs(m.yz)});
    vector[0] = vector[1] = vector[2] = 0.0;
    if (!(scale > 0)) {  // a multiple of the identity (or NaN): no least direction
        values[0] = values[1] = values[2] = shift;
        return;
    }
    const double xx = a / scale, yy = b / scale, zz = c / scale, xy = m.xy / scale,
                 xz = m.xz / scale, yz = m.yz / scale;
    // The shifted matrix B has trace 0: its roots are 2 sqrt(p) cos(phi + 2 pi j / 3) with
    // p = tr(B^2) / 6 and cos(3 phi) = det(B) / (2 p^(3/2)).
    const double p = (xx * xx + yy * yy + zz * zz + 2.0 * (xy * xy + xz * xz + yz * yz)) / 6.0;
    const double det =
        xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz);
    const double sp = std::sqrt(p);
    const double r = std::clamp(det / (2.0 * p * sp), -1.0, 1.0);
    const double phi = std::acos(r) / 3.0;
    constexpr double kThird = 2.0943951023931954923;  // 2 pi / 3
    const double large = 2.0 * sp * std::cos(phi);
    const double least = 2.0 * sp * std::cos(phi + kThird);
    const double middle = -large - least;
    values[0] = least * scale + shift;
    values[1] = middle * scale + shift;
    values[2] = large * scale + shift;
    // Rows of B - least I; the eigenvector is normal to all three.
    const double r0[3] = {xx - least, xy, xz}, r1[3] = {xy, yy - least, yz},
                 r2[3] = {xz, yz, zz - least};
    auto cross = [](const double* u, const double* v, double* w) {
        w[0] = u[1] * v[2] - u[2] * v[1];
        w[1] = u[2] * v[0] - u[0] * v[2];
        w[2] = u[0] * v[1] - u[1] * v[0];
        return w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    };
    double c01[3], c02[3], c12[3];
    const double n01 = cross(r0, r1, c01), n02 = cross(r0, r2, c02), n12 = cross(r1, r2, c12);
    const double* best = c01;
    double n = n01;
    if (n02 > n) best = c02, n = n02;
    if (n12 > n) best = c12, n = n12;
    if (!(n > 0)) return;
    const double inv = 1.0 / std::sqrt(n);
    for (int k = 0; k < 3; ++k) vector[k] = best[k] * inv;
}

// The lists of the points `queries` against every point, for the few that the grid leaves.
void bruteNeighbours(const PointCloud& cloud, const std::vector<std::uint32_t>& queries,
                     NeighbourGraph& g, bool threaded) {
    const std::size_t n = cloud.size(), k = g.k;
    detail::forRange(threaded, queries.size(), 1, [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<std::uint64_t> best(k);
        for (std::size_t t = r.begin(); t != r.end(); ++t) {
            const std::uint32_t i = queries[t];
            std::size_t filled = 0;
            for (std::size_t j = 0; j < n; ++j) {
                if (j == i) continue;
                const std::uint64_t key = rankKey(distance2(cloud.positions[i], cloud.positions[j]),
                                                  static_cast<std::uint32_t>(j));
                if (filled == k - 1 && key >= best[k - 2]) continue;
                std::size_t slot = filled < k - 1 ? filled++ : k - 2;
                for (; slot > 0 && best[slot - 1] > key; --slot) best[slot] = best[slot - 1];
                best[slot] = key;
            }
            std::uint32_t* row = &g.index[std::size_t(i) * k];
            row[0] = i;
            std::size_t j = 1;
            for (; j < k && j - 1 < filled; ++j) row[j] = static_cast<std::uint32_t>(best[j - 1]);
            for (; j < k; ++j) row[j] = i;
        }
    });
}

// Clouds smaller than this go to the tree alone.
constexpr std::size_t kGridPoints = 4096;
// At most this many query-point pairs go to bruteNeighbours() rather than the tree.
constexpr std::size_t kBruteForcePairs = std::size_t(1) << 23;

// The lists of every point; `grid` keeps the grid search's cells when it had them (its s
// is 0 otherwise).
NeighbourGraph searchNeighbours(const PointCloud& cloud, int neighbours, bool threaded,
                                CellGrid& grid) {
    if (neighbours < 2) throw InputError("a neighbour graph needs at least 2 neighbours per point");
    NeighbourGraph g;
    const std::size_t n = cloud.size();
    if (n == 0) return g;
    g.k = std::min<std::size_t>(static_cast<std::size_t>(neighbours), n);
    if (n * g.k > 0xffffffffu)
        throw InputError("more than 2^32 neighbour entries (points x k); tile the input");
    g.index.resize(n * g.k);
    // The grid answers most points of a scan at a fraction of the tree's cost; the tree takes
    // what it leaves (all of a cloud too small for the grid to pay).
    std::vector<std::uint32_t> rest;
    if (n >= kGridPoints) {
        const double side = neighbourCell(
            g.k, detail::estimateSpacing(cloud, std::max<std::size_t>(1, n / 1'000'000)));
        if (grid.build(cloud, side, false, threaded)) {
            rest = gridNeighbours(cloud, grid, g, threaded);
        } else {
            rest.resize(n);
            std::iota(rest.begin(), rest.end(), 0u);
        }
        if (rest.empty()) return g;
        // A few points left (outliers far from all others): each against every point costs
        // less than the tree's construction.
        if (rest.size() * n <= kBruteForcePairs) {
            bruteNeighbours(cloud, rest, g, threaded);
            return g;
        }
        if (rest.size() == n) rest.clear();  // every point: in the tree's own order
    }
    treeNeighbours(cloud, rest, g, threaded);
    return g;
}

// The covariance's eigenvalues (ascending) and least unit eigenvector of the points
// `members` (indices into the cloud), about their mean, relative to point q for precision.
template <class Member>
void covarianceOf(std::size_t count, const Member& member, const Vec3f& q, double values[3],
                  double normal[3]) {
    double mean[3] = {0.0, 0.0, 0.0};
    for (std::size_t j = 0; j < count; ++j) {
        const Vec3f p = member(j);
        for (int a = 0; a < 3; ++a) mean[a] += double(p[a] - q[a]);
    }
    for (double& m : mean) m /= static_cast<double>(count);
    Symmetric3 cov{};
    for (std::size_t j = 0; j < count; ++j) {
        const Vec3f p = member(j);
        const double d[3] = {double(p[0] - q[0]) - mean[0], double(p[1] - q[1]) - mean[1],
                             double(p[2] - q[2]) - mean[2]};
        cov.xx += d[0] * d[0], cov.xy += d[0] * d[1], cov.xz += d[0] * d[2];
        cov.yy += d[1] * d[1], cov.yz += d[1] * d[2], cov.zz += d[2] * d[2];
    }
    smallestEigenvector(cov, values, normal);
}

// A neighbourhood whose second eigenvalue is below kStrip of its largest is a strip rather
// than a disc. On an even sampling that is chance (16 random points of a disc fall below 0.4
// for one point in six), and the normal is still good; on a scan it is often a line of
// samples (one depth of a Kinect's quantised depth on a floor, a LiDAR scan line), whose
// points lie in the plane of the line and the sensor: their normal is that plane's. A wider
// ball finds the neighbouring lines. It takes the ball's normal when the ball is a disc:
// second eigenvalue at least kDisc of the largest (a half disc, the edge of the data, has
// 0.28; a ball still on one line, near 0).
constexpr double kStrip = 0.4;
constexpr double kDisc = 0.1;

// The covariance about their mean of `count` points of a ball, given by their places in cx,
// cy, cz (the keys' low halves), relative to q for precision. One pass of first and second
// moments, Σ e and Σ e e^T of the offsets e = p - q (float, as distance2() makes them), in
// double, in eight lanes (points j, j + 8, ...) summed in lane order at the end; then
// Σ e e^T - (Σ e)(Σ e)^T / count. A ball holds about a hundred points, and these sums go eight
// at a time where the CPU has wide vectors, the same on every CPU (this file is built without
// contraction). The offsets are at most the ball's radius, so what the one-pass form cancels
// in double lies far below the rounding of the float offsets themselves.
VDBRECON_NORMALS_CLONES
Symmetric3 ballCovariance(const float* cx, const float* cy, const float* cz,
                          const std::uint64_t* keys, std::size_t count, const float q[3]) {
    using Lanes = double __attribute__((vector_size(64)));
    constexpr std::size_t kLanes = 8;
    Lanes sx{}, sy{}, sz{}, sxx{}, sxy{}, sxz{}, syy{}, syz{}, szz{};
    for (std::size_t j = 0; j < count; j += kLanes) {
        // Lanes past the end hold zero offsets, which add exact zeros.
        Lanes ex{}, ey{}, ez{};
        for (std::size_t l = 0; l < kLanes; ++l) {
            if (j + l >= count) break;
            const auto at = static_cast<std::uint32_t>(keys[j + l]);
            ex[l] = double(cx[at] - q[0]), ey[l] = double(cy[at] - q[1]),
            ez[l] = double(cz[at] - q[2]);
        }
        sx += ex, sy += ey, sz += ez;
        sxx += ex * ex, sxy += ex * ey, sxz += ex * ez;
        syy += ey * ey, syz += ey * ez, szz += ez * ez;
    }
    auto total = [](const Lanes& v) {
        double sum = 0.0;
        for (std::size_t l = 0; l < kLanes; ++l) sum += v[l];
        return sum;
    };
    const double n = static_cast<double>(count);
    const double x = total(sx), y = total(sy), z = total(sz);
    return {total(sxx) - x * x / n, total(sxy) - x * y / n, total(sxz) - x * z / n,
            total(syy) - y * y / n, total(syz) - y * z / n, total(szz) - z * z / n};
}

// The normals of the points with radii[i] > 0 from every point within radii[i] of them,
// where those make a disc; the others keep theirs. The balls are exact
// (every point of the grid's blocks within the radius), their points taken in the grid's
// order.
void ballNormals(PointCloud& cloud, const CellGrid& grid, const std::vector<float>& radii,
                 bool threaded) {
    const std::size_t cells = grid.keys.size();
    detail::forRange(threaded, cells, 64, [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<std::uint32_t> queries;
        std::vector<float> cx, cy, cz;
        std::vector<std::uint64_t> inside;  // (distance, place) keys
        std::vector<std::uint32_t> place;   // 0, 1, 2, ...: the candidates' places
        CellGrid::Hints hints;
        for (std::size_t c = r.begin(); c != r.end(); ++c) {
            queries.clear();
            float widest = 0.0f;
            for (std::uint32_t t = grid.starts[c]; t < grid.starts[c + 1]; ++t) {
                const float radius = radii[grid.order[t]];
                if (radius > 0) {
                    queries.push_back(t);
                    widest = std::max(widest, radius);
                }
            }
            if (queries.empty()) continue;
            // Every point within `widest` of one in cell c lies in the block of cells within
            // `reach` (and a little for the rounding of float distances).
            const auto reach =
                static_cast<std::int64_t>(std::ceil(double(widest) * (1.0 + 1e-5) / grid.s));
            cx.clear(), cy.clear(), cz.clear();
            grid.eachRun(c, reach, hints, [&](std::uint32_t from, std::uint32_t to) {
                cx.insert(cx.end(), grid.xs.begin() + from, grid.xs.begin() + to);
                cy.insert(cy.end(), grid.ys.begin() + from, grid.ys.begin() + to);
                cz.insert(cz.end(), grid.zs.begin() + from, grid.zs.begin() + to);
                return true;
            });
            const std::size_t m = cx.size();
            inside.resize(m + 8);
            if (place.size() < m) {
                place.resize(m);
                std::iota(place.begin(), place.end(), 0u);
            }
            for (const std::uint32_t t : queries) {
                const std::uint32_t i = grid.order[t];
                const float qx = grid.xs[t], qy = grid.ys[t], qz = grid.zs[t];
                const float r2 = radii[i] * radii[i];
                const float q[3] = {qx, qy, qz};
                const std::size_t count =
                    nearKeys({cx.data(), cy.data(), cz.data(), place.data(), m}, q, r2, kNoPoint,
                             inside.data());
                if (count < 3) continue;
                double values[3], normal[3];
                smallestEigenvector(
                    ballCovariance(cx.data(), cy.data(), cz.data(), inside.data(), count, q),
                    values, normal);
                if (!(values[2] > 0) || !(values[1] >= kDisc * values[2])) continue;
                cloud.normals[i] = {static_cast<float>(normal[0]), static_cast<float>(normal[1]),
                                    static_cast<float>(normal[2])};
            }
        }
    });
}

// estimateNormals() over `graph`, with the grid search's cells when it had them.
std::size_t estimateWith(PointCloud& cloud, const NeighbourGraph& graph,
                         const NormalSettings& settings, const CellGrid* searched) {
    const std::size_t n = cloud.size();
    if (graph.index.size() != n * graph.k)
        throw InputError("normal estimation: the neighbour graph is not this cloud's");
    if (!(settings.wideScale >= 0) || !(settings.wideRadius >= 0) ||
        !std::isfinite(settings.wideScale) || !std::isfinite(settings.wideRadius))
        throw InputError(
            "normal estimation: the wider ball's scale and radius must be finite and >= 0");
    cloud.normals.assign(n, {0.0f, 0.0f, 0.0f});
    if (n == 0) return 0;
    const std::size_t k = graph.k;
    const bool widen = settings.wideScale > 0 && settings.wideRadius > 0;
    // The wider ball's radius per point (0: none): wideScale times its k-th neighbour's
    // distance, at most wideRadius.
    std::vector<float> radii(widen ? n : 0, 0.0f);
    std::atomic<bool> anyBall{false};
    detail::forRange(settings.threaded, n, 1024, [&](const tbb::blocked_range<std::size_t>& r) {
        bool ball = false;
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            // Distinct neighbours: a short list is padded with the point itself.
            const std::uint32_t* row = &graph.index[i * k];
            std::size_t found = 1;
            while (found < k && row[found] != i) ++found;
            double values[3] = {0.0, 0.0, 0.0}, normal[3];
            if (found >= 3) {
                covarianceOf(
                    found, [&](std::size_t j) { return cloud.positions[row[j]]; },
                    cloud.positions[i], values, normal);
            }
            // Fewer than three distinct points, or collinear ones: no plane.
            const bool none = found < 3 || !(values[2] > 0) || values[1] < 1e-6 * values[2];
            if (!none) {
                cloud.normals[i] = {static_cast<float>(normal[0]), static_cast<float>(normal[1]),
                                    static_cast<float>(normal[2])};
            }
            if (widen && (none || values[1] < kStrip * values[2])) {
                const double last = found == k
                                        ? std::sqrt(double(distance2(cloud.positions[i],
                                                                     cloud.positions[row[k - 1]])))
                                        : INFINITY;
                radii[i] =
                    static_cast<float>(std::min(settings.wideScale * last, settings.wideRadius));
                ball = ball || radii[i] > 0;
            }
        }
        if (ball) anyBall = true;
    });
    if (anyBall) {
        // The grid search's cells serve unless they are much smaller than the balls; else
        // cells of the balls' median radius (wider where the cloud's extent needs it).
        std::vector<float> wanted;
        for (const float radius : radii) {
            if (radius > 0) wanted.push_back(radius);
        }
        const auto middle = wanted.begin() + std::ptrdiff_t(wanted.size() / 2);
        std::nth_element(wanted.begin(), middle, wanted.end());
        const double median = *middle;
        CellGrid own;
        const CellGrid* grid = searched;
        if (!grid || !(grid->s > 0) || grid->s < 0.25 * median)
            grid = own.build(cloud, median, true, settings.threaded) ? &own : nullptr;
        if (grid) ballNormals(cloud, *grid, radii, settings.threaded);
    }
    const auto none = [](const Vec3f& v) { return v[0] == 0.0f && v[1] == 0.0f && v[2] == 0.0f; };
    return static_cast<std::size_t>(
        std::count_if(cloud.normals.begin(), cloud.normals.end(), none));
}

}  // namespace

NeighbourGraph findNeighbours(const PointCloud& cloud, int neighbours, bool threaded) {
    CellGrid grid;
    return searchNeighbours(cloud, neighbours, threaded, grid);
}

std::size_t estimateNormals(PointCloud& cloud, const NormalSettings& settings,
                            NeighbourGraph* graph) {
    if (settings.neighbours < 3) throw InputError("normal estimation needs at least 3 neighbours");
    CellGrid grid;
    NeighbourGraph found = searchNeighbours(cloud, settings.neighbours, settings.threaded, grid);
    const std::size_t degenerate = estimateWith(cloud, found, settings, &grid);
    if (graph) *graph = std::move(found);
    return degenerate;
}

std::size_t estimateNormals(PointCloud& cloud, const NeighbourGraph& graph,
                            const NormalSettings& settings) {
    return estimateWith(cloud, graph, settings, nullptr);
}

std::size_t propagateOrientation(PointCloud& cloud, const NormalSettings& settings) {
    return propagateOrientation(
        cloud, findNeighbours(cloud, std::max(settings.neighbours, 2), settings.threaded),
        settings);
}

namespace {

// Edge costs are ordered through 2^16 buckets of sqrt(1 - |n_i . n_j|), which grows like the
// angle between the normals: a resolution of about 0.001 degree near agreement.
constexpr std::size_t kCostBuckets = 1 << 16;
std::uint32_t costBucket(const Vec3f& a, const Vec3f& b) {
    const float c = std::max(0.0f, 1.0f - std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]));
    return std::min<std::uint32_t>(kCostBuckets - 1,
                                   static_cast<std::uint32_t>(std::sqrt(c) * kCostBuckets));
}

// Union-find over points with, per point, the parity of its sign relative to its parent, in
// the parent's top bit: one read a step (the tree's loop is bound by cache misses, one or
// more per find). Points number fewer than 2^31 (findNeighbours: points x k < 2^32, k >= 2).
class SignForest {
public:
    explicit SignForest(std::size_t n) : mNode(n), mRank(n, 0) {
        for (std::size_t i = 0; i < n; ++i) mNode[i] = static_cast<std::uint32_t>(i);
    }
    // The root of x and x's parity relative to it; compresses the path.
    std::pair<std::uint32_t, std::uint8_t> find(std::uint32_t x) {
        std::uint32_t root = x;
        std::uint32_t parity = 0;
        for (std::uint32_t node = mNode[root]; (node & kParent) != root; node = mNode[root]) {
            parity ^= node >> 31;
            root = node & kParent;
        }
        // Second walk: point every node on the path at the root with its full parity.
        std::uint32_t rest = parity;
        while (x != root) {
            const std::uint32_t node = mNode[x];
            if ((node & kParent) == root) break;
            mNode[x] = root | (rest << 31);
            rest ^= node >> 31;
            x = node & kParent;
        }
        return {root, static_cast<std::uint8_t>(parity)};
    }
    // The same without compressing the path: safe from many threads at once.
    std::pair<std::uint32_t, std::uint8_t> root(std::uint32_t x) const {
        std::uint32_t parity = 0;
        for (std::uint32_t node = mNode[x]; (node & kParent) != x; node = mNode[x]) {
            parity ^= node >> 31;
            x = node & kParent;
        }
        return {x, static_cast<std::uint8_t>(parity)};
    }
    // Joins the parts of i and j so that their parities differ by `odd`; false if joined.
    bool join(std::uint32_t i, std::uint32_t j, std::uint8_t odd) {
        auto [ri, pi] = find(i);
        auto [rj, pj] = find(j);
        if (ri == rj) return false;
        if (mRank[ri] < mRank[rj]) std::swap(ri, rj);
        mNode[rj] = ri | (std::uint32_t{static_cast<std::uint8_t>(pi ^ pj ^ odd)} << 31);
        if (mRank[ri] == mRank[rj]) ++mRank[ri];
        return true;
    }

private:
    static constexpr std::uint32_t kParent = 0x7fffffffu;
    std::vector<std::uint32_t> mNode;
    std::vector<std::uint8_t> mRank;
};

}  // namespace

namespace {

// Whether point i has a normal to orient (zero normals: degenerate neighbourhoods).
bool hasNormal(const PointCloud& cloud, std::size_t i) {
    const Vec3f& v = cloud.normals[i];
    return v[0] != 0.0f || v[1] != 0.0f || v[2] != 0.0f;
}

// Whether the normals of i and j point apart: the parity of their edge.
bool opposed(const PointCloud& cloud, std::size_t i, std::size_t j) {
    const Vec3f &a = cloud.normals[i], &b = cloud.normals[j];
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] < 0;
}

// An edge of the spanning tree's search as one sortable key: from the top, its cost bucket
// (16 bits), its entry number (i * k + slot, unique; 32 bits), its parity (opposed()) and
// the other end's place in its run (15 bits, for an edge within a run). Keys order as
// (bucket, entry): a strict total order on the edges, so the minimum spanning forest is
// unique and any algorithm that finds it under this order finds the same forest.
using EdgeKey = std::uint64_t;
constexpr int kBucketShift = 48;
constexpr int kRunBits = 15;
constexpr std::size_t kRunPoints = std::size_t{1} << kRunBits;
EdgeKey edgeKey(std::uint32_t bucket, std::uint32_t entry, bool odd, std::uint32_t place) {
    return (EdgeKey{bucket} << kBucketShift) | (EdgeKey{entry} << 16) | (EdgeKey{odd} << 15) |
           (EdgeKey{place} & (kRunPoints - 1));
}
std::uint32_t entryOf(EdgeKey key) {
    return static_cast<std::uint32_t>(key >> 16);
}
bool oddOf(EdgeKey key) {
    return (key >> 15) & 1u;
}
std::uint32_t placeOf(EdgeKey key) {
    return static_cast<std::uint32_t>(key & (kRunPoints - 1));
}

// The point of entry numbers i * k + slot; k is usually a power of two (16 by default), and
// then a shift does instead of a division per edge.
struct EntryPoint {
    explicit EntryPoint(std::size_t neighbours)
        : k(static_cast<std::uint32_t>(neighbours)),
          shift(std::has_single_bit(k) ? std::countr_zero(k) : -1) {}
    std::uint32_t operator()(std::uint32_t entry) const {
        return shift >= 0 ? entry >> shift : entry / k;
    }
    std::uint32_t k;
    int shift;
};

// One stable counting pass by the byte at @p shift of each key: @p parts, taken in order as
// one list, into @p out. The parts are counted and scattered in parallel, each by one task,
// so the result does not depend on the threads.
void bucketBytePass(const std::vector<std::span<const EdgeKey>>& parts, int shift, EdgeKey* out,
                    bool threaded) {
    std::vector<std::uint32_t> at(parts.size() * 256, 0);
    auto eachPart = [&](const auto& body) {
        detail::forRange(threaded, parts.size(), 1, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t p = r.begin(); p != r.end(); ++p) body(p);
        });
    };
    eachPart([&](std::size_t p) {
        for (const EdgeKey key : parts[p]) ++at[p * 256 + ((key >> shift) & 0xffu)];
    });
    // The edges number fewer than 2^32 (findNeighbours: points x k < 2^32).
    detail::chunkOffsets(at.data(), parts.size(), 256);
    eachPart([&](std::size_t p) {
        for (const EdgeKey key : parts[p]) out[at[p * 256 + ((key >> shift) & 0xffu)]++] = key;
    });
}

// Stable sort of @p keys by their cost bucket (two byte passes, the low byte first): keys that
// come in entry order leave in (bucket, entry) order. @p scratch is reused.
void sortByBucket(std::vector<EdgeKey>& keys, std::vector<EdgeKey>& scratch) {
    static_assert(kCostBuckets == 1 << 16, "two byte passes");
    scratch.resize(keys.size());
    for (int pass = 0; pass < 2; ++pass) {
        bucketBytePass({std::span<const EdgeKey>(keys)}, kBucketShift + 8 * pass, scratch.data(),
                       false);
        keys.swap(scratch);
    }
}

// Union-find over the points of one run, for the run's own spanning forest, with each part's
// least edge to another run (its order: the key without its two lowest fields).
class RunForest {
public:
    static constexpr std::uint64_t kNone = ~std::uint64_t{0};
    void reset(std::size_t n) {
        mParent.resize(n);
        std::iota(mParent.begin(), mParent.end(), 0u);
        mRank.assign(n, 0);
        mLeast.assign(n, kNone);
    }
    std::uint64_t& leastAcross(std::uint32_t point) { return mLeast[point]; }
    std::uint32_t find(std::uint32_t x) {
        while (mParent[x] != x) {
            mParent[x] = mParent[mParent[x]];  // path halving
            x = mParent[x];
        }
        return x;
    }
    // Joins the parts of a and b unless they are one; then @p leastA and @p leastB are the
    // two parts' least edges to other runs.
    bool join(std::uint32_t a, std::uint32_t b, std::uint64_t& leastA, std::uint64_t& leastB) {
        a = find(a);
        b = find(b);
        if (a == b) return false;
        leastA = mLeast[a];
        leastB = mLeast[b];
        if (mRank[a] < mRank[b]) std::swap(a, b);
        mParent[b] = a;
        mRank[a] += mRank[a] == mRank[b];
        mLeast[a] = std::min(leastA, leastB);
        return true;
    }

private:
    std::vector<std::uint32_t> mParent;
    std::vector<std::uint8_t> mRank;
    std::vector<std::uint64_t> mLeast;
};

// Joins into @p forest the minimum spanning forest of the graph's undirected edges between
// points with normals, under the edges' (bucket, entry) order. The points are cut into runs
// of kRunPoints (by number: the cloud is sorted spatially, so a run is a compact piece of
// it), and each run's own forest is found first, in parallel, in memory that stays in cache:
// - an edge inside a run that the run's forest leaves out is the costliest edge of a cycle
//   in the graph: it is in no minimum spanning forest (the cycle property);
// - an edge the run's forest takes that is cheaper than every edge to another run from one
//   of the two parts it joins is that part's cheapest edge in the graph: it is in the
//   minimum spanning forest (the cut property), and is joined at once;
// - the rest of the run's forest, and the edges between runs, go through Kruskal's algorithm
//   on the whole graph, in (bucket, entry) order.
// The runs are fixed by the point count, not the threads; the forest is the unique one.
void spanningForest(const PointCloud& cloud, const NeighbourGraph& graph,
                    const NormalSettings& settings, SignForest& forest) {
    const std::size_t n = cloud.size();
    const std::size_t k = graph.k;
    auto valid = [&](std::size_t i) { return hasNormal(cloud, i); };
    // Whether j's list holds i. The lists are exact k-nearest (findNeighbours), so a point
    // nearer to j than j's last neighbour is on it and one farther is not; the distances are
    // distance2()'s, by which the lists were ordered, so the comparison is exact. Ties with the
    // last neighbour, and lists padded with the point itself, are searched.
    auto distanceOf = [&](std::size_t a, std::size_t b) {
        return distance2(cloud.positions[a], cloud.positions[b]);
    };
    auto lists = [&](std::uint32_t j, std::size_t i) {
        const std::uint32_t* back = &graph.index[static_cast<std::size_t>(j) * k];
        const std::uint32_t last = back[k - 1];
        // A padded list ends with the point itself: no radius to compare with.
        if (last != j) {
            const float d = distanceOf(j, i), reach = distanceOf(j, last);
            if (d != reach) return d < reach;
        }
        return std::find(back, back + k, static_cast<std::uint32_t>(i)) != back + k;
    };
    auto keyOf = [&](std::size_t i, std::size_t slot, std::size_t lo) {
        const auto entry = static_cast<std::uint32_t>(i * k + slot);
        const std::uint32_t j = graph.index[entry];
        return edgeKey(costBucket(cloud.normals[i], cloud.normals[j]), entry, opposed(cloud, i, j),
                       static_cast<std::uint32_t>(j - lo));
    };
    const EntryPoint pointOf(k);
    const std::size_t runs = (n + kRunPoints - 1) / kRunPoints;
    auto eachRun = [&](const auto& body) {
        detail::forRange(settings.threaded, runs, 1, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t run = r.begin(); run != r.end(); ++run)
                body(run, run * kRunPoints, std::min(n, (run + 1) * kRunPoints));
        });
    };
    // The edges between runs, each once: entry (i, slot) stands for {i, j} unless j lists i
    // too and j < i (then j's entry does). Each run's in key order.
    std::vector<std::vector<EdgeKey>> across(runs);
    eachRun([&](std::size_t run, std::size_t lo, std::size_t hi) {
        std::vector<EdgeKey>& out = across[run];
        for (std::size_t i = lo; i < hi; ++i) {
            if (!valid(i)) continue;
            for (std::size_t slot = 0; slot < k; ++slot) {
                const std::uint32_t j = graph.index[i * k + slot];
                if (j >= lo && j < hi) continue;
                if (valid(j) && (j > i || !lists(j, i))) out.push_back(keyOf(i, slot, lo));
            }
        }
        std::vector<EdgeKey> scratch;
        sortByBucket(out, scratch);
    });
    // Each point's least edge to another run, as its order (the key without its two lowest
    // fields), from both ends.
    std::vector<std::uint64_t> least(n, RunForest::kNone);
    for (const auto& list : across) {
        for (const EdgeKey key : list) {
            const std::uint32_t entry = entryOf(key);
            const std::uint64_t order = key >> 16;
            for (const std::uint32_t p : {pointOf(entry), graph.index[entry]})
                least[p] = std::min(least[p], order);
        }
    }
    // Each run's forest: the safe edges joined, the rest kept beside the run's edges to
    // others, in key order.
    std::vector<std::vector<EdgeKey>> candidates(runs);
    struct RunBuffers {
        std::vector<EdgeKey> inside, scratch, kept;
        RunForest forest;
    };
    // Reused from run to run: a run's buffers are megabytes, and fresh ones cost their pages'
    // first touch.
    tbb::enumerable_thread_specific<RunBuffers> perThread;
    eachRun([&](std::size_t run, std::size_t lo, std::size_t hi) {
        RunBuffers& b = perThread.local();
        // Both ends' entries of an edge that both list: the same bucket, and the lesser
        // entry first, so the second always finds its ends joined. Without branches on what
        // is kept: which entries are dropped follows no pattern a branch predictor learns.
        b.inside.resize((hi - lo) * k);
        std::size_t count = 0;
        for (std::size_t i = lo; i < hi; ++i) {
            if (!valid(i)) continue;
            for (std::size_t slot = 0; slot < k; ++slot) {
                const std::uint32_t j = graph.index[i * k + slot];
                b.inside[count] = keyOf(i, slot, lo);
                count += (j != i) & (j >= lo) & (j < hi) & valid(j);
            }
        }
        b.inside.resize(count);
        sortByBucket(b.inside, b.scratch);
        b.forest.reset(hi - lo);
        for (std::size_t p = lo; p < hi; ++p)
            b.forest.leastAcross(static_cast<std::uint32_t>(p - lo)) = least[p];
        b.kept.clear();
        for (const EdgeKey key : b.inside) {
            const auto i = static_cast<std::uint32_t>(pointOf(entryOf(key)) - lo);
            std::uint64_t leastI, leastJ;
            if (!b.forest.join(i, placeOf(key), leastI, leastJ)) continue;
            const std::uint64_t order = key >> 16;
            if (order < leastI || order < leastJ) {
                // Only this run's points: the runs join theirs in parallel, apart.
                forest.join(static_cast<std::uint32_t>(lo + i),
                            static_cast<std::uint32_t>(lo + placeOf(key)),
                            static_cast<std::uint8_t>(oddOf(key)));
            } else {
                b.kept.push_back(key);
            }
        }
        std::vector<EdgeKey>& out = candidates[run];
        out.resize(b.kept.size() + across[run].size());
        std::merge(b.kept.begin(), b.kept.end(), across[run].begin(), across[run].end(),
                   out.begin());
        across[run] = {};
    });
    least = {};
    // The runs' lists, each in key order, hold disjoint and increasing ranges of entries:
    // concatenated and sorted stably by bucket, they are in key order. The sort's two byte
    // passes read the runs' lists, then fixed slices, as their parts.
    std::vector<std::span<const EdgeKey>> parts;
    std::size_t total = 0;
    for (const auto& v : candidates) {
        parts.emplace_back(v.data(), v.size());
        total += v.size();
    }
    std::vector<EdgeKey> byLow(total);
    bucketBytePass(parts, kBucketShift, byLow.data(), settings.threaded);
    candidates = {};
    parts.clear();
    constexpr std::size_t kSlices = 64;
    for (std::size_t c = 0; c < kSlices; ++c) {
        const std::size_t b = total * c / kSlices, e = total * (c + 1) / kSlices;
        parts.emplace_back(byLow.data() + b, e - b);
    }
    std::vector<EdgeKey> edges(total);
    bucketBytePass(parts, kBucketShift + 8, edges.data(), settings.threaded);
    byLow = {};
    for (const EdgeKey key : edges) {
        const std::uint32_t entry = entryOf(key);
        forest.join(pointOf(entry), graph.index[entry], static_cast<std::uint8_t>(oddOf(key)));
    }
}

// Each part's sign, by its points' vote; flips the normals the forest's parities and
// the parts' signs say. Returns how many flipped.
std::size_t signParts(PointCloud& cloud, const SignForest& forest, bool threaded) {
    const std::size_t n = cloud.size();
    auto valid = [&](std::size_t i) { return hasNormal(cloud, i); };
    // Its points vote with their normals' z, weighted by 1 + their height within the part (0
    // at its lowest point, 1 at its highest); the part flips when the vote is negative. A scene
    // faces up on balance (ground, roofs), so it turns toward open air. On a closed surface sum n_z
    // is 0 and sum n_z z is its volume (divergence theorem), so outward normals win.
    std::vector<std::pair<std::uint32_t, std::uint8_t>> rootOf(n);
    std::vector<std::uint32_t> partOf(n, 0xffffffffu);
    detail::forRange(threaded, n, 4096, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            if (valid(i)) rootOf[i] = forest.root(static_cast<std::uint32_t>(i));
        }
    });
    std::vector<float> zLo, zHi;
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!valid(i)) continue;
        std::uint32_t& part = partOf[rootOf[i].first];
        const float z = cloud.positions[i][2];
        if (part == 0xffffffffu) {
            part = static_cast<std::uint32_t>(zLo.size());
            zLo.push_back(z);
            zHi.push_back(z);
        }
        zLo[part] = std::min(zLo[part], z);
        zHi[part] = std::max(zHi[part], z);
    }
    std::vector<double> vote(zLo.size(), 0.0);
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!valid(i)) continue;
        const std::uint32_t part = partOf[rootOf[i].first];
        const double span = zHi[part] > zLo[part] ? double(zHi[part]) - zLo[part] : 1.0;
        const double nz = rootOf[i].second ? -cloud.normals[i][2] : cloud.normals[i][2];
        vote[part] += nz * (1.0 + (double(cloud.positions[i][2]) - zLo[part]) / span);
    }
    std::vector<std::uint8_t> partFlip(n, 0);
    for (std::uint32_t r = 0; r < n; ++r) {
        if (partOf[r] != 0xffffffffu) partFlip[r] = vote[partOf[r]] < 0 ? 1 : 0;
    }
    std::size_t flipped = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!valid(i) || !(rootOf[i].second ^ partFlip[rootOf[i].first])) continue;
        Vec3f& v = cloud.normals[i];
        v = {-v[0], -v[1], -v[2]};
        ++flipped;
    }
    return flipped;
}

}  // namespace

std::size_t propagateOrientation(PointCloud& cloud, const NeighbourGraph& graph,
                                 const NormalSettings& settings) {
    const std::size_t n = cloud.size();
    if (n == 0 || cloud.normals.size() != n) return 0;
    if (graph.index.size() != n * graph.k)
        throw InputError("orientation: the neighbour graph is not this cloud's");
    SignForest forest(n);
    spanningForest(cloud, graph, settings, forest);
    return signParts(cloud, forest, settings.threaded);
}

}  // namespace vdbrecon
