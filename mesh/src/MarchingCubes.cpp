// Leaf-parallel marching cubes over OpenVDB grids (see MarchingCubes.h for the contract).
#include "vdbrecon/mesh/MarchingCubes.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <vector>

#include <openvdb/tools/Morphology.h>
#include <openvdb/tree/ValueAccessor.h>

#include "vdbrecon/mesh/MarchingCubesTable.h"
#include "vdbrecon/volume/Error.h"
#include "vdbrecon/volume/LocalFrame.h"

namespace vdbrecon {

namespace {

constexpr int kLeafDim = 8;
// A leaf's block holds local coordinates -1 .. 9 on each axis: cubes with minimum corner
// -1 .. 7 (the -1 layer only to learn which of the leaf's own edges they use) and gradients
// at corners 0 .. 8.
constexpr int kBlockLo = -1;
constexpr int kBlockDim = 11;
constexpr int kEdgeBits = 3 * kLeafDim * kLeafDim * kLeafDim;  // owned edges: 3 axes x 512
constexpr int kEdgeWords = kEdgeBits / 64;

inline int blockIndex(int x, int y, int z) {
    return ((x - kBlockLo) * kBlockDim + (y - kBlockLo)) * kBlockDim + (z - kBlockLo);
}
inline int edgeBit(int axis, int x, int y, int z) { return (axis << 9) | (x << 6) | (y << 3) | z; }
inline int cornerOffset(int corner, int axis) { return (corner >> axis) & 1; }

// Per-leaf results of pass 1, read by the leaf itself and its -x/-y/-z neighbours in pass 2.
struct LeafEdges {
    std::array<std::uint64_t, kEdgeWords> used{};    ///< owned edges that carry a vertex
    std::array<std::uint32_t, kEdgeWords> before{};  ///< used bits in earlier words
    std::uint32_t vertexCount = 0;
    std::uint32_t triangleCount = 0;

    std::uint32_t rank(int bit) const {
        const int w = bit >> 6;
        const std::uint64_t below = used[w] & ((std::uint64_t{1} << (bit & 63)) - 1);
        return before[w] + static_cast<std::uint32_t>(std::popcount(below));
    }
};

template <typename GridT>
class Extractor {
public:
    using TreeT = typename GridT::TreeType;
    using LeafT = typename TreeT::LeafNodeType;
    using ValueT = typename GridT::ValueType;
    using Accessor = openvdb::tree::ValueAccessor<const TreeT>;
    static_assert(LeafT::DIM == kLeafDim, "vdbrecon expects 8^3 leaf nodes");

    Extractor(const GridT& grid, const MarchingCubesSettings& settings)
        : mGrid(grid), mTree(grid.tree()), mIso(static_cast<ValueT>(settings.isovalue)),
          mThreaded(settings.threaded) {
        // Snapshot the work list in tree order; every pass indexes it.
        for (auto it = mTree.cbeginLeaf(); it; ++it) mLeaves.push_back(it.getLeaf());
        mByOrigin.reserve(mLeaves.size());
        for (std::size_t i = 0; i < mLeaves.size(); ++i) {
            mByOrigin.emplace_back(mLeaves[i]->origin(), static_cast<std::uint32_t>(i));
        }
        std::sort(mByOrigin.begin(), mByOrigin.end(),
                  [](const auto& a, const auto& b) { return a.first < b.first; });
        mEdges.resize(mLeaves.size());
    }

