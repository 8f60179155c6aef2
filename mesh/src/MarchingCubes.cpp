// Leaf-parallel marching cubes over OpenVDB grids (see MarchingCubes.h for the contract).
//
// Pass 0 (per leaf): label bits (value >= isovalue) and active bits, 512 each, and the
// indices of the 26 neighbouring leaves. Passes 1 and 2 then work on bit columns: for each
// (x, y) of a leaf's 11 x 11 neighbourhood, an 11-bit mask over z, so that whole columns of
// cubes are classified with a few AND/OR operations and only cubes that are complete (all
// corners active) and cut by the surface are visited one by one.
#include "vdbrecon/mesh/MarchingCubes.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include <openvdb/tools/Morphology.h>

#include "MarchingCubesParts.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/LocalFrame.h"
#include "vdbrecon/base/Memory.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/mesh/MarchingCubesTable.h"

namespace vdbrecon {

namespace {

using namespace detail::mc;

// The edges whose lower ends lie in a leaf's lattice of cube corners 0 .. 8: edge (axis, x, y, z)
// is number latticeEdge(axis, x, y, z). They are the edges of the leaf's own cubes: its own
// (lower end in 0 .. 7) and those on its +x, +y, +z faces that its neighbours own.
constexpr int kLattice = kLeafDim + 1;
constexpr int latticeEdge(int axis, int x, int y, int z) {
    return ((axis * kLattice + x) * kLattice + y) * kLattice + z;
}

// Edge e of a cube as an offset from latticeEdge(0, x, y, z) of the cube's minimum corner.
constexpr std::array<int, 12> kEdgeLatticeOffset = [] {
    std::array<int, 12> offset{};
    for (int e = 0; e < 12; ++e) {
        const int c0 = mc::kEdgeCorners[e][0];
        offset[e] =
            latticeEdge(e / 4, cornerOffset(c0, 0), cornerOffset(c0, 1), cornerOffset(c0, 2));
    }
    return offset;
}();

// Eight 16-bit columns (y = y0 .. y0 + 7) at once; GCC and Clang compile these to the target's
// vector instructions or to scalar code.
using U16x8 = std::uint16_t __attribute__((vector_size(16)));
using U8x8 = std::uint8_t __attribute__((vector_size(8)));

inline U16x8 load8(const std::uint16_t* p) {
    U16x8 v;
    std::memcpy(&v, p, sizeof v);
    return v;
}
inline void store8(std::uint16_t* p, U16x8 v) {
    std::memcpy(p, &v, sizeof v);
}
// The low byte of lane y as byte y (bits 8y .. 8y + 7) of a word.
inline std::uint64_t lowBytes(U16x8 v) {
    const U8x8 bytes = __builtin_convertvector(v, U8x8);
    std::uint64_t word;
    std::memcpy(&word, &bytes, sizeof word);
    if constexpr (std::endian::native == std::endian::big) word = __builtin_bswap64(word);
    return word;
}

// The complete cubes cut by the surface among the leaf's own cubes in the cube columns at
// (x, y), y = 0 .. 7: lane y, bit z + 1 for the cube with minimum corner z, z in 0 .. 7. A cube
// is complete when its eight corners are active, and cut when they are not all of one label.
inline U16x8 ownedCuts(const Columns& c, int x) {
    const std::uint16_t* a0 = c.active[static_cast<std::size_t>(x + 1)].data() + 1;
    const std::uint16_t* a1 = c.active[static_cast<std::size_t>(x + 2)].data() + 1;
    const std::uint16_t* l0 = c.label[static_cast<std::size_t>(x + 1)].data() + 1;
    const std::uint16_t* l1 = c.label[static_cast<std::size_t>(x + 2)].data() + 1;
    const U16x8 a = load8(a0) & load8(a1) & load8(a0 + 1) & load8(a1 + 1);
    const U16x8 any = load8(l0) | load8(l1) | load8(l0 + 1) | load8(l1 + 1);
    const U16x8 all = load8(l0) & load8(l1) & load8(l0 + 1) & load8(l1 + 1);
    return (a & (a >> 1)) & (any | (any >> 1)) & ~(all & (all >> 1)) & 0x1FEu;
}

inline bool anyLane(U16x8 v) {
    std::uint64_t w[2];
    std::memcpy(w, &v, sizeof w);
    return (w[0] | w[1]) != 0;
}

// Leaf origin -> leaf number, an open-addressing hash table with linear probing, at most
// half full: a neighbour's lookup is about one probe, where a search of the sorted origins
// takes log2(leaves) dependent steps.
class LeafIndex {
public:
    void build(const std::vector<openvdb::Coord>& origins) {
        std::size_t size = 16;
        while (size < 2 * origins.size()) size *= 2;
        mMask = size - 1;
        mSlots.assign(size, Slot{openvdb::Coord(), -1});
        for (std::size_t i = 0; i < origins.size(); ++i) {
            const openvdb::Coord o = origins[i];
            std::size_t at = hash(o);
            while (mSlots[at].index >= 0) at = (at + 1) & mMask;
            mSlots[at] = {o, static_cast<std::int32_t>(i)};
        }
    }

    /// The number of the leaf at origin @p o, or -1.
    std::int32_t find(const openvdb::Coord& o) const {
        for (std::size_t at = hash(o);; at = (at + 1) & mMask) {
            const Slot& s = mSlots[at];
            if (s.index < 0 || s.origin == o) return s.index;
        }
    }

private:
    struct Slot {
        openvdb::Coord origin;
        std::int32_t index;
    };

    std::size_t hash(const openvdb::Coord& o) const {
        // Leaf coordinates (origin / 8) times large odd constants (any spread will do).
        const auto x = static_cast<std::uint64_t>(static_cast<std::uint32_t>(o.x() >> 3));
        const auto y = static_cast<std::uint64_t>(static_cast<std::uint32_t>(o.y() >> 3));
        const auto z = static_cast<std::uint64_t>(static_cast<std::uint32_t>(o.z() >> 3));
        const std::uint64_t h =
            x * 0x9E3779B97F4A7C15ull ^ y * 0xC2B2AE3D27D4EB4Full ^ z * 0x165667B19E3779F9ull;
        return static_cast<std::size_t>(h >> 32) & mMask;
    }

    std::vector<Slot> mSlots;
    std::size_t mMask = 0;
};

template <typename GridT>
class Extractor {
public:
    using TreeT = typename GridT::TreeType;
    using LeafT = typename TreeT::LeafNodeType;
    using ValueT = typename GridT::ValueType;
    static_assert(LeafT::DIM == kLeafDim, "vdbrecon expects 8^3 leaf nodes");

