// The splat (Splat.h states the method): its steps in order, hole filling, the checks and
// the public functions. The steps' parts are in splat/ (SplatParts.h lists them).
#include "vdbrecon/volume/Splat.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tree/LeafManager.h>

#include "splat/SplatParts.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

namespace {

using namespace detail::splat;
using Leaf = openvdb::FloatTree::LeafNodeType;
static_assert(Leaf::SIZE == kLeafVoxels);

// The kernel's weights for support radius R: with a core (coreRadius()), its radius and the
// tail weight kCoreTail.
KernelWeights kernelWeights(const SplatSettings& s, double R) {
    const float invR2 = static_cast<float>(1.0 / (R * R));
    const auto W2 = static_cast<float>(s.bandVoxels * s.bandVoxels);
    const double core = coreRadius(s);
    if (core == 0) return {invR2, invR2, 0.0f, W2};
    return {invR2, static_cast<float>(1.0 / (core * core)), kCoreTail, W2};
}

// What the kernel needs of the settings, in index units: voxel (i, j, k) sits at (i, j, k), a
// point at p / h.
struct KernelSettings {
    double h, W, R;
    float reach;        // farthest voxel a point can influence: max(R, W)
    float core;         // the core radius (0 without a core)
    bool trackNearest;  // with R <= W a voxel has weight exactly when a point lies within R,
                        // so within the band
    KernelWeights weights;
    int lanes;
    bool compressLists;  // the AVX-512 list builders (the kernel's and the curvature fits')
    float background;