    TriangleMesh run() {
        TriangleMesh mesh;
        if (mLeaves.empty()) return mesh;
        // Pass 1 of 2: which owned edges carry a vertex, how many triangles each leaf makes.
        forEachLeaf([this](std::size_t i, Block& block, Accessor& acc) { count(i, block, acc); });
        // Exclusive scans: leaf i writes vertices [mVertexStart[i], ...) and triangles
        // [mTriangleStart[i], ...).
        mVertexStart.resize(mLeaves.size());
        mTriangleStart.resize(mLeaves.size());
        std::uint64_t vertices = 0, triangles = 0;
        for (std::size_t i = 0; i < mLeaves.size(); ++i) {
            mVertexStart[i] = vertices;
            mTriangleStart[i] = triangles;
            vertices += mEdges[i].vertexCount;
            triangles += mEdges[i].triangleCount;
        }
        if (vertices > std::numeric_limits<std::uint32_t>::max()) {
            throw ResourceError("mesh would have more than 2^32 vertices; tile the volume");
        }
        const openvdb::Vec3d first = mGrid.transform().indexToWorld(mLeaves.front()->origin());
        mesh.origin = chooseOrigin({first.x(), first.y(), first.z()});
        mesh.positions.resize(vertices);
        mesh.normals.resize(vertices);
        mesh.triangles.resize(triangles);
        mOut = &mesh;
        // A mirroring transform turns index-space counter-clockwise into world clockwise.
        mFlip = mGrid.transform().baseMap()->determinant() < 0.0;
        // Pass 2 of 2: fill the ranges.
        forEachLeaf([this](std::size_t i, Block& block, Accessor& acc) { fill(i, block, acc); });
        return mesh;
    }

private:
    struct Block {
        std::array<ValueT, kBlockDim * kBlockDim * kBlockDim> value;
        std::array<std::uint8_t, kBlockDim * kBlockDim * kBlockDim> on;
    };

    template <typename Body>
    void forEachLeaf(const Body& body) {
        // Accessors and scratch blocks are per task, never shared.
        auto range = [&](const tbb::blocked_range<std::size_t>& r) {
            Accessor acc(mTree);
            auto block = std::make_unique<Block>();
            for (std::size_t i = r.begin(); i != r.end(); ++i) body(i, *block, acc);
        };
        const tbb::blocked_range<std::size_t> all(0, mLeaves.size(), 16);
        if (mThreaded) {
            tbb::parallel_for(all, range);
        } else {
            range(all);
        }
    }

    // Copies values and active states around leaf i into the block, reading each neighbour
    // leaf's buffer directly.
    void load(std::size_t i, Block& b, Accessor& acc) const {
        const openvdb::Coord o = mLeaves[i]->origin();
        for (int dx = -1; dx <= 1; ++dx) {
            for (int dy = -1; dy <= 1; ++dy) {
                for (int dz = -1; dz <= 1; ++dz) {
                    const openvdb::Coord no = o + openvdb::Coord(dx * kLeafDim, dy * kLeafDim, dz * kLeafDim);
                    const LeafT* leaf =
                        (dx | dy | dz) == 0 ? mLeaves[i] : acc.probeConstLeaf(no);
                    // Local ranges of the block this neighbour covers.
                    const int lo[3] = {dx < 0 ? -1 : dx * 8, dy < 0 ? -1 : dy * 8, dz < 0 ? -1 : dz * 8};
                    const int hi[3] = {dx < 0 ? -1 : dx * 8 + (dx ? 1 : 7),
                                       dy < 0 ? -1 : dy * 8 + (dy ? 1 : 7),
                                       dz < 0 ? -1 : dz * 8 + (dz ? 1 : 7)};
                    const ValueT fill = leaf ? ValueT(0) : acc.getValue(no);
                    for (int x = lo[0]; x <= hi[0]; ++x) {
                        for (int y = lo[1]; y <= hi[1]; ++y) {
                            for (int z = lo[2]; z <= hi[2]; ++z) {
                                const int bi = blockIndex(x, y, z);
                                if (!leaf) {
                                    b.value[bi] = fill;
                                    b.on[bi] = 0;
                                    continue;
                                }
                                const openvdb::Index n =
                                    LeafT::coordToOffset(o + openvdb::Coord(x, y, z));
                                b.value[bi] = leaf->getValue(n);
                                b.on[bi] = leaf->isValueOn(n) ? 1 : 0;
                            }
                        }
                    }
                }
            }
        }
    }

    // Case of the cube with minimum corner (x, y, z), 0 when a corner is inactive.
    int cubeCase(const Block& b, int x, int y, int z) const {
        int c = 0;
        for (int k = 0; k < 8; ++k) {
            const int bi = blockIndex(x + cornerOffset(k, 0), y + cornerOffset(k, 1), z + cornerOffset(k, 2));
            if (!b.on[bi]) return 0;
            if (b.value[bi] >= mIso) c |= 1 << k;
        }
        return c;
    }