    /// @p box: the cubes to mesh (leaf aligned), or empty for all of them.
    Extractor(const GridT& grid, const MarchingCubesSettings& settings,
              std::optional<openvdb::CoordBBox> box = std::nullopt)
        : mGrid(grid),
          mIso(static_cast<ValueT>(settings.isovalue)),
          mThreaded(settings.threaded),
          mExact(settings.topology == MeshTopology::Exact),
          mOriginChoice(settings.origin),
          mBox(box) {
        // Fitted placement reads the values as distances in a lattice of cubes.
        mFitted = settings.vertices == VertexPlacement::Fitted &&
                  grid.getGridClass() == openvdb::GRID_LEVEL_SET && grid.transform().isLinear() &&
                  grid.transform().hasUniformScale();
        // Snapshot the work list in tree order; every pass indexes it.
        for (auto it = grid.tree().cbeginLeaf(); it; ++it) mLeaves.push_back(it.getLeaf());
        // The values' addresses, read once (LeafBuffer::data() checks for out-of-core data on
        // every call).
        mData.reserve(mLeaves.size());
        mOrigins.reserve(mLeaves.size());
        for (const LeafT* leaf : mLeaves) {
            mData.push_back(leaf->buffer().data());
            mOrigins.push_back(leaf->origin());
        }
        mBackgroundLeaf.fill(grid.background());
        mByOrigin.build(mOrigins);
        mBits.resize(mLeaves.size());
        mEdges.resize(mLeaves.size());
        setUpTransform();
        setUpCases();
    }

    /// The mesh; or, with @p sink, an empty one, the mesh having gone to the sink.
    TriangleMesh run(MeshSink* sink = nullptr) {
        TriangleMesh mesh;
        run(sink, mesh);
        return mesh;
    }

    /// run() into @p mesh, whose arrays keep their storage: an extraction into storage that
    /// an earlier one left large enough touches no fresh memory.
    void run(MeshSink* sink, TriangleMesh& mesh) {
        mesh.positions.clear();
        mesh.normals.clear();
        mesh.triangles.clear();
        mesh.segments.clear();
        mesh.origin = Vec3d{0.0, 0.0, 0.0};
        if (mLeaves.empty()) {
            if (sink) sink->begin(mOriginChoice.value_or(Vec3d{0.0, 0.0, 0.0}), 0, 0);
            return;
        }
        // Pass 0: bits and neighbours.
        detail::forRange(mThreaded, mLeaves.size(), 32,
                         [this](const tbb::blocked_range<std::size_t>& r) {
                             for (std::size_t i = r.begin(); i != r.end(); ++i)
                                 classify(i, i > r.begin());
                         });
        // Pass 1: which owned edges carry a vertex, how many triangles each leaf makes.
        forEachLeaf([this](std::size_t i, Scratch& s) { count(i, s); });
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
        const openvdb::Vec3d first = mGrid.transform().indexToWorld(mOrigins.front());
        mesh.origin =
            mOriginChoice ? *mOriginChoice : chooseOrigin({first.x(), first.y(), first.z()});
        mOrigin = openvdb::Vec3d(mesh.origin[0], mesh.origin[1], mesh.origin[2]);
        mShift = mW0 - mOrigin;
        if (sink) {
            sink->begin(mesh.origin, vertices, triangles);
            fillInto(*sink, vertices, triangles);
            mesh.origin = Vec3d{0.0, 0.0, 0.0};
            return;
        }
        // Room for a few more without a copy: closeGaps() appends its fills (GapClosing.h).
        mesh.positions.reserve(vertices + vertices / 512 + 64);
        mesh.normals.reserve(vertices + vertices / 512 + 64);
        mesh.triangles.reserve(triangles + triangles / 64 + 64);
        mesh.positions.resize(vertices);
        mesh.normals.resize(vertices);
        mesh.triangles.resize(triangles);
        // Pass 2: fill the ranges.
        const Target whole{mesh.positions.data(), mesh.normals.data(), mesh.triangles.data(), 0, 0};
        forEachLeaf([&](std::size_t i, Scratch& s) { fill(i, s, whole); });
    }

    /// The vertices on the box's boundary planes (after run(), with a box), in vertex order:
    /// those whose edge has its lower end on a boundary plane across another axis.
    std::vector<BorderVertex> borderVertices() const {
        std::vector<BorderVertex> border;
        if (!mBox) return border;
        const openvdb::Coord lo = mBox->min(), hi = mBox->max().offsetBy(1);
        for (std::size_t i = 0; i < mLeaves.size(); ++i) {
            const LeafEdges& e = mEdges[i];
            if (e.vertexCount == 0) continue;
            const openvdb::Coord o = mOrigins[i];
            bool touches = false;
            for (int a = 0; a < 3; ++a) {
                touches |= (lo[a] >= o[a] && lo[a] < o[a] + kLeafDim) ||
                           (hi[a] >= o[a] && hi[a] < o[a] + kLeafDim);
            }
            if (!touches) continue;
            for (int w = 0; w < kEdgeWords; ++w) {
                for (std::uint64_t m = e.used[w]; m; m &= m - 1) {
                    const int bit = (w << 6) | std::countr_zero(m);
                    const int axis = bit >> 9;
                    const std::array<std::int32_t, 3> g = {
                        o.x() + ((bit >> 6) & 7), o.y() + ((bit >> 3) & 7), o.z() + (bit & 7)};
                    bool onPlane = false;
                    for (int b = 0; b < 3; ++b)
                        onPlane |= b != axis && (g[b] == lo[b] || g[b] == hi[b]);
                    if (!onPlane) continue;
                    border.push_back({static_cast<std::uint32_t>(mVertexStart[i] + e.rank(bit)), g,
                                      static_cast<std::uint8_t>(axis)});
                }
            }
        }
        return border;
    }

private:
    // Whether the cubes of the leaf at @p o are to be meshed.
    bool meshesLeaf(const openvdb::Coord& o) const { return !mBox || mBox->isInside(o); }

    // A z-row of the neighbourhood's values takes 16 slots, z = 0 .. 7 at 4 .. 11 (16-byte
    // aligned for floats), so that a row is copied with aligned moves.
    static constexpr int kRow = 16;

    // Per-task scratch, never shared.
    struct Scratch {
        Columns columns;
        alignas(64) std::array<ValueT, kSpan * kSpan * kRow> value;  ///< at valueIndex()
        std::array<openvdb::Vec3d, 9 * 9 * 9> gradient;  ///< at the corners of used edges
        std::array<double, 9 * 9 * 9> laplacian;         ///< with the gradient, for fitted vertices
        /// The vertex of each used edge of the leaf's cubes, at latticeEdge().
        std::array<std::uint32_t, 3 * kLattice * kLattice * kLattice> edgeVertex;
    };

    // Corner (x, y, z) in 0 .. 8 of the gradient and Laplacian caches.
    static int cornerIndex(int x, int y, int z) { return (x * 9 + y) * 9 + z; }

    static int valueIndex(int x, int y, int z) {
        return ((x + 1) * kSpan + (y + 1)) * kRow + (z + 4);
    }

    // Where fill() puts vertices and triangles: mesh vertex v at positions[v - firstVertex]
    // (normals alike), triangle t at triangles[t - firstTriangle].
    struct Target {
        Vec3f* positions;
        Vec3f* normals;
        std::array<std::uint32_t, 3>* triangles;
        std::uint64_t firstVertex, firstTriangle;
    };