    explicit KernelSettings(const SplatSettings& s)
        : h(s.voxelSize),
          W(s.bandVoxels),
          R(supportRadius(s)),
          reach(static_cast<float>(std::max(R, W))),
          core(static_cast<float>(coreRadius(s))),
          trackNearest(R > W),
          weights(kernelWeights(s, R)),
          lanes(kernelLanes(s.simdLanes)),
          // The 16-lane kernel on a CPU with AVX-512 (the 8-lane one keeps the scalar lists,
          // so the test that compares the two widths compares the two list builders too).
          compressLists(lanes == 16 && kernelLanes(0) == 16),
          background(static_cast<float>(W * h)) {}
};

// Whether some point of `reaching` (relative to the leaf) may make a voxel of the leaf active:
// one lies within its band (s W, s its stretch) of the leaf's box, or, where the support is
// the shorter (no nearest distances tracked), within its support. A point reaches the leaf
// up to its value reach, max(R, W) s, so a leaf may be reached by points none of whose
// bands meet it (many leaves at the defaults: docs/benchmarks.md): it has no active voxel
// and need not be summed. The test takes the kernel's own terms at the box's nearest point,
// whose r^2 is at most any voxel's (float rounding is monotonic): where it fails, every
// voxel's does.
bool bandMeetsLeaf(const LeafPoints& reaching, const KernelSettings& k) {
    for (std::size_t i = 0; i < reaching.size; ++i) {
        const LocalPoint& p = reaching.points[i];
        float gap[3];
        for (int a = 0; a < 3; ++a) gap[a] = std::max({0.0f, p.q[a] - (kLeafDim - 1), -p.q[a]});
        const float r2 = (gap[0] * gap[0] + gap[1] * gap[1]) + gap[2] * gap[2];
        const float s2 = p.stretch * p.stretch;
        if (k.trackNearest ? r2 - k.weights.W2 * s2 <= 0.0f
                           : 1.0f - r2 * (k.weights.invR2 / s2) > 0.0f) {
            return true;
        }
    }
    return false;
}

// Step 3 for one leaf: its values from the points that reach it, or null when no voxel is
// active. `sums` and `reaching` are one thread's scratch.
std::unique_ptr<Leaf> buildLeaf(const int leaf[3], const Bucket* const* near, int count,
                                const BucketedPoints& bucketed, const KernelSettings& k,
                                LeafSums& sums, LeafPoints& reaching) {
    gatherLeafPoints(leaf, near, count, bucketed.points.data(), bucketed.bins.data(), k.reach,
                     reaching);
    if (reaching.size == 0 || !bandMeetsLeaf(reaching, k)) return nullptr;
    const LeafGroups groups = leafGroups(reaching);
    // The core's sums only where some point is clean: where all are noisy the value is the
    // support's average (noisy shares of 1), which the plain sums give at less cost.
    KernelWeights weights = k.weights;
    if (weights.tail > 0) {
        bool clean = false;
        for (std::size_t i = 0; i < reaching.size && !clean; ++i)
            clean = reaching.points[i].noisy < 1.0f;
        if (!clean) weights.tail = 0;
    }
    const Row zero = {};
    const Row far = zero + INFINITY;
    if (k.trackNearest) std::fill(std::begin(sums.nearest2), std::end(sums.nearest2), far);
    // Room for 16 more entries per list: the AVX-512 builder stores 16 at a time.
    const std::size_t capacity = reaching.size + 16;
    if (reaching.slabs.size() < kLists * capacity) reaching.slabs.resize(kLists * capacity);
    if (weights.tail > 0 && reaching.coreSlabs.size() < kLists * capacity)
        reaching.coreSlabs.resize(kLists * capacity);
    for (int a = 0; a < groups.count; ++a) {
        std::fill(std::begin(sums.group[a].w), std::end(sums.group[a].w), zero);
        std::fill(std::begin(sums.group[a].wd), std::end(sums.group[a].wd), zero);
        if (weights.tail > 0) {
            for (Row* r : {sums.group[a].c, sums.group[a].cd, sums.group[a].nw})
                std::fill(r, r + 64, zero);
        }
        int counts[kLists];
        buildSlabLists(k.compressLists, reaching, groups, a, k.reach, true, reaching.slabs.data(),
                       capacity, counts);
        (k.lanes == 16 ? accumulateSlabs16 : accumulateSlabs8)(
            sums.group[a], sums.nearest2, k.trackNearest, reaching.points.data(),
            reaching.quadrics.data(), reaching.slabs.data(), capacity, counts, weights);
        if (weights.tail > 0) {
            // The core's own sums, from the points within its radius (which no stretch widens).
            buildSlabLists(k.compressLists, reaching, groups, a, k.core, false,
                           reaching.coreSlabs.data(), capacity, counts);
            (k.lanes == 16 ? accumulateCore16 : accumulateCore8)(
                sums.group[a], reaching.points.data(), reaching.quadrics.data(),
                reaching.coreSlabs.data(), capacity, counts, weights);
        }
    }
    alignas(64) float values[Leaf::SIZE];
    std::uint64_t words[Leaf::SIZE / 64];
    if (!finishLeaf(sums, groups, k.trackNearest, weights.tail, static_cast<float>(k.W),
                    static_cast<float>(k.h), k.background, values, words)) {
        return nullptr;
    }
    // A partial leaf: its buffer is allocated by data(), not filled with the background.
    auto out = std::make_unique<Leaf>(
        openvdb::PartialCreate(),
        openvdb::Coord(leaf[0] * kLeafDim, leaf[1] * kLeafDim, leaf[2] * kLeafDim), k.background,
        false);
    std::memcpy(out->buffer().data(), values, sizeof values);
    openvdb::util::NodeMask<3> mask;
    for (openvdb::Index w = 0; w < Leaf::SIZE / 64; ++w) mask.getWord<std::uint64_t>(w) = words[w];
    out->setValueMask(mask);
    return out;
}

// The splat proper (no hole filling); the settings are checked by splatPoints. Once the points
// are copied into bucket order, `release` (when set) is called: the input is not read again.
openvdb::FloatGrid::Ptr splatOnce(std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                                  const Vec3d& origin, const SplatSettings& s,
                                  const std::function<void()>& release = {}) {
    const KernelSettings k(s);
    const Vec3d anchor = latticeAnchor(origin, k.h);
    Lattice lattice{1.0 / k.h, {}};
    for (int a = 0; a < 3; ++a) lattice.shift[a] = (origin[a] - anchor[a]) / k.h;
    auto grid = openvdb::FloatGrid::create(k.background);
    openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(k.h);
    xform->postTranslate(openvdb::Vec3d(anchor[0], anchor[1], anchor[2]));
    grid->setTransform(xform);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setName("surface");
    if (positions.empty()) return grid;
    // Step 1: the points into cells; step 2: the leaves they reach.
    BucketedPoints bucketed;
    bucketPoints(s.threaded, positions, normals, lattice, k.reach,
                 static_cast<float>(k.reach * stretchLimit(s)), bucketed);
    if (release) release();
    // Step 1b: each point's stretch (where the samples are sparse or noisy) and curvature,
    // over its support radius; 1c: isolated points go, and the buckets' leaf boxes follow the
    // stretches.
    const auto limit = static_cast<float>(stretchLimit(s));
    Buffer<std::uint8_t> keep;
    const std::size_t isolated =
        estimateCurvatures(s.threaded, k.compressLists, bucketed, static_cast<float>(k.R),
                           static_cast<float>(coreRadius(s)), limit, keep);
    float stretch = 1.0f;
    for (const LocalPoint& p : bucketed.points) stretch = std::max(stretch, p.stretch);
    if (isolated > 0 || stretch > 1.0f) {
        dropPoints(s.threaded, isolated > 0 ? keep : Buffer<std::uint8_t>(), k.reach, bucketed);
        if (bucketed.points.empty()) return grid;
    }
    const Buffer<std::uint64_t> leafKeys = reachedLeaves(s.threaded, bucketed);
    // Step 3: each leaf on its own, from the cells within reach in a fixed order (x, y, z, and
    // each cell in its bucket's order), so every sum is made in the same order for any number
    // of threads.
    const Buffer<float> leafStretch =
        stretch > 1.0f ? leafStretches(s.threaded, bucketed, leafKeys) : Buffer<float>();
    const int cellsPerAxis = nearCellsPerAxis(static_cast<int>(std::ceil(k.reach * stretch)));
    std::vector<std::unique_ptr<Leaf>> built(leafKeys.size());
    detail::forRange(s.threaded, leafKeys.size(), 8, [&](const tbb::blocked_range<std::size_t>& r) {
        alignas(64) LeafSums sums;
        LeafPoints reaching;
        std::vector<const Bucket*> near(
            static_cast<std::size_t>(cellsPerAxis * cellsPerAxis * cellsPerAxis));
        for (std::size_t g = r.begin(); g != r.end(); ++g) {
            const int leaf[3] = {keyAxis(leafKeys[g], 42), keyAxis(leafKeys[g], 21),
                                 keyAxis(leafKeys[g], 0)};
            const float own = leafStretch.empty() ? 1.0f : leafStretch[g];
            const int count = nearBuckets(leaf, bucketed.buckets,
                                          static_cast<int>(std::ceil(k.reach * own)), near);
            built[g] = buildLeaf(leaf, near.data(), count, bucketed, k, sums, reaching);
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
    wide.radiusVoxels = supportRadius(s) + grow;
    return wide;
}

// Checks the settings and the sizes, for both overloads of splatPoints.
void checkSplat(std::size_t positions, std::size_t normals, const SplatSettings& s) {
    if (positions != normals) throw InputError("splat: one normal per point is required");
    if (!(s.voxelSize > 0) || !(s.bandVoxels >= 1))
        throw InputError("splat: voxel size must be > 0 and band >= 1 voxel");
    if (!(s.fillHolesVoxels >= 0)) throw InputError("splat: the hole size must be >= 0 voxels");
    if (!(s.sparseStretch >= 1 && s.sparseStretch <= 8))
        throw InputError("splat: the stretch must be from 1 to 8");
    if (s.simdLanes != 0 && s.simdLanes != 8 && s.simdLanes != 16)
        throw InputError("splat: SIMD lanes must be 0, 8 or 16");
    if (positions > 0xffffffffu) throw InputError("splat: more than 2^32 points");
    // Each leaf looks up the cells within reach of it: a reach of thousands of voxels would
    // need billions of them.
    if (splatReach(s).valueVoxels > kMaxReachVoxels) {
        throw InputError("splat: the band, the radius and half the hole size add up to at most " +
                         std::to_string(static_cast<int>(kMaxReachVoxels)) + " voxels");
    }
}

// Holes: a second splat whose band and support are wider by half the hole size reaches
// across a hole from its rim, where the rim's tangent planes agree on a surface. It is
// used only where the fine splat has no value; its band holds every fine band voxel.
openvdb::FloatGrid::Ptr fillHoles(const openvdb::FloatGrid& fine, openvdb::FloatGrid::Ptr wide,
                                  const SplatSettings& s) {
    const float limit = static_cast<float>(s.bandVoxels * s.voxelSize);
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(wide->tree());
    const openvdb::FloatTree& fineTree = fine.tree();
    leaves.foreach (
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
openvdb::FloatGrid::Ptr splatChecked(std::span<const Vec3f> positions,
                                     std::span<const Vec3f> normals, const Vec3d& origin,
                                     const SplatSettings& s, const std::function<void()>& release) {
    initializeOpenVdb();
    checkSplat(positions.size(), normals.size(), s);
    if (s.fillHolesVoxels == 0 || positions.empty())
        return splatOnce(positions, normals, origin, s, release);
    openvdb::FloatGrid::Ptr fine = splatOnce(positions, normals, origin, s);
    return fillHoles(*fine, splatOnce(positions, normals, origin, wideSettings(s), release), s);
}

}  // namespace

openvdb::FloatGrid::Ptr splatPoints(std::span<const Vec3f> positions,
                                    std::span<const Vec3f> normals, const Vec3d& origin,
                                    const SplatSettings& s) {
    return splatChecked(positions, normals, origin, s, {});
}

openvdb::FloatGrid::Ptr splatPoints(std::vector<Vec3f>&& positions, std::vector<Vec3f>&& normals,
                                    const Vec3d& origin, const SplatSettings& s) {
    std::vector<Vec3f> p = std::move(positions), n = std::move(normals);
    return splatChecked(p, n, origin, s, [&] {
        p = std::vector<Vec3f>();
        n = std::vector<Vec3f>();
    });
}

}  // namespace vdbrecon
