#include "vdbrecon/volume/Splat.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <vector>

#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tree/LeafManager.h>

#include "vdbrecon/volume/Error.h"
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

struct Entry {
    std::uint64_t key;
    std::uint32_t point;
    bool operator<(const Entry& o) const { return key != o.key ? key < o.key : point < o.point; }
};

// The points whose own cell (the cell holding floor(p / h)) is `key`: points[begin, end), with
// their bounds in index units relative to that cell's origin.
struct Bucket {
    std::uint64_t key;
    std::uint32_t begin, end;
    float lo[3], hi[3];
};

// A point in bucket order, in index units relative to its own cell's origin (so in [0, 4)),
// with its unit normal: the kernel reads these sequentially.
struct LocalPoint {
    float q[3];
    float n[3];
};

template <typename Body>
void run(bool threaded, std::size_t n, std::size_t grain, const Body& body) {
    const tbb::blocked_range<std::size_t> all(0, n, grain);
    if (threaded) {
        tbb::parallel_for(all, body);
    } else {
        body(all);
    }
}

template <typename It>
void sortEntries(bool threaded, It first, It last) {
    // (key, point) is a total order, so the parallel sort's result does not depend on threads.
    if (threaded) {
        tbb::parallel_sort(first, last);
    } else {
        std::sort(first, last);
    }
}

// Eight floats, one leaf row along z, as a GCC/Clang vector: the compilers turn the row
// arithmetic into SIMD instructions of whatever width the target has.
using Row = float __attribute__((vector_size(32)));
using Mask = std::int32_t __attribute__((vector_size(32)));  // a Row comparison: all bits set where true

// Per-leaf sums, in index units, one Row per (x, y) of the leaf (offset x * 8 + y). nearest2
// (the squared distance to the nearest point) is kept only when R > W, where a weight alone
// does not tell that a point lies within the band.
struct LeafSums {
    Row w[64];
    Row wd[64];
    Row nearest2[64];
};

// Adds one point's contributions to the voxels of a leaf: q is the point in index units relative
// to the leaf's origin, n its unit normal. Each (x, y) row inside the point's reach is one
// 8-wide z step without branches (the weight is zero past R).
template <bool TrackNearest>
inline void addPoint(LeafSums& sums, const float q[3], const float n[3], float reach, float invR2) {
    const int x0 = std::max(0, static_cast<int>(std::ceil(q[0] - reach)));
    const int x1 = std::min(kLeafDim - 1, static_cast<int>(std::floor(q[0] + reach)));
    const int y0 = std::max(0, static_cast<int>(std::ceil(q[1] - reach)));
    const int y1 = std::min(kLeafDim - 1, static_cast<int>(std::floor(q[1] + reach)));
    if (x0 > x1 || y0 > y1 || q[2] - reach > kLeafDim - 1 || q[2] + reach < 0) return;
    const Row z = {0, 1, 2, 3, 4, 5, 6, 7};
    const Row dz = z - q[2];
    const Row dz2 = dz * dz;
    const Row ndz = n[2] * dz;
    // A row is skipped when even its voxel nearest to the point along z is out of reach.
    const float gapZ = std::max({0.0f, q[2] - (kLeafDim - 1), -q[2]});
    const float reach2 = reach * reach - gapZ * gapZ;
    const Row zero = {};
    for (int x = x0; x <= x1; ++x) {
        const float dx = static_cast<float>(x) - q[0];
        for (int y = y0; y <= y1; ++y) {
            const float dy = static_cast<float>(y) - q[1];
            const float rr = dx * dx + dy * dy;
            if (rr > reach2) continue;
            const float base = n[0] * dx + n[1] * dy;
            const int row = x << 3 | y;
            const Row r2 = rr + dz2;
            Row w = 1.0f - r2 * invR2;
            w = w > zero ? w : zero;
            w *= w;
            sums.w[row] += w;
            sums.wd[row] += w * (base + ndz);
            if constexpr (TrackNearest) sums.nearest2[row] = r2 < sums.nearest2[row] ? r2 : sums.nearest2[row];
        }
    }
}