    // Pass 2 into a sink: each run of kSinkLeaves leaves fills a part of its own, which then
    // goes to the sink whole. The part stays small enough for the cache (a run's leaves make a
    // few thousand vertices), and the mesh is never held.
    void fillInto(MeshSink& sink, std::uint64_t vertices, std::uint64_t triangles) {
        constexpr std::size_t kSinkLeaves = 64;
        const std::size_t leaves = mLeaves.size();
        auto vertexStart = [&](std::size_t i) { return i < leaves ? mVertexStart[i] : vertices; };
        auto triangleStart = [&](std::size_t i) {
            return i < leaves ? mTriangleStart[i] : triangles;
        };
        auto runs = [&](const tbb::blocked_range<std::size_t>& r) {
            auto scratch = std::make_unique<Scratch>();
            Buffer<Vec3f> positions, normals;
            Buffer<std::array<std::uint32_t, 3>> tris;
            for (std::size_t b = r.begin(); b < r.end(); b += kSinkLeaves) {
                const std::size_t e = std::min(r.end(), b + kSinkLeaves);
                const std::uint64_t v0 = vertexStart(b), t0 = triangleStart(b);
                positions.resize(vertexStart(e) - v0);
                normals.resize(positions.size());
                tris.resize(triangleStart(e) - t0);
                const Target into{positions.data(), normals.data(), tris.data(), v0, t0};
                for (std::size_t i = b; i != e; ++i) fill(i, *scratch, into);
                sink.write(v0, positions, normals, t0, tris);
            }
        };
        detail::forRange(mThreaded, leaves, kSinkLeaves, runs);
    }

    template <typename Body>
    void forEachLeaf(const Body& body) {
        auto range = [&](const tbb::blocked_range<std::size_t>& r) {
            auto scratch = std::make_unique<Scratch>();
            for (std::size_t i = r.begin(); i != r.end(); ++i) body(i, *scratch);
        };
        detail::forRange(mThreaded, mLeaves.size(), 32, range);
    }

    void setUpCases() {
        const auto& table = mc::cubeCases();
        for (int c = 0; c < 256; ++c) {
            CaseEntry& entry = mCases[static_cast<std::size_t>(c)];
            entry.triangleCount = table[c].triangleCount;
            entry.decides = mExact && mExactCases[c].decides;
            for (int k = 0; k < 3 * table[c].triangleCount; ++k) {
                // A mirroring transform swaps each triangle's last two corners.
                const int from = !mFlip || k % 3 == 0 ? k : k - k % 3 + 3 - k % 3;
                entry.corner[static_cast<std::size_t>(k)] = static_cast<std::uint16_t>(
                    kEdgeLatticeOffset[table[c].triangles[static_cast<std::size_t>(from)]]);
            }
        }
    }

    void setUpTransform() {
        const openvdb::math::Transform& xform = mGrid.transform();
        mLinear = xform.isLinear();
        // A mirroring transform turns index-space counter-clockwise into world clockwise.
        mFlip = xform.baseMap()->determinant() < 0.0;
        if (!mLinear) return;
        // Linear maps: world = w0 + J p and world gradient = J^-T g, both constant.
        mW0 = xform.indexToWorld(openvdb::Vec3d(0.0));
        for (int a = 0; a < 3; ++a) {
            openvdb::Vec3d e(0.0);
            e[a] = 1.0;
            mJ[a] = xform.indexToWorld(e) - mW0;
            mIJT[a] = xform.baseMap()->applyIJT(e);
        }
        // Axis-aligned maps (scale and translation, the usual case): the other terms of the
        // products are exact zeros, so skipping them gives the same values.
        mDiagonal = true;
        for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) {
                if (a != b) mDiagonal = mDiagonal && mJ[a][b] == 0.0 && mIJT[a][b] == 0.0;
            }
        }
    }

    // Leaves' values are read in tree order, each from its own allocation: a leaf a little
    // ahead is asked for while this one is worked on, as the hardware does not run ahead
    // across allocations.
    static void prefetchValues(const ValueT* v) {
        const auto* bytes = reinterpret_cast<const char*>(v);
        for (std::size_t at = 0; at < 512 * sizeof(ValueT); at += 64)
            __builtin_prefetch(bytes + at);
    }

    // Pass 0 for leaf i; @p afterPrevious: leaf i - 1's pass 0 is done (by this task).
    void classify(std::size_t i, bool afterPrevious) {
        const LeafT& leaf = *mLeaves[i];
        LeafBits& b = mBits[i];
        const ValueT* v = mData[i];
        if (i + 2 < mData.size()) prefetchValues(mData[i + 2]);
        // Compare into bytes (vectorizes), then pack eight 0/1 bytes into eight bits with one
        // multiply: byte j of x lands in bit 56 + j of x * 0x0102040810204080.
        alignas(8) std::uint8_t flags[64];
        for (int w = 0; w < 8; ++w) {
            for (int k = 0; k < 64; ++k) flags[k] = v[w * 64 + k] >= mIso;
            std::uint64_t word = 0;
            for (int j = 0; j < 8; ++j) {
                std::uint64_t x;
                std::memcpy(&x, flags + 8 * j, 8);
                if constexpr (std::endian::native == std::endian::big) x = __builtin_bswap64(x);
                word |= ((x * 0x0102040810204080ull) >> 56) << (8 * j);
            }
            b.label[w] = word;
            b.active[w] = leaf.getValueMask().template getWord<std::uint64_t>(w);
        }
        const openvdb::Coord o = mOrigins[i];
        // Leaves come in tree order, so the one before is often the -z neighbour, whose
        // neighbours at dz = 0, +1 are this leaf's at dz = -1, 0: only the nine at dz = +1 are
        // then looked up.
        const bool below = afterPrevious && mOrigins[i - 1] == o.offsetBy(0, 0, -kLeafDim);
        for (int k = 0; k < 27; ++k) {
            if (k == 13) {
                b.neighbour[k] = static_cast<std::int32_t>(i);
            } else if (below && k % 3 != 2) {
                b.neighbour[k] = mBits[i - 1].neighbour[k + 1];
            } else {
                b.neighbour[k] = mByOrigin.find(o.offsetBy(
                    (k / 9 - 1) * kLeafDim, (k / 3 % 3 - 1) * kLeafDim, (k % 3 - 1) * kLeafDim));
            }
        }
    }