    void count(std::size_t i, Block& b, Accessor& acc) {
        load(i, b, acc);
        LeafEdges& out = mEdges[i];
        const auto& table = mc::cubeCases();
        std::uint32_t triangles = 0;
        for (int x = -1; x < kLeafDim; ++x) {
            for (int y = -1; y < kLeafDim; ++y) {
                for (int z = -1; z < kLeafDim; ++z) {
                    const int c = cubeCase(b, x, y, z);
                    if (c == 0 || c == 255) continue;
                    const bool owned = x >= 0 && y >= 0 && z >= 0;
                    if (owned) triangles += table[c].triangleCount;
                    for (std::uint16_t m = table[c].edgeMask; m; m &= m - 1) {
                        const int e = std::countr_zero(m);
                        const int c0 = mc::kEdgeCorners[e][0];
                        const int ex = x + cornerOffset(c0, 0), ey = y + cornerOffset(c0, 1),
                                  ez = z + cornerOffset(c0, 2);
                        if (ex < 0 || ey < 0 || ez < 0 || ex >= kLeafDim || ey >= kLeafDim ||
                            ez >= kLeafDim) {
                            continue;  // owned by another leaf
                        }
                        const int bit = edgeBit(e / 4, ex, ey, ez);
                        out.used[bit >> 6] |= std::uint64_t{1} << (bit & 63);
                    }
                }
            }
        }
        std::uint32_t running = 0;
        for (int w = 0; w < kEdgeWords; ++w) {
            out.before[w] = running;
            running += static_cast<std::uint32_t>(std::popcount(out.used[w]));
        }
        out.vertexCount = running;
        out.triangleCount = triangles;
    }

    // Index-space gradient at a block corner: central differences, one-sided where a
    // neighbour lies outside the band.
    openvdb::Vec3d gradient(const Block& b, int x, int y, int z) const {
        openvdb::Vec3d g;
        const int at = blockIndex(x, y, z);
        const int step[3] = {kBlockDim * kBlockDim, kBlockDim, 1};
        for (int a = 0; a < 3; ++a) {
            const int lo = at - step[a], hi = at + step[a];
            const double v = b.value[at];
            if (b.on[lo] && b.on[hi]) {
                g[a] = 0.5 * (double(b.value[hi]) - double(b.value[lo]));
            } else if (b.on[hi]) {
                g[a] = double(b.value[hi]) - v;
            } else if (b.on[lo]) {
                g[a] = v - double(b.value[lo]);
            } else {
                g[a] = 0.0;
            }
        }
        return g;
    }