// On x86-64 the accumulation is also built for x86-64-v3 (AVX2, one instruction per Row) and
// picked at run time. This file is compiled without floating-point contraction, so both
// versions round identically and the grid does not depend on the CPU.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define VDBRECON_SPLAT_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define VDBRECON_SPLAT_CLONES
#endif

// Sums into `sums` the points of `count` buckets (the cells around the leaf at `leaf`, in a
// fixed order), skipping buckets whose reach misses the leaf.
VDBRECON_SPLAT_CLONES
void accumulateLeaf(LeafSums& sums, bool trackNearest, const int leaf[3], const Bucket* const* near, int count,
                    const LocalPoint* points, float reach, float invR2) {
    for (int c = 0; c < count; ++c) {
        const Bucket& b = *near[c];
        float shift[3];
        bool misses = false;
        for (int a = 0; a < 3; ++a) {
            shift[a] = static_cast<float>(keyAxis(b.key, 42 - 21 * a) * kCellDim - leaf[a] * kLeafDim);
            misses |= b.lo[a] + shift[a] - reach > kLeafDim - 1 || b.hi[a] + shift[a] + reach < 0;
        }
        if (misses) continue;
        for (std::uint32_t i = b.begin; i < b.end; ++i) {
            const LocalPoint& p = points[i];
            const float q[3] = {p.q[0] + shift[0], p.q[1] + shift[1], p.q[2] + shift[2]};
            if (trackNearest) {
                addPoint<true>(sums, q, p.n, reach, invR2);
            } else {
                addPoint<false>(sums, q, p.n, reach, invR2);
            }
        }
    }
}