    // The label and active columns of leaf i's neighbourhood. Column (x, y) takes bit z + 1
    // from byte y of word x of the leaf holding it: z = -1 from the -z leaf's bit 7, z = 0 .. 7
    // from the middle leaf's byte, z = 8, 9 from the +z leaf's bits 0 and 1. A missing leaf
    // reads as zeros. The eight columns y = 0 .. 7 of an x come from one word of each of three
    // leaves, so they are made four at a time, 16-bit lanes in a 64-bit word.
    void buildColumns(std::size_t i, Columns& c) const {
        static constexpr LeafBits kNone{};
        const LeafBits& b = mBits[i];
        std::array<const LeafBits*, 27> nb;
        for (int k = 0; k < 27; ++k) nb[k] = b.neighbour[k] >= 0 ? &mBits[b.neighbour[k]] : &kNone;
        auto column = [](unsigned below, unsigned middle, unsigned above) {
            return static_cast<std::uint16_t>(((below >> 7) & 1u) | (middle << 1) |
                                              ((above & 3u) << 9));
        };
        for (int x = -1; x < kSpan - 1; ++x) {
            const int lx = localIn(x);
            const LeafBits* const* n = &nb[static_cast<std::size_t>(neighbourOf(x) * 9)];
            auto build = [&](const std::array<std::uint64_t, 8> LeafBits::*bits,
                             std::array<std::uint16_t, kSpan>& out) {
                auto byteOf = [&](int k, int y) {
                    return static_cast<unsigned>((n[k]->*bits)[lx] >> (8 * y)) & 0xFFu;
                };
                // y = -1 (the -y leaves' row 7) and y = 8, 9 (the +y leaves' rows 0, 1).
                out[0] = column(byteOf(0, 7), byteOf(1, 7), byteOf(2, 7));
                out[9] = column(byteOf(6, 0), byteOf(7, 0), byteOf(8, 0));
                out[10] = column(byteOf(6, 1), byteOf(7, 1), byteOf(8, 1));
                const std::uint64_t below = (n[3]->*bits)[lx], middle = (n[4]->*bits)[lx],
                                    above = (n[5]->*bits)[lx];
                if constexpr (std::endian::native == std::endian::little) {
                    constexpr std::uint64_t kLow = 0x0001000100010001ull;
                    // Bytes 4h .. 4h + 3 of w into four 16-bit lanes.
                    auto lanes = [](std::uint64_t w, int h) {
                        std::uint64_t v = (w >> (32 * h)) & 0xFFFFFFFFull;
                        v = (v | (v << 16)) & 0x0000FFFF0000FFFFull;
                        return (v | (v << 8)) & 0x00FF00FF00FF00FFull;
                    };
                    for (int h = 0; h < 2; ++h) {
                        const std::uint64_t four = ((lanes(below, h) >> 7) & kLow) |
                                                   (lanes(middle, h) << 1) |
                                                   ((lanes(above, h) & (3 * kLow)) << 9);
                        std::memcpy(&out[static_cast<std::size_t>(1 + 4 * h)], &four, 8);
                    }
                } else {
                    for (int y = 0; y < kLeafDim; ++y) {
                        out[static_cast<std::size_t>(y + 1)] =
                            column(static_cast<unsigned>(below >> (8 * y)) & 0xFFu,
                                   static_cast<unsigned>(middle >> (8 * y)) & 0xFFu,
                                   static_cast<unsigned>(above >> (8 * y)) & 0xFFu);
                    }
                }
            };
            build(&LeafBits::label, c.label[static_cast<std::size_t>(x + 1)]);
            build(&LeafBits::active, c.active[static_cast<std::size_t>(x + 1)]);
        }
    }

    // Pass 1. An edge carries a vertex when its two ends differ in label and one of the (up
    // to four) cubes around it is complete and meshed: such a cube is cut, and its case
    // lists every edge whose label changes. So the owned edges are found a z-column of
    // bits at a time, without visiting cubes; only the triangle count visits the cut cubes.
    void count(std::size_t i, Scratch& s) {
        LeafEdges& out = mEdges[i];
        out.used.fill(0);
        out.vertexCount = out.triangleCount = out.centreCount = 0;
        out.before.fill(0);
        const openvdb::Coord o = mOrigins[i];
        // With a box, the cubes here (local -1 .. 7) belong to this leaf or to its -x, -y, -z
        // neighbours; a leaf none of whose cube leaves is in the box has nothing to do.
        if (mBox) {
            for (int a = 0; a < 3; ++a) {
                if (o[a] < mBox->min()[a] || o[a] - kLeafDim > mBox->max()[a]) return;
            }
        }
        Columns& c = s.columns;
        buildColumns(i, c);
        // Which of the cube leaves (this one and its -x, -y, -z neighbours) are meshed, as
        // masks over a cube column's bits: bit 0 is the cube at z = -1 (the -z leaf's).
        std::uint16_t meshed[2][2];
        for (int nx = 0; nx < 2; ++nx) {
            for (int ny = 0; ny < 2; ++ny) {
                auto in = [&](int nz) {
                    return meshesLeaf(
                        o.offsetBy(nx ? 0 : -kLeafDim, ny ? 0 : -kLeafDim, nz ? 0 : -kLeafDim));
                };
                meshed[nx][ny] =
                    static_cast<std::uint16_t>((in(0) ? 0x001u : 0u) | (in(1) ? 0x1FEu : 0u));
            }
        }
        // Complete, meshed cubes with minimum corner (x, y, z), x, y, z in -1 .. 7: bit z + 1
        // of cube[x + 1][y + 1]. The columns of eight consecutive y are one vector: y = -1 .. 6
        // and y = 0 .. 7 (the overlap is written twice, alike).
        alignas(16) std::uint16_t cube[kLeafDim + 1][kLeafDim + 2];
        U16x8 meshedLow[2], meshedHigh[2];
        for (int nx = 0; nx < 2; ++nx) {
            for (int lane = 0; lane < 8; ++lane) {
                meshedLow[nx][lane] = meshed[nx][lane > 0];
                meshedHigh[nx][lane] = meshed[nx][1];
            }
        }
        for (int x = -1; x < kLeafDim; ++x) {
            const std::uint16_t* a0 = c.active[static_cast<std::size_t>(x + 1)].data();
            const std::uint16_t* a1 = c.active[static_cast<std::size_t>(x + 2)].data();
            const U16x8 low = load8(a0) & load8(a0 + 1) & load8(a1) & load8(a1 + 1);
            const U16x8 high = load8(a0 + 1) & load8(a0 + 2) & load8(a1 + 1) & load8(a1 + 2);
            store8(&cube[x + 1][0], low & (low >> 1) & meshedLow[x >= 0]);
            store8(&cube[x + 1][1], high & (high >> 1) & meshedHigh[x >= 0]);
        }
        // Bit z + 1 of each lane y: the edge from (x, y, z) along the axis; z in 0 .. 7.
        for (int x = 0; x < kLeafDim; ++x) {
            const std::uint16_t* l0 = c.label[static_cast<std::size_t>(x + 1)].data();
            const U16x8 lab = load8(l0 + 1);
            const U16x8 here = load8(&cube[x + 1][1]), belowY = load8(&cube[x + 1][0]);
            const U16x8 belowX = load8(&cube[x][1]), belowXY = load8(&cube[x][0]);
            const U16x8 zCubes = belowXY | belowY | belowX | here;
            const U16x8 zUsed = (lab ^ (lab >> 1)) & zCubes;
            const U16x8 xCubes = belowY | here;
            const U16x8 xUsed = (lab ^ load8(c.label[static_cast<std::size_t>(x + 2)].data() + 1)) &
                                (xCubes | (xCubes << 1));
            const U16x8 yCubes = belowX | here;
            const U16x8 yUsed = (lab ^ load8(l0 + 2)) & (yCubes | (yCubes << 1));
            out.used[0 * kLeafDim + x] = lowBytes(xUsed >> 1);
            out.used[1 * kLeafDim + x] = lowBytes(yUsed >> 1);
            out.used[2 * kLeafDim + x] = lowBytes(zUsed >> 1);
        }
        std::uint32_t triangles = 0, centres = 0;
        if (meshesLeaf(o)) {
            const LeafBits& b = mBits[i];
            auto value = [&](int vx, int vy, int vz) { return leafValue(b, vx, vy, vz); };
            for (int x = 0; x < kLeafDim; ++x) {
                const U16x8 cuts = ownedCuts(c, x);
                if (!anyLane(cuts)) continue;
                for (int y = 0; y < kLeafDim; ++y) {
                    for (unsigned cut = cuts[y]; cut; cut &= cut - 1) {
                        const int z = std::countr_zero(cut) - 1;
                        const int cubeCase = c.cubeCase(x, y, z);
                        const CaseEntry& entry = mCases[static_cast<std::size_t>(cubeCase)];
                        if (entry.decides) {
                            const mc::ExactVariant& ev = exactVariant(cubeCase, x, y, z, value);
                            triangles += ev.triangleCount;
                            centres += ev.centreCount;
                        } else {
                            triangles += entry.triangleCount;
                        }
                    }
                }
            }
        }
        std::uint32_t running = 0;
        for (int w = 0; w < kEdgeWords; ++w) {
            out.before[w] = running;
            running += static_cast<std::uint32_t>(std::popcount(out.used[w]));
        }
        out.vertexCount = running + centres;
        out.centreCount = centres;
        out.triangleCount = triangles;
    }

