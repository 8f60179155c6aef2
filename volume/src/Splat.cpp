#include "vdbrecon/volume/Splat.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include <openvdb/tools/SignedFloodFill.h>

#include "vdbrecon/volume/Error.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

namespace {

using Leaf = openvdb::FloatTree::LeafNodeType;
constexpr int kLeafDim = 8;

// Leaf origin packed into one key (21 bits per axis, offset to be non-negative): sorting by
// key orders leaves by x, then y, then z.
constexpr std::int64_t kKeyBias = 1 << 20;
std::uint64_t leafKey(int x, int y, int z) {
    return (static_cast<std::uint64_t>((x >> 3) + kKeyBias) << 42) |
           (static_cast<std::uint64_t>((y >> 3) + kKeyBias) << 21) |
           static_cast<std::uint64_t>((z >> 3) + kKeyBias);
}
openvdb::Coord keyOrigin(std::uint64_t key) {
    const auto axis = [&](int shift) {
        return static_cast<int>((static_cast<std::int64_t>((key >> shift) & ((1u << 21) - 1)) - kKeyBias) * kLeafDim);
    };
    return {axis(42), axis(21), axis(0)};
}

struct Entry {
    std::uint64_t key;
    std::uint32_t point;
    bool operator<(const Entry& o) const { return key != o.key ? key < o.key : point < o.point; }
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

}  // namespace

openvdb::FloatGrid::Ptr splatPoints(std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                                    const Vec3d& origin, const SplatSettings& s) {
    initializeOpenVdb();
    if (positions.size() != normals.size()) throw InputError("splat: one normal per point is required");
    if (!(s.voxelSize > 0) || !(s.bandVoxels >= 1)) throw InputError("splat: voxel size must be > 0 and band >= 1 voxel");
    if (positions.size() > 0xffffffffu) throw InputError("splat: more than 2^32 points; tile the input");
    const double h = s.voxelSize;
    const double W = s.bandVoxels * h;
    const double R = (s.radiusVoxels > 0 ? s.radiusVoxels : s.bandVoxels + 1.0) * h;
    const double reach = std::max(R, W);  // farthest voxel a point can influence
    const float background = static_cast<float>(W);
    const double invR2 = 1.0 / (R * R);

    auto grid = openvdb::FloatGrid::create(background);
    openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(h);
    xform->postTranslate(openvdb::Vec3d(origin[0], origin[1], origin[2]));
    grid->setTransform(xform);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setName("surface");
    const std::size_t n = positions.size();
    if (n == 0) return grid;

    // Index-space box of voxels a point can influence.
    auto span = [&](std::size_t i, int a, int& lo, int& hi) {
        const double c = positions[i][a] / h;
        lo = static_cast<int>(std::ceil(c - reach / h));
        hi = static_cast<int>(std::floor(c + reach / h));
    };
    // Pass 1 of 3: how many leaves each point touches; scan; fill (point, leaf) entries.
    std::vector<std::uint32_t> counts(n + 1, 0);
    run(s.threaded, n, 4096, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            std::uint32_t c = 1;
            for (int a = 0; a < 3; ++a) {
                int lo, hi;
                span(i, a, lo, hi);
                c *= static_cast<std::uint32_t>((hi >> 3) - (lo >> 3) + 1);
            }
            counts[i + 1] = c;
        }
    });
    for (std::size_t i = 0; i < n; ++i) counts[i + 1] += counts[i];
    std::vector<Entry> entries(counts[n]);
    run(s.threaded, n, 4096, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            int lo[3], hi[3];
            for (int a = 0; a < 3; ++a) span(i, a, lo[a], hi[a]);
            std::uint32_t k = counts[i];
            for (int x = lo[0] >> 3; x <= hi[0] >> 3; ++x)
                for (int y = lo[1] >> 3; y <= hi[1] >> 3; ++y)
                    for (int z = lo[2] >> 3; z <= hi[2] >> 3; ++z)
                        entries[k++] = {leafKey(x * kLeafDim, y * kLeafDim, z * kLeafDim),
                                        static_cast<std::uint32_t>(i)};
        }
    });
    // (key, point) is a total order, so the parallel sort's result does not depend on threads.
    if (s.threaded) {
        tbb::parallel_sort(entries.begin(), entries.end());
    } else {
        std::sort(entries.begin(), entries.end());
    }
    std::vector<std::size_t> groupStart;
    for (std::size_t e = 0; e < entries.size(); ++e) {
        if (e == 0 || entries[e].key != entries[e - 1].key) groupStart.push_back(e);
    }
    groupStart.push_back(entries.size());
    const std::size_t leaves = groupStart.size() - 1;

    // Pass 2 of 3: each leaf on its own, summing its points in index order.
    std::vector<std::unique_ptr<Leaf>> built(leaves);
    run(s.threaded, leaves, 8, [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<double> sumWD(512), sumW(512), nearest(512);
        for (std::size_t g = r.begin(); g != r.end(); ++g) {
            const openvdb::Coord o = keyOrigin(entries[groupStart[g]].key);
            std::fill(sumWD.begin(), sumWD.end(), 0.0);
            std::fill(sumW.begin(), sumW.end(), 0.0);
            std::fill(nearest.begin(), nearest.end(), std::numeric_limits<double>::infinity());
            for (std::size_t e = groupStart[g]; e < groupStart[g + 1]; ++e) {
                const std::uint32_t i = entries[e].point;
                const Vec3f& p = positions[i];
                const Vec3f& nn = normals[i];
                int lo[3], hi[3];
                for (int a = 0; a < 3; ++a) {
                    span(i, a, lo[a], hi[a]);
                    lo[a] = std::max(lo[a], o[a]) - o[a];
                    hi[a] = std::min(hi[a], o[a] + kLeafDim - 1) - o[a];
                }
                // Only voxels inside the point's sphere of influence: per (x, y) row the z
                // range of the sphere (2.7 times fewer visits than the bounding cube).
                const double reach2 = reach * reach;
                for (int x = lo[0]; x <= hi[0]; ++x) {
                    const double dx = (o[0] + x) * h - p[0];
                    for (int y = lo[1]; y <= hi[1]; ++y) {
                        const double dy = (o[1] + y) * h - p[1];
                        const double rz2 = reach2 - dx * dx - dy * dy;
                        if (rz2 < 0) continue;
                        const double rz = std::sqrt(rz2);
                        const int z0 = std::max(lo[2], static_cast<int>(std::ceil((p[2] - rz) / h)) - o[2]);
                        const int z1 = std::min(hi[2], static_cast<int>(std::floor((p[2] + rz) / h)) - o[2]);
                        // Row constants hoisted: the z loop is a few multiply-adds.
                        const double rowR2 = dx * dx + dy * dy;
                        const double rowDot = nn[0] * dx + nn[1] * dy;
                        const int row = (x << 6) | (y << 3);
                        for (int z = z0; z <= z1; ++z) {
                            const double dz = (o[2] + z) * h - p[2];
                            const double r2 = rowR2 + dz * dz;
                            const int v = row | z;
                            nearest[v] = std::min(nearest[v], r2);
                            const double q = std::max(0.0, 1.0 - r2 * invR2);
                            const double w = q * q;
                            sumW[v] += w;
                            sumWD[v] += w * (rowDot + nn[2] * dz);
                        }
                    }
                }
            }
            auto leaf = std::make_unique<Leaf>(o, background, false);
            bool any = false;
            for (int v = 0; v < 512; ++v) {
                if (sumW[v] <= 0.0 || nearest[v] > W * W) continue;
                const double d = std::clamp(sumWD[v] / sumW[v], -W, W);
                leaf->setValueOn(static_cast<openvdb::Index>(v), static_cast<float>(d));
                any = true;
            }
            if (any) built[g] = std::move(leaf);
        }
    });

    // Pass 3 of 3: leaves join the tree in key order; then inactive voxels get their sign.
    openvdb::FloatTree& tree = grid->tree();
    for (auto& leaf : built) {
        if (leaf) tree.addLeaf(leaf.release());
    }
    openvdb::tools::signedFloodFill(tree, s.threaded);
    return grid;
}

}  // namespace vdbrecon
