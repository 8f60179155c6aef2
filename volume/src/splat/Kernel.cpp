// The splat's kernel: a leaf's sums over the points that reach it, and its values.
#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>

#include "splat/SplatParts.h"

namespace vdbrecon::detail::splat {

namespace {

// The kernel: for each x of the leaf (a slab of 8 x 8 rows) it runs over the points that reach
// the slab and adds each to every voxel of the slab, the slab's sums held in registers: no
// per-row branches (which the CPU mispredicts at every sphere's rim) and no per-row loads and
// stores. Past R the weight is exactly zero, so the voxels out of a point's reach add nothing.
// Two widths make the same sums, lane for lane and in the same order: 16 lanes (rows (x, y)
// and (x, y + 1) side by side) for CPUs with AVX-512, and 8 lanes (one row) elsewhere, both
// taking a slab in halves of 4 rows (AVX2 has only 16 vector registers).
using Row16 = float __attribute__((vector_size(64)));

// The points of normal group `group` that reach each slab half: within `reach` of one of its
// voxels, given how far the point lies outside the half along y and outside the leaf along z.
// lists holds 16 lists, `stride` apart (at least reaching.size); counts their lengths.
void slabLists(const LeafPoints& reaching, const LeafGroups& groups, int group, float reach,
               bool stretched, std::uint32_t* lists, std::size_t stride, int counts[kLists]) {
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
            const float pointReach = stretched ? reach * reaching.points[i].stretch : reach;
            const float limit = pointReach * pointReach - gapY * gapY - gapZ * gapZ;
            const auto index = static_cast<std::uint32_t>(i);
            // No branch: whether a point reaches a slab is unpredictable.
            auto add = [&](int x, int& count) {
                const float dx = static_cast<float>(x) - q[0];
                own[static_cast<std::size_t>(x) * stride + static_cast<std::size_t>(count)] = index;
                count += dx * dx <= limit;
            };
            add(0, c0), add(1, c1), add(2, c2), add(3, c3), add(4, c4), add(5, c5), add(6, c6),
                add(7, c7);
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
// are the same as slabLists', with one store per list and 16 points instead of one per
// point. The stores write 16 lanes wherever fewer
// pass: `stride` must leave 16 entries of room past reaching.size.
__attribute__((target("avx512f"))) void slabLists16(const LeafPoints& reaching, float reach,
                                                    bool stretched, std::uint32_t* lists,
                                                    std::size_t stride, int counts[kLists]) {
    const std::size_t n = reaching.size;
    const float* base = reaching.points.data()->q;
    constexpr int kFloats = sizeof(LocalPoint) / sizeof(float);
    const __m512 zero = _mm512_setzero_ps(), reachAll = _mm512_set1_ps(reach);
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
        const __m512 stretch = _mm512_mask_i32gather_ps(
            zero, valid, at, base + offsetof(LocalPoint, stretch) / sizeof(float), 4);
        const __m512 own = stretched ? reachAll * stretch : reachAll;
        const __m512 reach2 = own * own;
        // std::max({0, a, b}) lane by lane, as vector selects.
        const __m512 aboveZ = qz - lastZ, belowZ = zero - qz;
        const __m512 outZ = aboveZ < belowZ ? belowZ : aboveZ;
        const __m512 gapZ = outZ < zero ? zero : outZ;
        for (int half = 0; half < kHalves; ++half) {
            const __m512 lowY = _mm512_set1_ps(static_cast<float>(4 * half)),
                         highY = _mm512_set1_ps(4.0f * half + 3);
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

}  // namespace

PointQuadric pointQuadric(const LocalPoint& p) {
    // Most points of scans have none (a plane's, or noisy normals'): no basis to make.
    if (p.aniso[0] == 0.0f && p.aniso[1] == 0.0f) return {p.k, p.k, p.k, 0.0f, 0.0f, 0.0f};
    float u[3], v[3];
    tangentBasis(p.n, u, v);
    const float a = 0.5f * p.aniso[0], b = 0.5f * p.aniso[1];
    // A / 2 = a (u u^T - v v^T) + b (u v^T + v u^T), halves of aniso's.
    auto form = [&](int i, int j) {
        return a * (u[i] * u[j] - v[i] * v[j]) + b * (u[i] * v[j] + v[i] * u[j]);
    };
    return {p.k + form(0, 0), p.k + form(1, 1), p.k + form(2, 2),
            form(0, 1),       form(0, 2),       form(1, 2)};
}

// slabLists, or slabLists16 where it is built, `compress` asks for it and the leaf has one
// normal group: the same lists either way.
void buildSlabLists(bool compress, const LeafPoints& reaching, const LeafGroups& groups, int group,
                    float reach, bool stretched, std::uint32_t* lists, std::size_t stride,
                    int counts[kLists]) {
#ifdef VDBRECON_SPLAT_AVX512
    if (compress && groups.count == 1) {
        slabLists16(reaching, reach, stretched, lists, stride, counts);
        return;
    }
#else
    (void)compress;
#endif
    slabLists(reaching, groups, group, reach, stretched, lists, stride, counts);
}

namespace {

// A vector of voxels' running sums: w and wd over the support's weight t^4, and with a core,
// c and cd over the core's own weight c^4 and nw, the support's weight of the points' noise
// shares. The core's average takes c^4 + tail t^4 (KernelWeights), whose sums are c + tail w
// and cd + tail wd: finishLeaf() adds the tail, so that a point adds to c and cd only within
// the core radius, and the kernel can skip them beyond it (where c^4 is exactly 0).
template <typename V>
struct Acc {
    V w, wd, c, cd, nw, near;
};

// One point's factors for one x of a slab: dx^2, and dz and dz^2 per lane; of f (PointQuadric)
// a row's terms without dz are rowPart + rowY dy + q.yy dy^2, its factor of dz is
// inZ + 2 q.yz dy, and that of dz^2 is q.zz.
template <typename V>
struct PointRow {
    float dx2;
    V dz, dz2;
    float rowPart, rowY, inZ;
};

template <typename V>
[[gnu::always_inline]] inline PointRow<V> pointRow(const LocalPoint& p, const PointQuadric& q,
                                                   int x, const V& z) {
    const float dx = static_cast<float>(x) - p.q[0];
    const float dx2 = dx * dx;
    const V dz = z - p.q[2];
    return {dx2,
            dz,
            dz * dz,
            p.n[0] * dx + q.xx * dx2,
            p.n[1] + (2.0f * q.xy) * dx,
            p.n[2] + (2.0f * q.xz) * dx};
}

// r^2 and the point's distance f for one vector of voxels, whose rows' y offsets are dy (a
// vector, or one float for a whole row); both kernels use this, so they round alike.
template <typename V, typename Y>
[[gnu::always_inline]] inline void rowDistance(const PointRow<V>& r, const PointQuadric& q, Y dy,
                                               V& r2, V& f) {
    r2 = (r.dx2 + dy * dy) + r.dz2;
    const Y row = r.rowPart + dy * (r.rowY + q.yy * dy);
    const Y inZ = r.inZ + (2.0f * q.yz) * dy;
    f = row + r.dz * (inZ + q.zz * r.dz);
}

// Runs over the slab halves' lists: per (half, x), load(acc, row of vector k) for each of the
// half's vectors, then for every listed point add(acc[k], p, q, pointRow, dy of vector k), then
// store(acc, row). V is a Row (one row of 8 voxels per vector) or a Row16 (two rows).
template <typename V, typename Acc, typename Load, typename Add, typename Store>
[[gnu::always_inline]] inline void overSlabs(const LocalPoint* points, const PointQuadric* quadrics,
                                             const std::uint32_t* lists, std::size_t capacity,
                                             const int counts[kLists], Load load, Add add,
                                             Store store) {
    constexpr int kLanes = sizeof(V) / sizeof(float), kRowsPerVector = kLanes / kLeafDim;
    constexpr int kVectors = 4 / kRowsPerVector;  // per half slab
    V z, rowY;  // each lane's z, and its row's y within the vector
    for (int i = 0; i < kLanes; ++i) {
        z[i] = static_cast<float>(i % kLeafDim);
        rowY[i] = static_cast<float>(i / kLeafDim);
    }
    for (int half = 0; half < kHalves; ++half) {
        for (int x = 0; x < kLeafDim; ++x) {
            const int l = half * kLeafDim + x;
            if (counts[l] == 0) continue;
            auto rowOf = [&](int k) { return x * kLeafDim + 4 * half + kRowsPerVector * k; };
            Acc acc[kVectors];
            for (int k = 0; k < kVectors; ++k) load(acc[k], rowOf(k));
            const std::uint32_t* list = lists + static_cast<std::size_t>(l) * capacity;
            for (int j = 0; j < counts[l]; ++j) {
                const LocalPoint& p = points[list[j]];
                const PointQuadric& q = quadrics[list[j]];
                const PointRow<V> r = pointRow(p, q, x, z);
                for (int k = 0; k < kVectors; ++k) {
                    const float y = static_cast<float>(4 * half + kRowsPerVector * k);
                    if constexpr (kRowsPerVector == 1) {
                        add(acc[k], p, q, r, y - p.q[1]);
                    } else {
                        add(acc[k], p, q, r, V((rowY + y) - p.q[1]));
                    }
                }
            }
            for (int k = 0; k < kVectors; ++k) store(acc[k], rowOf(k));
        }
    }
}

// Adds the listed points to the support's sums of every voxel of their slab halves: w +=
// weight, (1 - r^2 / R^2)^4 inside R, wd += weight * f; with a core, nw += weight * the point's
// noise share; near = min(near, r^2 - W2). invR2 and W2 are the point's own (KernelWeights).
template <typename V, bool TrackNearest, bool Core>
[[gnu::always_inline]] inline void addSlabs(GroupSums& sums, Row* nearest2,
                                            const LocalPoint* points, const PointQuadric* quadrics,
                                            const std::uint32_t* lists, std::size_t capacity,
                                            const int counts[kLists], const KernelWeights& kw) {
    auto load = [&](Acc<V>& a, int row) {
        std::memcpy(&a.w, &sums.w[row], sizeof(V));
        std::memcpy(&a.wd, &sums.wd[row], sizeof(V));
        if constexpr (Core) std::memcpy(&a.nw, &sums.nw[row], sizeof(V));
        if constexpr (TrackNearest) std::memcpy(&a.near, &nearest2[row], sizeof(V));
    };
    auto store = [&](const Acc<V>& a, int row) {
        std::memcpy(&sums.w[row], &a.w, sizeof(V));
        std::memcpy(&sums.wd[row], &a.wd, sizeof(V));
        if constexpr (Core) std::memcpy(&sums.nw[row], &a.nw, sizeof(V));
        if constexpr (TrackNearest) std::memcpy(&nearest2[row], &a.near, sizeof(V));
    };
    auto add = [&](Acc<V>& a, const LocalPoint& p, const PointQuadric& q, const PointRow<V>& r,
                   auto dy) {
        const float s2 = p.stretch * p.stretch;
        const float invR2 = kw.invR2 / s2, W2 = kw.W2 * s2;
        const V zero = {};
        V r2, f;
        rowDistance(r, q, dy, r2, f);
        V t = 1.0f - r2 * invR2;
        t = t > zero ? t : zero;
        const V t2 = t * t;
        const V weight = t2 * t2;
        a.w += weight;
        a.wd += weight * f;
        if constexpr (Core) a.nw += weight * p.noisy;
        if constexpr (TrackNearest) {
            const V out = r2 - W2;
            a.near = out < a.near ? out : a.near;
        }
    };
    overSlabs<V, Acc<V>>(points, quadrics, lists, capacity, counts, load, add, store);
}

// The core's sums c and cd (Acc) of the listed points (those within the core radius of a
// slab half: a point adds nothing to them beyond it), over every voxel of their halves.
template <typename V>
[[gnu::always_inline]] inline void addCoreSlabs(GroupSums& sums, const LocalPoint* points,
                                                const PointQuadric* quadrics,
                                                const std::uint32_t* lists, std::size_t capacity,
                                                const int counts[kLists], const KernelWeights& kw) {
    auto load = [&](Acc<V>& a, int row) {
        std::memcpy(&a.c, &sums.c[row], sizeof(V));
        std::memcpy(&a.cd, &sums.cd[row], sizeof(V));
    };
    auto store = [&](const Acc<V>& a, int row) {
        std::memcpy(&sums.c[row], &a.c, sizeof(V));
        std::memcpy(&sums.cd[row], &a.cd, sizeof(V));
    };
    auto add = [&](Acc<V>& a, const LocalPoint&, const PointQuadric& q, const PointRow<V>& r,
                   auto dy) {
        const V zero = {};
        V r2, f;
        rowDistance(r, q, dy, r2, f);
        V c = 1.0f - r2 * kw.invCore2;
        c = c > zero ? c : zero;
        const V c2 = c * c;
        const V core = c2 * c2;
        a.c += core;
        a.cd += core * f;
    };
    overSlabs<V, Acc<V>>(points, quadrics, lists, capacity, counts, load, add, store);
}

// addSlabs for the run-time flags: whether nearest distances are tracked, and whether the
// core's sums are made (a tail weight).
template <typename V>
[[gnu::always_inline]] inline void addSlabsFor(GroupSums& sums, Row* nearest2, bool trackNearest,
                                               const LocalPoint* points,
                                               const PointQuadric* quadrics,
                                               const std::uint32_t* lists, std::size_t capacity,
                                               const int counts[kLists], const KernelWeights& kw) {
    const bool core = kw.tail > 0;
    if (trackNearest && core) {
        addSlabs<V, true, true>(sums, nearest2, points, quadrics, lists, capacity, counts, kw);
    } else if (trackNearest) {
        addSlabs<V, true, false>(sums, nearest2, points, quadrics, lists, capacity, counts, kw);
    } else if (core) {
        addSlabs<V, false, true>(sums, nearest2, points, quadrics, lists, capacity, counts, kw);
    } else {
        addSlabs<V, false, false>(sums, nearest2, points, quadrics, lists, capacity, counts, kw);
    }
}

}  // namespace

// The 8-lane kernel is also built for AVX2 and the 16-lane one for AVX-512 (the clones of
// SplatParts.h), each picked at run time; the kernels are inlined into these builds.
VDBRECON_SPLAT_CLONES
void accumulateSlabs8(GroupSums& sums, Row* nearest2, bool trackNearest, const LocalPoint* points,
                      const PointQuadric* quadrics, const std::uint32_t* lists,
                      std::size_t capacity, const int counts[kLists], const KernelWeights& kw) {
    addSlabsFor<Row>(sums, nearest2, trackNearest, points, quadrics, lists, capacity, counts, kw);
}

VDBRECON_SPLAT_CLONES
void accumulateCore8(GroupSums& sums, const LocalPoint* points, const PointQuadric* quadrics,
                     const std::uint32_t* lists, std::size_t capacity, const int counts[kLists],
                     const KernelWeights& kw) {
    addCoreSlabs<Row>(sums, points, quadrics, lists, capacity, counts, kw);
}

VDBRECON_SPLAT_WIDE_CLONES
void accumulateCore16(GroupSums& sums, const LocalPoint* points, const PointQuadric* quadrics,
                      const std::uint32_t* lists, std::size_t capacity, const int counts[kLists],
                      const KernelWeights& kw) {
    addCoreSlabs<Row16>(sums, points, quadrics, lists, capacity, counts, kw);
}

VDBRECON_SPLAT_WIDE_CLONES
void accumulateSlabs16(GroupSums& sums, Row* nearest2, bool trackNearest, const LocalPoint* points,
                       const PointQuadric* quadrics, const std::uint32_t* lists,
                       std::size_t capacity, const int counts[kLists], const KernelWeights& kw) {
    addSlabsFor<Row16>(sums, nearest2, trackNearest, points, quadrics, lists, capacity, counts, kw);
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

namespace {

// One group's weighted average for one row of voxels (`has`: some weight there): over the
// support's weight, or with a core, over the core's weight where the points are clean and the
// support's where they are noisy, by the weighted mean of their noise shares.
[[gnu::always_inline]] inline void groupDistance(const GroupSums& g, float tail, int row,
                                                 const Mask& has, Row& out) {
    const Row one = Row{} + 1.0f;
    const Row w = has ? g.w[row] : one;
    const Row wide = g.wd[row] / w;
    if (!(tail > 0.0f)) {
        out = wide;
        return;
    }
    // The core's weights c^4 + tail t^4 (Acc): their sums from c, cd and the support's.
    const Row coreW = g.c[row] + tail * g.w[row];
    const Row narrow = (g.cd[row] + tail * g.wd[row]) / (has ? coreW : one);
    const Row noisy = g.nw[row] / w;
    out = narrow + noisy * (wide - narrow);
}

// The signed distance of one row of voxels from several normal groups (see Splat.h): each
// group's own weighted average D_g, combined as the union (min) over groups a of the
// intersection (max) of a with the groups convex to it, so that a convex crease is the max of
// its planes and a concave one their min. A group enters by its share s_g = w_g / (w_max / 2),
// capped at 1, so the value is continuous as groups come into reach. `present`: some weight.
// (Rows pass by reference: the default x86-64 ABI has no 32-byte vector registers.)
[[gnu::always_inline]] inline void combineGroups(const LeafSums& sums, const LeafGroups& groups,
                                                 float tail, int row, const Mask& present,
                                                 Row& out) {
    const Row zero = {}, one = zero + 1.0f;
    Row D[kMaxGroups], S[kMaxGroups], M[kMaxGroups];
    Mask has[kMaxGroups];
    Row wmax = zero;
    for (int a = 0; a < groups.count; ++a)
        wmax = sums.group[a].w[row] > wmax ? sums.group[a].w[row] : wmax;
    const Row half = present ? 0.5f * wmax : one;
    for (int a = 0; a < groups.count; ++a) {
        const Row w = sums.group[a].w[row];
        has[a] = w > zero;
        groupDistance(sums.group[a], tail, row, has[a], D[a]);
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

}  // namespace

// A leaf's values (world units: voxels times h, clamped to the band W) and active mask (one
// 64-bit word per x) from its sums; false when no voxel is active. Built for each target like
// the kernel, since every step is a Row operation.
VDBRECON_SPLAT_CLONES
bool finishLeaf(const LeafSums& sums, const LeafGroups& groups, bool trackNearest, float tail,
                float W, float h, float background, float* values, std::uint64_t words[kLeafDim]) {
    const Row zero = {}, Wf = zero + W;
    std::uint64_t any = 0;
    for (int x = 0; x < kLeafDim; ++x) {
        std::uint64_t word = 0;
        for (int y = 0; y < kLeafDim; ++y) {
            const int row = x * kLeafDim + y;
            Row sw = sums.group[0].w[row];
            for (int a = 1; a < groups.count; ++a) sw += sums.group[a].w[row];
            Mask on = sw > zero;
            if (trackNearest) on &= sums.nearest2[row] <= zero;
            Row d;
            if (groups.count == 1) {
                groupDistance(sums.group[0], tail, row, on, d);
            } else {
                combineGroups(sums, groups, tail, row, on, d);
            }
            d = d < -Wf ? -Wf : d;
            d = d > Wf ? Wf : d;
            const Row v = on ? d * h : zero + background;
            std::memcpy(values + row * kLeafDim, &v, sizeof v);
            for (int z = 0; z < kLeafDim; ++z)
                word |= static_cast<std::uint64_t>(on[z] & 1) << (y * kLeafDim + z);
        }
        words[x] = word;
        any |= word;
    }
    return any != 0;
}

}  // namespace vdbrecon::detail::splat