    // Copies the values of the neighbourhood, one z-run per neighbour leaf; a missing leaf
    // reads as the background. The 3 x 3 blocks of rows that come from one column of
    // neighbours (x and y each -1, 0 .. 7 or 8 .. 9) are copied in turn, so that the sources
    // are fixed within a block.
    void loadValues(std::size_t i, Scratch& s) const {
        const LeafBits& b = mBits[i];
        std::array<const ValueT*, 27> data;
        for (int k = 0; k < 27; ++k)
            data[k] = b.neighbour[k] >= 0 ? mData[b.neighbour[k]] : mBackgroundLeaf.data();
        static constexpr int kFirst[3] = {-1, 0, kLeafDim}, kEnd[3] = {0, kLeafDim, kSpan - 1};
        for (int bx = 0; bx < 3; ++bx) {
            for (int by = 0; by < 3; ++by) {
                const ValueT* const* n = &data[bx * 9 + by * 3];
                const ValueT *below = n[0], *middle = n[1], *above = n[2];
                for (int x = kFirst[bx]; x < kEnd[bx]; ++x) {
                    for (int y = kFirst[by]; y < kEnd[by]; ++y) {
                        ValueT* dst = &s.value[valueIndex(x, y, 0)];
                        const int row = localIn(x) * 64 + localIn(y) * 8;
                        // z = -1 from the -z neighbour's last voxel, 0 .. 7 from the middle
                        // one, 8 and 9 from the +z one's first two. Fixed counts compile to
                        // moves, not calls.
                        dst[-1] = below[row + 7];
                        std::memcpy(dst, middle + row, 8 * sizeof(ValueT));
                        std::memcpy(dst + 8, above + row, 2 * sizeof(ValueT));
                    }
                }
            }
        }
    }

    // Index-space gradient at corner (x, y, z) in 0 .. 8 into the scratch's cache, with the
    // Laplacian for fitted vertices: central differences, one-sided where a neighbour lies
    // outside the band.
    void computeGradient(Scratch& s, int x, int y, int z) const {
        const int gi = cornerIndex(x, y, z);
        const Columns& c = s.columns;
        const int at = valueIndex(x, y, z);
        const int step[3] = {kSpan * kRow, kRow, 1};
        const bool lo[3] = {c.on(x - 1, y, z), c.on(x, y - 1, z), c.on(x, y, z - 1)};
        const bool hi[3] = {c.on(x + 1, y, z), c.on(x, y + 1, z), c.on(x, y, z + 1)};
        openvdb::Vec3d g;
        const double v = s.value[at];
        double laplacian = 0.0;  // fitted vertices: second differences on the axes with both
        if (lo[0] && lo[1] && lo[2] && hi[0] && hi[1] && hi[2]) {
            // Inside the band, as nearly every corner of a cut edge is.
            for (int a = 0; a < 3; ++a) {
                const double vl = s.value[at - step[a]], vh = s.value[at + step[a]];
                g[a] = 0.5 * (vh - vl);
            }
            if (mFitted) {
                for (int a = 0; a < 3; ++a) {
                    const double vl = s.value[at - step[a]], vh = s.value[at + step[a]];
                    laplacian += vl + vh - 2.0 * v;
                }
            }
        } else {
            for (int a = 0; a < 3; ++a) {
                const double vl = s.value[at - step[a]], vh = s.value[at + step[a]];
                g[a] = lo[a] && hi[a] ? 0.5 * (vh - vl) : hi[a] ? vh - v : lo[a] ? v - vl : 0.0;
                if (mFitted && lo[a] && hi[a]) laplacian += vl + vh - 2.0 * v;
            }
        }
        s.laplacian[gi] = laplacian;
        s.gradient[gi] = g;
    }

    // The gradients at both ends of every edge in @p own.used, each computed once. Corners
    // (x, y, z) with x, y, z in 0 .. 7 are bit y * 8 + z of inner[x], as in the edge words; an
    // edge's upper end may have one coordinate 8 (never two): (x, 8, z) is bit z of
    // rowY8[x], (x, y, 8) bit y of rowZ8[x].
    void cornerGradients(const LeafEdges& own, Scratch& s) const {
        constexpr std::uint64_t kByteLow = 0x0101010101010101ull;
        std::array<std::uint64_t, kLeafDim + 1> inner{};
        std::array<unsigned, kLeafDim + 1> rowY8{}, rowZ8{};
        for (int x = 0; x < kLeafDim; ++x) {
            const std::uint64_t ex = own.used[x], ey = own.used[kLeafDim + x],
                                ez = own.used[2 * kLeafDim + x];
            inner[x] |= ex | ey | (ey << 8) | ez | ((ez << 1) & ~kByteLow);
            inner[x + 1] |= ex;
            rowY8[x] = static_cast<unsigned>(ey >> 56);
            // Bit 7 of each byte y to bit y.
            rowZ8[x] =
                static_cast<unsigned>((((ez >> 7) & kByteLow) * 0x0102040810204080ull) >> 56);
        }
        for (int x = 0; x <= kLeafDim; ++x) {
            for (std::uint64_t m = inner[x]; m; m &= m - 1) {
                const int b = std::countr_zero(m);
                computeGradient(s, x, b >> 3, b & 7);
            }
            for (unsigned m = rowY8[x]; m; m &= m - 1)
                computeGradient(s, x, kLeafDim, std::countr_zero(m));
            for (unsigned m = rowZ8[x]; m; m &= m - 1)
                computeGradient(s, x, std::countr_zero(m), kLeafDim);
        }
    }

    // The crossing of the edge from (x, y, z) along @p axis as the cubic through the four
    // values from one before the edge to one after it puts it (VertexPlacement::Fitted), or
    // @p linear, the linear crossing, where either outer value is outside the band. The cubic
    // follows the distance's curvature along the edge, which the linear crossing does not: on
    // a convex surface the linear one lies inside by a fraction of a voxel's curvature.
    double fittedCrossing(const Scratch& s, int axis, int x, int y, int z, double linear) const {
        const int d[3] = {axis == 0, axis == 1, axis == 2};
        if (!s.columns.on(x - d[0], y - d[1], z - d[2]) ||
            !s.columns.on(x + 2 * d[0], y + 2 * d[1], z + 2 * d[2])) {
            return linear;
        }
        const double iso = mIso;
        const double a = s.value[valueIndex(x - d[0], y - d[1], z - d[2])] - iso;
        const double b = s.value[valueIndex(x, y, z)] - iso;
        const double c = s.value[valueIndex(x + d[0], y + d[1], z + d[2])] - iso;
        const double e = s.value[valueIndex(x + 2 * d[0], y + 2 * d[1], z + 2 * d[2])] - iso;
        return cubicCrossing(a, b, c, e, linear);
    }