    void fill(std::size_t i, Block& b, Accessor& acc) const {
        load(i, b, acc);
        const LeafEdges& own = mEdges[i];
        const openvdb::Coord o = mLeaves[i]->origin();
        const openvdb::math::Transform& xform = mGrid.transform();
        const auto& table = mc::cubeCases();

        // Vertices, in the order of the owned-edge bits.
        std::uint64_t v = mVertexStart[i];
        for (int w = 0; w < kEdgeWords; ++w) {
            for (std::uint64_t m = own.used[w]; m; m &= m - 1) {
                const int bit = (w << 6) | std::countr_zero(m);
                const int axis = bit >> 9, x = (bit >> 6) & 7, y = (bit >> 3) & 7, z = bit & 7;
                const int x1 = x + (axis == 0), y1 = y + (axis == 1), z1 = z + (axis == 2);
                const double v0 = b.value[blockIndex(x, y, z)];
                const double v1 = b.value[blockIndex(x1, y1, z1)];
                const double t = (double(mIso) - v0) / (v1 - v0);
                openvdb::Vec3d p(o.x() + x, o.y() + y, o.z() + z);
                p[axis] += t;
                const openvdb::Vec3d gi =
                    gradient(b, x, y, z) * (1.0 - t) + gradient(b, x1, y1, z1) * t;
                const openvdb::Vec3d w3 = xform.indexToWorld(p);
                openvdb::Vec3d n = xform.baseMap()->applyIJT(gi, p);
                const double len = n.length();
                if (len > 0.0) n /= len;
                mOut->positions[v] = {static_cast<float>(w3.x() - mOut->origin[0]),
                                      static_cast<float>(w3.y() - mOut->origin[1]),
                                      static_cast<float>(w3.z() - mOut->origin[2])};
                mOut->normals[v] = {static_cast<float>(n.x()), static_cast<float>(n.y()),
                                    static_cast<float>(n.z())};
                ++v;
            }
        }

        // The up to eight leaves that own the edges of this leaf's cubes: this one and its
        // +x, +y, +z neighbours.
        std::array<const LeafEdges*, 8> owner{};
        std::array<std::uint64_t, 8> ownerStart{};
        for (int k = 0; k < 8; ++k) {
            const openvdb::Coord no =
                o + openvdb::Coord(cornerOffset(k, 0) * kLeafDim, cornerOffset(k, 1) * kLeafDim, cornerOffset(k, 2) * kLeafDim);
            const auto it = std::lower_bound(mByOrigin.begin(), mByOrigin.end(), no,
                                             [](const auto& e, const openvdb::Coord& c) { return e.first < c; });
            if (it != mByOrigin.end() && it->first == no) {
                owner[k] = &mEdges[it->second];
                ownerStart[k] = mVertexStart[it->second];
            }
        }

        std::uint64_t t = mTriangleStart[i];
        for (int x = 0; x < kLeafDim; ++x) {
            for (int y = 0; y < kLeafDim; ++y) {
                for (int z = 0; z < kLeafDim; ++z) {
                    const int c = cubeCase(b, x, y, z);
                    const mc::CubeCase& cc = table[c];
                    for (int tri = 0; tri < cc.triangleCount; ++tri) {
                        std::array<std::uint32_t, 3> idx;
                        for (int k = 0; k < 3; ++k) {
                            const int e = cc.triangles[3 * tri + k];
                            const int c0 = mc::kEdgeCorners[e][0];
                            const int ex = x + cornerOffset(c0, 0), ey = y + cornerOffset(c0, 1),
                                      ez = z + cornerOffset(c0, 2);
                            const int ox = ex >> 3, oy = ey >> 3, oz = ez >> 3;
                            const int k8 = ox | (oy << 1) | (oz << 2);
                            // The owner exists: the edge's lower end is an active corner.
                            const int bit = edgeBit(e / 4, ex & 7, ey & 7, ez & 7);
                            idx[k] = static_cast<std::uint32_t>(ownerStart[k8] + owner[k8]->rank(bit));
                        }
                        if (mFlip) std::swap(idx[1], idx[2]);
                        mOut->triangles[t++] = idx;
                    }
                }
            }
        }
    }

    const GridT& mGrid;
    const TreeT& mTree;
    ValueT mIso;
    bool mThreaded;
    std::vector<const LeafT*> mLeaves;
    std::vector<std::pair<openvdb::Coord, std::uint32_t>> mByOrigin;  ///< sorted for lookups
    std::vector<LeafEdges> mEdges;
    std::vector<std::uint64_t> mVertexStart, mTriangleStart;
    TriangleMesh* mOut = nullptr;
    bool mFlip = false;
};

template <typename GridT>
TriangleMesh extract(const GridT& grid, const MarchingCubesSettings& settings) {
    const bool levelSet = grid.getGridClass() == openvdb::GRID_LEVEL_SET;
    if (levelSet && !grid.tree().hasActiveTiles()) return Extractor<GridT>(grid, settings).run();
    // Active tiles hold values without leaves: voxelize a copy so every active voxel is in a
    // leaf. In a level set an inactive voxel lies outside the band and has no distance; in
    // any other grid (a fog volume) it holds the background value, a real sample, so the
    // copy's active region grows by one voxel to let every cube touching an active voxel
    // take part.
    typename GridT::Ptr copy = grid.deepCopy();
    copy->tree().voxelizeActiveTiles();
    if (!levelSet) {
        openvdb::tools::dilateActiveValues(copy->tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                           openvdb::tools::EXPAND_TILES);
        copy->tree().voxelizeActiveTiles();
    }
    return Extractor<GridT>(*copy, settings).run();
}

}  // namespace

TriangleMesh extractSurface(const openvdb::FloatGrid& grid, const MarchingCubesSettings& settings) {
    return extract(grid, settings);
}

TriangleMesh extractSurface(const openvdb::DoubleGrid& grid, const MarchingCubesSettings& settings) {
    return extract(grid, settings);
}

}  // namespace vdbrecon
