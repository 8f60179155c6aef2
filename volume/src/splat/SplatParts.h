#pragma once
// Private to the splat (Splat.h states the method): the data its passes hand each other and
// the passes themselves, in the order splatOnce() runs them.
//   Bucketing.cpp  step 1, points into cells (a radix sort); step 2, the leaves they reach;
//                  for step 3, the points that reach one leaf
//   Curvature.cpp  step 1b, each point's curvature from its neighbours' normals
//   Creases.cpp    step 3, a leaf's normal groups
//   Kernel.cpp     step 3, a leaf's sums and values (the SIMD kernels)
//   Splat.cpp      the steps in order, hole filling, checks and the public functions
// Every file of the splat is compiled without floating-point contraction (CMakeLists.txt),
// so every build rounds alike and the grid does not depend on the CPU.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "vdbrecon/base/Memory.h"
#include "vdbrecon/base/Types.h"

namespace vdbrecon::detail::splat {

constexpr int kLeafDim = 8;

// The points' index coordinates. Voxel (i, j, k) is centred on anchor + h (i, j, k), where the
// anchor is latticeAnchor(origin) (SplatSettings.h), so a point p relative to the origin sits
// at p / h + shift, shift = (origin - anchor) / h (at most 2048 voxels).
struct Lattice {
    double invH;
    double shift[3];
    double index(float p, int a) const { return p * invH + shift[a]; }
};
constexpr int kLeafVoxels = kLeafDim * kLeafDim * kLeafDim;
// Points are bucketed by cells of kCellDim^3 voxels, a leaf's eighth: a leaf then visits only
// the cells within reach of it, not whole neighbour leaves, most of whose points would miss it.
constexpr int kCellDim = 4;
constexpr int kCellShift = 2;

// Leaf or cell coordinates (index >> 3 or >> 2) packed into one key, 21 bits per axis offset
// to be non-negative: sorting by key orders them by x, then y, then z.
constexpr std::int64_t kKeyBias = 1 << 20;
inline std::uint64_t gridKey(int lx, int ly, int lz) {
    return (static_cast<std::uint64_t>(lx + kKeyBias) << 42) |
           (static_cast<std::uint64_t>(ly + kKeyBias) << 21) |
           static_cast<std::uint64_t>(lz + kKeyBias);
}
inline int keyAxis(std::uint64_t key, int shift) {
    return static_cast<int>(static_cast<std::int64_t>((key >> shift) & ((1u << 21) - 1)) -
                            kKeyBias);
}

// The points whose own cell (the cell holding floor(p / h)) is `key`: points[begin, end), with
// their bounds in index units relative to that cell's origin, and the direction bin all their
// normals share (kMixedBins when they do not).
struct Bucket {
    std::uint64_t key;
    std::uint32_t begin, end;
    float lo[3], hi[3];
    std::uint32_t bin;
    float stretch;  // the largest of its points' (LocalPoint::stretch)
};
constexpr std::uint32_t kMixedBins = 0xffffffffu;

// A point in bucket order, in index units relative to its own cell's origin (so in [0, 4)),
// with its unit normal, half its mean curvature (1 / voxels, positive where the surface
// curves away from the normal, as a sphere's outside does), its noise share (Splat.h; 0
// for clean samples, 1 for noisy ones) and its shape operator's anisotropy: (s11 - s22) / 2
// and s12 in tangentBasis(n), so that its principal curvatures are 2k plus and minus
// |aniso| (0 where it is not fitted), and its stretch: the factor (1 where the samples are
// dense) by which its support radius, band and reach exceed the settings' (Splat.h): the
// kernel reads these sequentially. (Its direction bin is kept in an array of its own, read
// only for leaves at creases.)
struct LocalPoint {
    float q[3];
    float n[3];
    float k;
    float noisy;
    float aniso[2];
    float stretch;
};

// An orthonormal basis (t1, t2) of the plane normal to the unit vector n, a function of n alone
// (Duff et al. 2017, "Building an orthonormal basis, revisited": no branch but on n's z sign).
inline void tangentBasis(const float n[3], float t1[3], float t2[3]) {
    const float sign = n[2] >= 0.0f ? 1.0f : -1.0f;
    const float a = -1.0f / (sign + n[2]);
    const float b = n[0] * n[1] * a;
    t1[0] = 1.0f + sign * n[0] * n[0] * a;
    t1[1] = sign * b;
    t1[2] = -sign * n[0];
    t2[0] = b;
    t2[1] = sign + n[1] * n[1] * a;
    t2[2] = -n[1];
}

// Normal directions fall in 54 bins: the cube face the normal points through, cut 3 x 3.
// A leaf's points are grouped by merging bins whose mean normals are close (see leafGroups).
constexpr int kBins = 54;

// Index coordinates (voxels) a point may have: its cell and every leaf and cell within its
// reach must fit gridKey's 21 bits per axis.
constexpr double kIndexLimit = double(kKeyBias) * kCellDim;
constexpr double kMaxReachVoxels = 256;

// Eight floats, one leaf row along z, as a GCC/Clang vector: the compilers turn the row
// arithmetic into SIMD instructions of whatever width the target has.
using Row = float __attribute__((vector_size(32)));
using Mask =
    std::int32_t __attribute__((vector_size(32)));  // a Row comparison: all bits set where true

// The Row code is built for several targets and picked at run time (GCC on x86-64): the
// 8-lane code also for x86-64-v3 (AVX2), the 16-lane kernel for x86-64-v4 (AVX-512). Not under
// ThreadSanitizer: it instruments the clones' resolvers, which the loader runs while relocating
// the library, before the sanitizer's runtime exists (the library then crashes on load).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_THREAD__)
#define VDBRECON_SPLAT_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#define VDBRECON_SPLAT_WIDE_CLONES __attribute__((target_clones("arch=x86-64-v4", "default")))
#else
#define VDBRECON_SPLAT_CLONES
#define VDBRECON_SPLAT_WIDE_CLONES
#endif

// At most this many normal groups per leaf; a leaf whose points fall in more (vegetation,
// clutter) is summed as one group.
constexpr int kMaxGroups = 4;

// Per-leaf sums, in index units, one Row per (x, y) of the leaf (offset x * 8 + y), per normal
// group. nearest2 (the least r^2 - (s W)^2 over the points of any group, finishLeaf()) is
// kept only when R > W, where a weight alone does not tell that a point lies within the band.
struct GroupSums {
    Row w[64];
    Row wd[64];
    Row c[64], cd[64], nw[64];  // with a core only; c and cd without the tail (Kernel.cpp)
};
struct LeafSums {
    GroupSums group[kMaxGroups];
    Row nearest2[64];
};

// A point's distance as a quadric in d = x - p (Splat.h): f = n . d + d^T Q d, with the
// symmetric Q = k I + A / 2, A its anisotropy (LocalPoint::aniso) as a 3 x 3 form.
struct PointQuadric {
    float xx, yy, zz, xy, xz, yz;
};
PointQuadric pointQuadric(const LocalPoint& p);

// The points that reach one leaf, relative to the leaf's origin, in the leaf's fixed order
// (its cells in `near` order, each in its bucket's order), with their quadrics and direction
// bins. Reused from leaf to leaf by one thread.
struct LeafPoints {
    Buffer<LocalPoint> points;      // the first `size` hold the leaf's points
    Buffer<PointQuadric> quadrics;  // theirs
    Buffer<std::uint8_t> bins;
    Buffer<std::uint32_t> slabs;      // scratch for the kernel's per-slab point lists
    Buffer<std::uint32_t> coreSlabs;  // and for those within the core radius
    std::size_t size = 0;
    bool oneBin = true;  // every bucket within reach holds points of one and the same bin
};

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
// A slab's half: 4 rows of voxels, y from 4 * half to 4 * half + 3. The kernel takes the
// points of a slab half by half, so a point that reaches only one half (its y lies on that
// side) costs half as much.
constexpr int kHalves = 2;
constexpr int kLists = kHalves * kLeafDim;  // per (half, x): list (half * 8 + x)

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

// Step 1: buckets the points by their own cell, orders each bucket by its points' values,
// and copies them in bucket order, relative to their cell (none stretched yet), with each
// bucket's box of the leaves within `reach` (step 2's input).
/// @throw InputError naming the first point that is not finite or lies too far from the
/// origin for the keys (2^22 voxels, less `farthest`, the most a point may reach, and a leaf).
void bucketPoints(bool threaded, std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                  const Lattice& lattice, float reach, float farthest, BucketedPoints& out);

// Step 1b (Curvature.cpp): each point's stretch, mean curvature and anisotropy (Splat.h
// states the rules), into LocalPoint::stretch, k and aniso, and each bucket's largest
// stretch: the sparse stretch from the points' neighbours, evened out over regions of 3^3
// cells (with `limit` > 1, the largest stretch), then the fits from the normals of the points
// within each point's radius (`radius` voxels times its stretch). Returns the number of
// isolated points, whose `keep` flag is 0 (keep is sized and filled for every point). With
// core > 0 (the core radius, voxels), also each point's noise share (LocalPoint::noisy) from
// the spread of its cell's points (without, every share is 1), and with limit > 1 the noisy
// stretch: a region of noisy cells stretches its points, whose curvature is then limited as
// for that radius (the buckets' stretches are remade by dropPoints()).
// `wide`: with the AVX-512 code where it is built (the same values either way).
std::size_t estimateCurvatures(bool threaded, bool wide, BucketedPoints& bucketed, float radius,
                               float core, float limit, Buffer<std::uint8_t>& keep);
// Step 1c: drops the points whose `keep` is 0 (none when `keep` is empty), keeping the order
// of the others, and remakes the buckets' bounds, bins, stretches and leaf boxes for `reach`
// (times each bucket's stretch).
void dropPoints(bool threaded, const Buffer<std::uint8_t>& keep, float reach, BucketedPoints& out);

// Step 2: the keys of the leaves the points reach, sorted, each once.
Buffer<std::uint64_t> reachedLeaves(bool threaded, BucketedPoints& bucketed);

// For step 3: per leaf of `leafKeys` (reachedLeaves()), the largest stretch of the buckets
// whose leaf boxes hold it, at least 1: its points lie within the reach times that of it.
Buffer<float> leafStretches(bool threaded, const BucketedPoints& bucketed,
                            const Buffer<std::uint64_t>& leafKeys);

// For step 3: the buckets whose cells lie within `reachVoxels` of the leaf at leaf
// coordinates `leaf`, in key order, into `near` (sized for the most); returns their count.
int nearBuckets(const int leaf[3], const Buffer<Bucket>& buckets, int reachVoxels,
                std::vector<const Bucket*>& near);
// The cells per axis that nearBuckets() may visit.
int nearCellsPerAxis(int reachVoxels);
// The buckets whose cells lie in the box of cell coordinates [lo, hi], in key order, into
// `near` (sized for the box); returns their count.
int bucketsInBox(const int lo[3], const int hi[3], const Buffer<Bucket>& buckets,
                 const Bucket** near);

// For step 3: the points of `near` that reach the leaf (within `reach` times their stretch),
// relative to its origin.
void gatherLeafPoints(const int leaf[3], const Bucket* const* near, int count,
                      const LocalPoint* points, const std::uint8_t* pointBins, float reach,
                      LeafPoints& out);

// Step 3: the normal groups of one leaf (Creases.cpp).
LeafGroups leafGroups(const LeafPoints& reaching);

// With a core (SplatSettings::coreVoxels), the support's weight enters at this share.
constexpr float kCoreTail = 0.02f;
// A cell's points' noise share goes from 0 to 1 as the mean distance (RMS, voxels) of their
// neighbours within the core radius from their tangent spheres goes from kCleanSpread to
// kNoisySpread.
constexpr float kCleanSpread = 0.2f;
constexpr float kNoisySpread = 0.25f;

// Step 3: the kernel (Kernel.cpp).
// The kernel's weight in index units (Splat.h): (1 - r^2 / R^2)^4 inside R; with a core
// (tail > 0) also (1 - r^2 / C^2)^4 inside the core radius C plus tail times the first.
// A point's own support and band are the settings' times its stretch s: 1 / (s R)^2 is invR2
// / s^2, (s W)^2 is W2 s^2 (exact for s = 1).
struct KernelWeights {
    float invR2;
    float invCore2;
    float tail;
    float W2;
};
// The kernel's width for SplatSettings::simdLanes: 16 lanes where the CPU has AVX-512, else 8.
int kernelLanes(int requested);
// The points of normal group `group` that reach each slab half (within `reach`, times their
// stretch where `stretched`), as lists `stride` apart; `compress` picks the AVX-512 builder
// where it is built (the same lists either way).
void buildSlabLists(bool compress, const LeafPoints& reaching, const LeafGroups& groups, int group,
                    float reach, bool stretched, std::uint32_t* lists, std::size_t stride,
                    int counts[kLists]);
// Adds the listed points to every voxel of their slab halves: 8 or 16 lanes, the same sums.
void accumulateSlabs8(GroupSums& sums, Row* nearest2, bool trackNearest, const LocalPoint* points,
                      const PointQuadric* quadrics, const std::uint32_t* lists,
                      std::size_t capacity, const int counts[kLists], const KernelWeights& weights);
void accumulateSlabs16(GroupSums& sums, Row* nearest2, bool trackNearest, const LocalPoint* points,
                       const PointQuadric* quadrics, const std::uint32_t* lists,
                       std::size_t capacity, const int counts[kLists],
                       const KernelWeights& weights);
// With a core: the core's sums c and cd (Kernel.cpp, Acc) of the listed points, those within
// the core radius of their slab halves (buildSlabLists() at that radius, unstretched).
void accumulateCore8(GroupSums& sums, const LocalPoint* points, const PointQuadric* quadrics,
                     const std::uint32_t* lists, std::size_t capacity, const int counts[kLists],
                     const KernelWeights& weights);
void accumulateCore16(GroupSums& sums, const LocalPoint* points, const PointQuadric* quadrics,
                      const std::uint32_t* lists, std::size_t capacity, const int counts[kLists],
                      const KernelWeights& weights);
// A leaf's values (world units, clamped to the band W) and active mask (one 64-bit word per
// x) from its sums; false when no voxel is active. tail: the core's (KernelWeights; 0 without
// a core, as in a leaf whose points are all noisy). nearest2 holds, per voxel, the least over
// the points of r^2 - (s W)^2 (s: the point's stretch): the voxel is within a point's band
// where it is at most 0.
bool finishLeaf(const LeafSums& sums, const LeafGroups& groups, bool trackNearest, float tail,
                float W, float h, float background, float* values, std::uint64_t words[kLeafDim]);

}  // namespace vdbrecon::detail::splat