    // How far along the unit gradient @p g a vertex moves off the level set so that its
    // triangles straddle a curved surface instead of lying inside it (VertexPlacement::Fitted,
    // facetShift()), in index units. The Laplacian of a distance is its mean curvature, twice;
    // it comes with the corners' gradients (the same neighbours), interpolated to the crossing.
    openvdb::Vec3d facetOffset(const Scratch& s, int x, int y, int z, int x1, int y1, int z1,
                               double t, const openvdb::Vec3d& g) const {
        const double len = g.length();
        if (!(len > 0.0)) return openvdb::Vec3d(0.0);
        const double laplacian = s.laplacian[cornerIndex(x, y, z)] * (1.0 - t) +
                                 s.laplacian[cornerIndex(x1, y1, z1)] * t;
        return facetShift(laplacian / len) * (g / len);
    }

    // The vertices of the used edges on the leaf's +x, +y, +z faces, which the neighbours
    // there own (owner: the 2 x 2 x 2 block of leaves starting here), into s.edgeVertex: an
    // edge of the neighbour at offset (dx, dy, dz) whose lower end lies at local 0 on each axis
    // with an offset of 1, and whose own axis has none.
    void neighbourVertices(const std::array<std::int32_t, 8>& owner, Scratch& s) const {
        for (int k = 1; k < 8; ++k) {
            const std::int32_t n = owner[static_cast<std::size_t>(k)];
            if (n < 0) continue;
            const int d[3] = {cornerOffset(k, 0), cornerOffset(k, 1), cornerOffset(k, 2)};
            const LeafEdges& edges = mEdges[n];
            const std::uint64_t first = mVertexStart[n];
            // Bits y * 8 + z of an x word with y = 0 when dy, z = 0 when dz.
            const std::uint64_t mask =
                (d[1] ? 0xFFull : ~0ull) & (d[2] ? 0x0101010101010101ull : ~0ull);
            for (int axis = 0; axis < 3; ++axis) {
                if (d[axis]) continue;
                for (int x = 0; x < (d[0] ? 1 : kLeafDim); ++x) {
                    for (std::uint64_t m = edges.used[axis * kLeafDim + x] & mask; m; m &= m - 1) {
                        const int yz = std::countr_zero(m);
                        const int at =
                            latticeEdge(axis, x + kLeafDim * d[0], (yz >> 3) + kLeafDim * d[1],
                                        (yz & 7) + kLeafDim * d[2]);
                        s.edgeVertex[static_cast<std::size_t>(at)] = static_cast<std::uint32_t>(
                            first + edges.rank(edgeBit(axis, x, yz >> 3, yz & 7)));
                    }
                }
            }
        }
    }

    // Vertex v at index-space point p with index-space gradient g, in world space.
    void writeVertex(const Target& out, std::uint64_t v, const openvdb::Vec3d& p,
                     const openvdb::Vec3d& g) const {
        openvdb::Vec3d world, n;
        if (mDiagonal) {
            world = mShift + openvdb::Vec3d(mJ[0][0] * p.x(), mJ[1][1] * p.y(), mJ[2][2] * p.z());
            n = openvdb::Vec3d(mIJT[0][0] * g.x(), mIJT[1][1] * g.y(), mIJT[2][2] * g.z());
        } else if (mLinear) {
            world = mShift + mJ[0] * p.x() + mJ[1] * p.y() + mJ[2] * p.z();
            n = mIJT[0] * g.x() + mIJT[1] * g.y() + mIJT[2] * g.z();
        } else {
            world = mGrid.transform().indexToWorld(p) - mOrigin;
            n = mGrid.transform().baseMap()->applyIJT(g, p);
        }
        const double len = n.length();
        if (len > 0.0) n /= len;
        out.positions[v - out.firstVertex] = {static_cast<float>(world.x()),
                                              static_cast<float>(world.y()),
                                              static_cast<float>(world.z())};
        out.normals[v - out.firstVertex] = {static_cast<float>(n.x()), static_cast<float>(n.y()),
                                            static_cast<float>(n.z())};
    }

    // The variant of the exact table for the cube with minimum corner (x, y, z) of case
    // @p caseIndex, from its values relative to the isovalue (both passes read the same floats,
    // so they choose alike).
    template <typename ValueAt>
    const mc::ExactVariant& exactVariant(int caseIndex, int x, int y, int z,
                                         const ValueAt& valueAt) const {
        std::array<double, mc::kCorners> d;
        for (int k = 0; k < mc::kCorners; ++k) {
            d[k] = double(valueAt(x + cornerOffset(k, 0), y + cornerOffset(k, 1),
                                  z + cornerOffset(k, 2))) -
                   double(mIso);
        }
        return mc::exactVariant(caseIndex, d);
    }

    // Value at local (x, y, z), each in 0 .. 8, read from the leaf or its +x, +y, +z
    // neighbours (which exist where a complete cube needs them).
    ValueT leafValue(const LeafBits& b, int x, int y, int z) const {
        const std::int32_t n =
            b.neighbour[(1 + (x >> 3)) * 9 + (1 + (y >> 3)) * 3 + (1 + (z >> 3))];
        return mData[n][((x & 7) << 6) | ((y & 7) << 3) | (z & 7)];
    }