// The splat proper (no hole filling); the settings are checked by splatPoints.
openvdb::FloatGrid::Ptr splatOnce(std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                                  const Vec3d& origin, const SplatSettings& s) {
    const double h = s.voxelSize;
    // The kernel works in index units: voxel (i, j, k) sits at (i, j, k), a point at p / h.
    const double W = s.bandVoxels;
    const double R = s.radiusVoxels > 0 ? s.radiusVoxels : W + 1.0;
    const float reach = static_cast<float>(std::max(R, W));  // farthest voxel a point can influence
    // With R <= W a voxel has weight exactly when a point lies within R, so within the band.
    const bool trackNearest = R > W;
    const float invR2 = static_cast<float>(1.0 / (R * R));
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
    auto cellOf = [&](float p) { return static_cast<int>(std::floor(p * invH)) >> kCellShift; };

    // Step 1: bucket the points by their own cell (a sort by (cell, point)), then copy them in
    // bucket order, relative to their cell, for sequential reads in step 3.
    std::vector<Entry> entries(n);
    run(s.threaded, n, 8192, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            const Vec3f& p = positions[i];
            entries[i] = {gridKey(cellOf(p[0]), cellOf(p[1]), cellOf(p[2])), static_cast<std::uint32_t>(i)};
        }
    });
    sortEntries(s.threaded, entries.begin(), entries.end());
    std::vector<Bucket> buckets;
    for (std::size_t e = 0; e < n; ++e) {
        if (e == 0 || entries[e].key != entries[e - 1].key) {
            buckets.push_back({entries[e].key, static_cast<std::uint32_t>(e), 0, {}, {}});
        }
        buckets.back().end = static_cast<std::uint32_t>(e + 1);
    }
    std::vector<LocalPoint> points(n);
    std::vector<std::uint32_t> reachCount(buckets.size() + 1, 0);
    std::vector<std::array<int, 6>> reachBox(buckets.size());
    run(s.threaded, buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t bi = r.begin(); bi != r.end(); ++bi) {
            Bucket& b = buckets[bi];
            const int cell[3] = {keyAxis(b.key, 42), keyAxis(b.key, 21), keyAxis(b.key, 0)};
            std::fill(std::begin(b.lo), std::end(b.lo), INFINITY);
            std::fill(std::begin(b.hi), std::end(b.hi), -INFINITY);
            for (std::uint32_t e = b.begin; e < b.end; ++e) {
                const std::uint32_t i = entries[e].point;
                LocalPoint& p = points[e];
                for (int a = 0; a < 3; ++a) {
                    p.q[a] = static_cast<float>(positions[i][a] * invH - cell[a] * kCellDim);
                    p.n[a] = normals[i][a];
                    b.lo[a] = std::min(b.lo[a], p.q[a]);
                    b.hi[a] = std::max(b.hi[a], p.q[a]);
                }
            }
            // Step 2: the leaves this bucket's points reach.
            std::uint32_t c = 1;
            for (int a = 0; a < 3; ++a) {
                reachBox[bi][2 * a] = (cell[a] * kCellDim + static_cast<int>(std::ceil(b.lo[a] - reach))) >> 3;
                reachBox[bi][2 * a + 1] = (cell[a] * kCellDim + static_cast<int>(std::floor(b.hi[a] + reach))) >> 3;
                c *= static_cast<std::uint32_t>(reachBox[bi][2 * a + 1] - reachBox[bi][2 * a] + 1);
            }
            reachCount[bi + 1] = c;
        }
    });
    entries = {};
    for (std::size_t b = 0; b < buckets.size(); ++b) reachCount[b + 1] += reachCount[b];
    std::vector<std::uint64_t> leafKeys(reachCount.back());
    run(s.threaded, buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t b = r.begin(); b != r.end(); ++b) {
            const auto& box = reachBox[b];
            std::uint32_t k = reachCount[b];
            for (int x = box[0]; x <= box[1]; ++x)
                for (int y = box[2]; y <= box[3]; ++y)
                    for (int z = box[4]; z <= box[5]; ++z) leafKeys[k++] = gridKey(x, y, z);
        }
    });
    sortEntries(s.threaded, leafKeys.begin(), leafKeys.end());
    leafKeys.erase(std::unique(leafKeys.begin(), leafKeys.end()), leafKeys.end());
    // The cells whose voxels lie within `reach` of a leaf: cell coordinates from
    // (8 l - reach) / 4 to (8 l + 7 + reach) / 4 along each axis, rounded down.
    const int reachVoxels = static_cast<int>(std::ceil(reach));
    const int cellsPerAxis = ((kLeafDim - 1 + 2 * reachVoxels) >> kCellShift) + 2;

    // Step 3: each leaf on its own, from the cells within reach in a fixed order (x, y, z, and
    // each cell in point order), so every sum is made in the same order for any number of
    // threads.
    const Row zero = {}, one = zero + 1.0f, W2 = zero + static_cast<float>(W * W), Wf = zero + static_cast<float>(W);
    const float hf = static_cast<float>(h);
    std::vector<std::unique_ptr<Leaf>> built(leafKeys.size());
    run(s.threaded, leafKeys.size(), 8, [&](const tbb::blocked_range<std::size_t>& r) {
        LeafSums sums;
        std::vector<const Bucket*> near(static_cast<std::size_t>(cellsPerAxis * cellsPerAxis * cellsPerAxis));
        for (std::size_t g = r.begin(); g != r.end(); ++g) {
            const int leaf[3] = {keyAxis(leafKeys[g], 42), keyAxis(leafKeys[g], 21), keyAxis(leafKeys[g], 0)};
            int lo[3], hi[3];
            for (int a = 0; a < 3; ++a) {
                lo[a] = (leaf[a] * kLeafDim - reachVoxels) >> kCellShift;
                hi[a] = (leaf[a] * kLeafDim + kLeafDim - 1 + reachVoxels) >> kCellShift;
            }
            int count = 0;
            // Keys with one (x, y) and z in [lo, hi] are contiguous in the sorted buckets.
            for (int x = lo[0]; x <= hi[0]; ++x)
                for (int y = lo[1]; y <= hi[1]; ++y) {
                    const std::uint64_t last = gridKey(x, y, hi[2]);
                    auto it = std::lower_bound(buckets.begin(), buckets.end(), gridKey(x, y, lo[2]),
                                               [](const Bucket& b, std::uint64_t k) { return b.key < k; });
                    for (; it != buckets.end() && it->key <= last; ++it) near[static_cast<std::size_t>(count++)] = &*it;
                }
            const Row far = zero + INFINITY;
            std::fill(std::begin(sums.w), std::end(sums.w), zero);
            std::fill(std::begin(sums.wd), std::end(sums.wd), zero);
            if (trackNearest) std::fill(std::begin(sums.nearest2), std::end(sums.nearest2), far);
            accumulateLeaf(sums, trackNearest, leaf, near.data(), count, points.data(), reach, invR2);
            const openvdb::Coord o(leaf[0] * kLeafDim, leaf[1] * kLeafDim, leaf[2] * kLeafDim);
            auto out = std::make_unique<Leaf>(o, background, false);
            float* values = out->buffer().data();
            openvdb::util::NodeMask<3> mask;
            std::uint64_t any = 0;
            for (int row = 0; row < 64; ++row) {
                const Row sw = sums.w[row];
                Mask on = sw > zero;
                if (trackNearest) on &= sums.nearest2[row] <= W2;
                Row d = sums.wd[row] / (on ? sw : one);
                d = d < -Wf ? -Wf : d;
                d = d > Wf ? Wf : d;
                const Row v = on ? d * hf : zero + background;
                std::memcpy(values + row * kLeafDim, &v, sizeof v);
                std::uint64_t bits = 0;
                for (int z = 0; z < kLeafDim; ++z) bits |= static_cast<std::uint64_t>(on[z] & 1) << z;
                mask.getWord<std::uint64_t>(static_cast<openvdb::Index>(row >> 3)) |= bits << ((row & 7) * kLeafDim);
                any |= bits;
            }
            out->setValueMask(mask);
            if (any) built[g] = std::move(out);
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

}  // namespace

openvdb::FloatGrid::Ptr splatPoints(std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                                    const Vec3d& origin, const SplatSettings& s) {
    initializeOpenVdb();
    if (positions.size() != normals.size()) throw InputError("splat: one normal per point is required");
    if (!(s.voxelSize > 0) || !(s.bandVoxels >= 1)) throw InputError("splat: voxel size must be > 0 and band >= 1 voxel");
    if (!(s.fillHolesVoxels >= 0)) throw InputError("splat: the hole size must be >= 0 voxels");
    if (positions.size() > 0xffffffffu) throw InputError("splat: more than 2^32 points; tile the input");
    openvdb::FloatGrid::Ptr fine = splatOnce(positions, normals, origin, s);
    if (s.fillHolesVoxels == 0 || positions.empty()) return fine;

    // Holes: a second splat whose band and support are wider by half the hole size reaches
    // across a hole from its rim, where the rim's tangent planes agree on a surface. It is
    // used only where the fine splat has no value; its band holds every fine band voxel.
    SplatSettings wideSettings = s;
    const double W = s.bandVoxels, grow = 0.5 * s.fillHolesVoxels;
    wideSettings.bandVoxels = W + grow;
    wideSettings.radiusVoxels = (s.radiusVoxels > 0 ? s.radiusVoxels : W + 1.0) + grow;
    openvdb::FloatGrid::Ptr wide = splatOnce(positions, normals, origin, wideSettings);
    const float limit = static_cast<float>(W * s.voxelSize);
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(wide->tree());
    const openvdb::FloatTree& fineTree = fine->tree();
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

}  // namespace vdbrecon