    // Vertex kCentreVertex + k of exact variant @p ev in the cube with minimum corner (x, y, z):
    // the mean of the linear crossings of its edges, moved onto the cube's trilinear
    // interpolant's isosurface by Newton steps along its gradient, which is its normal. On
    // symmetric values (ties) that point can lie on the segment between two neighbours of the
    // vertex in its fan, a zero-area triangle. The neighbours lie on the cube's faces, so a
    // point inside is collinear with two of them only on the segment between them: the vertex
    // keeps at least kClearance from every such segment between the neighbours' linear
    // crossings, which are within 0.03 voxel of the vertices (kCornerGap, fitted placement),
    // trying a fixed list of nearby points in turn.
    void writeCentre(const Scratch& s, const Target& out, std::uint64_t v, const openvdb::Coord& o,
                     int x, int y, int z, const mc::ExactVariant& ev, int k) const {
        std::array<double, mc::kCorners> d;
        for (int c = 0; c < mc::kCorners; ++c) {
            d[c] = double(s.value[valueIndex(x + cornerOffset(c, 0), y + cornerOffset(c, 1),
                                             z + cornerOffset(c, 2))]) -
                   double(mIso);
        }
        auto crossing = [&](int e) {
            const int c0 = mc::kEdgeCorners[e][0], c1 = mc::kEdgeCorners[e][1];
            const double t = d[c0] / (d[c0] - d[c1]);
            openvdb::Vec3d q(cornerOffset(c0, 0), cornerOffset(c0, 1), cornerOffset(c0, 2));
            q[e / 4] += t;
            return q;
        };
        openvdb::Vec3d p(0.0);
        int n = 0;
        for (unsigned m = ev.centreEdges[k]; m; m &= m - 1) {
            p += crossing(std::countr_zero(m));
            ++n;
        }
        p /= double(n);
        auto evaluate = [&](const openvdb::Vec3d& q, openvdb::Vec3d& g) {
            double f = 0.0;
            g = openvdb::Vec3d(0.0);
            for (int c = 0; c < mc::kCorners; ++c) {
                double w = 1.0;
                for (int a = 0; a < 3; ++a) w *= cornerOffset(c, a) ? q[a] : 1.0 - q[a];
                f += d[c] * w;
                for (int a = 0; a < 3; ++a) {
                    double wa = cornerOffset(c, a) ? 1.0 : -1.0;
                    for (int b = 0; b < 3; ++b) {
                        if (b != a) wa *= cornerOffset(c, b) ? q[b] : 1.0 - q[b];
                    }
                    g[a] += d[c] * wa;
                }
            }
            return f;
        };
        openvdb::Vec3d g;
        for (int step = 0; step < 4; ++step) {
            const double f = evaluate(p, g);
            const double gg = g.lengthSqr();
            if (!(gg > 0.0)) break;
            for (int a = 0; a < 3; ++a) p[a] = std::clamp(p[a] - f * g[a] / gg, 0.05, 0.95);
        }
        // The segments between the vertex's fan neighbours.
        const int self = mc::kCentreVertex + k;
        auto clearance = [&](const openvdb::Vec3d& q) {
            double least = std::numeric_limits<double>::infinity();
            for (int t = 0; t < ev.triangleCount; ++t) {
                const std::uint8_t* tri = &ev.triangles[3 * t];
                const int at = tri[0] == self ? 0 : tri[1] == self ? 1 : tri[2] == self ? 2 : -1;
                if (at < 0) continue;
                const int ea = tri[(at + 1) % 3], eb = tri[(at + 2) % 3];
                if (ea >= mc::kEdges || eb >= mc::kEdges) continue;
                const openvdb::Vec3d a = crossing(ea), ab = crossing(eb) - a;
                const double u = std::clamp((q - a).dot(ab) / ab.lengthSqr(), 0.0, 1.0);
                least = std::min(least, (q - (a + ab * u)).length());
            }
            return least;
        };
        constexpr double kClearance = 0.05, kStep = 0.15;
        if (clearance(p) < kClearance) {
            const openvdb::Vec3d start = p;
            double best = clearance(p);
            for (int dir = 0; dir < 27 && best < kClearance; ++dir) {
                if (dir == 13) continue;  // (0, 0, 0)
                const openvdb::Vec3d step(dir % 3 - 1, dir / 3 % 3 - 1, dir / 9 - 1);
                openvdb::Vec3d q = start + step * (kStep / step.length());
                for (int a = 0; a < 3; ++a) q[a] = std::clamp(q[a], 0.05, 0.95);
                const double c = clearance(q);
                if (c > best) {
                    best = c;
                    p = q;
                }
            }
        }
        evaluate(p, g);
        writeVertex(out, v, openvdb::Vec3d(o.x() + x, o.y() + y, o.z() + z) + p, g);
    }

    void fill(std::size_t i, Scratch& s, const Target& out) const {
        const LeafEdges& own = mEdges[i];
        const LeafBits& bits = mBits[i];
        const openvdb::Coord o = mOrigins[i];
        if (own.vertexCount == 0 && own.triangleCount == 0) return;
        const auto& table = mc::cubeCases();
        // The edges of this leaf's cubes belong to it or to its +x, +y, +z neighbours (corner k
        // of the 2 x 2 x 2 block of leaves starting here). Those neighbours' ranks of the
        // border cubes' edges are fetched while the vertices are made, instead of waited for.
        std::array<std::int32_t, 8> owner;
        for (int k = 0; k < 8; ++k) {
            owner[k] = bits.neighbour[(1 + cornerOffset(k, 0)) * 9 + (1 + cornerOffset(k, 1)) * 3 +
                                      (1 + cornerOffset(k, 2))];
        }
        for (int k = 1; k < 8; ++k) {
            const std::int32_t n = owner[k];
            if (n < 0) continue;
            const auto* edges = reinterpret_cast<const char*>(&mEdges[n]);
            for (std::size_t at = 0; at < sizeof(LeafEdges); at += 64)
                __builtin_prefetch(edges + at);
            __builtin_prefetch(&mVertexStart[n]);
        }
        // And the values of a leaf a little ahead, with the slabs of its +x neighbours that it
        // reads (their x = 0, 1), which no leaf has read since pass 0.
        if (i + 2 < mData.size()) {
            prefetchValues(mData[i + 2]);
            const LeafBits& next = mBits[i + 2];
            for (int k = 18; k < 27; ++k) {
                if (next.neighbour[k] < 0) continue;
                const auto* bytes = reinterpret_cast<const char*>(mData[next.neighbour[k]]);
                for (std::size_t at = 0; at < 128 * sizeof(ValueT); at += 64)
                    __builtin_prefetch(bytes + at);
            }
        }
        buildColumns(i, s.columns);
        // Values for the vertices and, with exact topology, for the cubes that decide, which a
        // leaf can have without owning a vertex (their crossing edges all start next door).
        loadValues(i, s);
        if (own.vertexCount > 0) cornerGradients(own, s);

        // Vertices, in the order of the owned-edge bits.
        std::uint64_t v = mVertexStart[i];
        for (int w = 0; w < kEdgeWords; ++w) {
            for (std::uint64_t m = own.used[w]; m; m &= m - 1) {
                const int bit = (w << 6) | std::countr_zero(m);
                const int axis = bit >> 9, x = (bit >> 6) & 7, y = (bit >> 3) & 7, z = bit & 7;
                const int x1 = x + (axis == 0), y1 = y + (axis == 1), z1 = z + (axis == 2);
                const double v0 = s.value[valueIndex(x, y, z)];
                const double v1 = s.value[valueIndex(x1, y1, z1)];
                double t = (double(mIso) - v0) / (v1 - v0);
                if (mFitted) t = fittedCrossing(s, axis, x, y, z, t);
                // Off a corner that another crossing shares (MarchingCubes.h).
                if (t < kCornerGap && s.columns.crossingsAt(x, y, z) > 1) t = kCornerGap;
                if (t > 1.0 - kCornerGap && s.columns.crossingsAt(x1, y1, z1) > 1)
                    t = 1.0 - kCornerGap;
                openvdb::Vec3d p(o.x() + x, o.y() + y, o.z() + z);
                p[axis] += t;
                const openvdb::Vec3d g = s.gradient[cornerIndex(x, y, z)] * (1.0 - t) +
                                         s.gradient[cornerIndex(x1, y1, z1)] * t;
                if (mFitted) p += facetOffset(s, x, y, z, x1, y1, z1, t, g);
                s.edgeVertex[static_cast<std::size_t>(latticeEdge(axis, x, y, z))] =
                    static_cast<std::uint32_t>(v);
                writeVertex(out, v++, p, g);
            }
        }

        // Triangles.
        const Columns& c = s.columns;
        std::uint64_t t = mTriangleStart[i];
        // Vertices inside cubes (exact topology) follow the leaf's edge vertices, in cube order.
        std::uint64_t centre = mVertexStart[i] + own.vertexCount - own.centreCount;
        if (own.triangleCount == 0) return;
        neighbourVertices(owner, s);
        for (int x = 0; x < kLeafDim; ++x) {
            // Owned cubes only: z >= 0, i.e. bits 1 .. 8.
            const U16x8 cuts = ownedCuts(c, x);
            if (!anyLane(cuts)) continue;
            for (int y = 0; y < kLeafDim; ++y) {
                for (unsigned cut = cuts[y]; cut; cut &= cut - 1) {
                    const int z = std::countr_zero(cut) - 1;
                    const int cubeCase = c.cubeCase(x, y, z);
                    const CaseEntry& entry = mCases[static_cast<std::size_t>(cubeCase)];
                    const std::uint32_t* vertexAt =
                        &s.edgeVertex[static_cast<std::size_t>(latticeEdge(0, x, y, z))];
                    if (!entry.decides) {
                        // Each corner of a triangle is read straight from the leaf's table.
                        const std::uint16_t* corner = entry.corner.data();
                        auto* into = &out.triangles[t - out.firstTriangle];
                        for (int tri = 0; tri < entry.triangleCount; ++tri, corner += 3)
                            into[tri] = {vertexAt[corner[0]], vertexAt[corner[1]],
                                         vertexAt[corner[2]]};
                        t += entry.triangleCount;
                        continue;
                    }
                    // A cube that decides (exact topology): its variant's triangles, between
                    // the vertices of the case's edges and those the variant puts inside.
                    std::array<std::uint32_t, mc::kEdges + mc::kMaxCentres> vertex;
                    for (unsigned m = table[cubeCase].edgeMask; m; m &= m - 1) {
                        const int e = std::countr_zero(m);
                        vertex[e] = vertexAt[kEdgeLatticeOffset[static_cast<std::size_t>(e)]];
                    }
                    const mc::ExactVariant& ev = exactVariant(
                        cubeCase, x, y, z,
                        [&](int vx, int vy, int vz) { return s.value[valueIndex(vx, vy, vz)]; });
                    for (int k = 0; k < ev.centreCount; ++k) {
                        vertex[mc::kCentreVertex + k] = static_cast<std::uint32_t>(centre);
                        writeCentre(s, out, centre++, o, x, y, z, ev, k);
                    }
                    const std::uint8_t* corners = ev.triangles.data();
                    for (int tri = 0; tri < ev.triangleCount; ++tri) {
                        std::array<std::uint32_t, 3> idx = {vertex[corners[3 * tri]],
                                                            vertex[corners[3 * tri + 1]],
                                                            vertex[corners[3 * tri + 2]]};
                        if (mFlip) std::swap(idx[1], idx[2]);
                        out.triangles[t++ - out.firstTriangle] = idx;
                    }
                }
            }
        }
    }

    const GridT& mGrid;
    ValueT mIso;
    bool mThreaded;
    bool mFitted = false;
    bool mExact = false;
    const std::array<mc::ExactCase, 256>& mExactCases = mc::exactTable().cases;
    // Per case, what the passes read of each cut cube in one place: its triangle count, whether
    // its triangles depend on the values (exact topology), and, for a cube inside the leaf, each
    // triangle corner's vertex as an offset into Scratch::vertexOf from the cube's first edge
    // bit, in output order.
    struct CaseEntry {
        std::uint8_t triangleCount;
        bool decides;
        std::array<std::uint16_t, 3 * mc::kMaxTriangles> corner;
    };
    std::array<CaseEntry, 256> mCases;
    std::optional<Vec3d> mOriginChoice;
    std::optional<openvdb::CoordBBox> mBox;
    std::vector<const LeafT*> mLeaves;
    std::vector<const ValueT*> mData;         ///< each leaf's values
    std::vector<openvdb::Coord> mOrigins;     ///< and origin (read without the node)
    std::array<ValueT, 512> mBackgroundLeaf;  ///< what a missing neighbour reads as
    LeafIndex mByOrigin;
    // Per-leaf state, sized once and written in full by the passes (first touch in parallel).
    Buffer<LeafBits> mBits;
    Buffer<LeafEdges> mEdges;
    Buffer<std::uint64_t> mVertexStart, mTriangleStart;
    openvdb::Vec3d mOrigin{0.0};
    bool mFlip = false;
    bool mLinear = false;
    bool mDiagonal = false;
    openvdb::Vec3d mShift{0.0};  ///< mW0 - mOrigin
    openvdb::Vec3d mW0{0.0};
    std::array<openvdb::Vec3d, 3> mJ, mIJT;
};

template <typename GridT>
void extract(const GridT& grid, const MarchingCubesSettings& settings, MeshSink* sink,
             TriangleMesh& mesh) {
    const bool levelSet = grid.getGridClass() == openvdb::GRID_LEVEL_SET;
    if (levelSet && !grid.tree().hasActiveTiles()) {
        Extractor<GridT>(grid, settings).run(sink, mesh);
        return;
    }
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
    Extractor<GridT>(*copy, settings).run(sink, mesh);
}

}  // namespace

TriangleMesh extractSurface(const openvdb::FloatGrid& grid, const MarchingCubesSettings& settings) {
    TriangleMesh mesh;
    extract(grid, settings, nullptr, mesh);
    return mesh;
}

TriangleMesh extractSurface(const openvdb::DoubleGrid& grid,
                            const MarchingCubesSettings& settings) {
    TriangleMesh mesh;
    extract(grid, settings, nullptr, mesh);
    return mesh;
}

void extractSurface(const openvdb::FloatGrid& grid, TriangleMesh& mesh,
                    const MarchingCubesSettings& settings) {
    extract(grid, settings, nullptr, mesh);
}

void extractSurface(const openvdb::FloatGrid& grid, MeshSink& sink,
                    const MarchingCubesSettings& settings) {
    TriangleMesh unused;
    extract(grid, settings, &sink, unused);
}

BoxMesh extractSurfaceInBox(const openvdb::FloatGrid& grid, const openvdb::CoordBBox& cubes,
                            const MarchingCubesSettings& settings) {
    for (int a = 0; a < 3; ++a) {
        if ((cubes.min()[a] & (kLeafDim - 1)) != 0 ||
            ((cubes.max()[a] + 1) & (kLeafDim - 1)) != 0 || cubes.max()[a] < cubes.min()[a]) {
            throw InputError(
                "marching cubes: the box of cubes must be leaf aligned (multiples of 8)");
        }
    }
    if (grid.getGridClass() != openvdb::GRID_LEVEL_SET || grid.tree().hasActiveTiles()) {
        throw InputError("marching cubes in a box needs a level set without active tiles");
    }
    Extractor<openvdb::FloatGrid> extractor(grid, settings, cubes);
    BoxMesh out;
    out.mesh = extractor.run();
    out.border = extractor.borderVertices();
    return out;
}

}  // namespace vdbrecon
