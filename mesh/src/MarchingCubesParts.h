#pragma once
// Private to marching cubes (MarchingCubes.cpp): a leaf's neighbourhood as bit columns, and
// how cube corners, edges and neighbour leaves are numbered in it.

#include <array>
#include <bit>
#include <cstdint>

namespace vdbrecon::detail::mc {

constexpr int kLeafDim = 8;
// Neighbourhood of a leaf: local coordinates -1 .. 9 on each axis. Cubes with minimum corner
// -1 .. 7 are classified (the -1 layer only to learn which of the leaf's own edges its
// neighbours' cubes use); gradients need values at -1 .. 9.
constexpr int kSpan = 11;
constexpr int kEdgeWords = 3 * 512 / 64;  // owned edges: 3 axes x 512 lower ends

constexpr int edgeBit(int axis, int x, int y, int z) {
    return (axis << 9) | (x << 6) | (y << 3) | z;
}
constexpr int cornerOffset(int corner, int axis) {
    return (corner >> axis) & 1;
}
// Which neighbour (0: -1, 1: this leaf, 2: +1) holds local coordinate c, and where in it.
inline int neighbourOf(int c) {
    return c < 0 ? 0 : c < kLeafDim ? 1 : 2;
}
inline int localIn(int c) {
    return c & (kLeafDim - 1);
}

// Trivial types on purpose: pass 0 and pass 1 write every field, so the arrays holding them
// are never zero-filled.
struct LeafBits {
    std::array<std::uint64_t, 8> label;  ///< offset x*64 + y*8 + z; bit set: value >= iso
    std::array<std::uint64_t, 8> active;
    std::array<std::int32_t, 27> neighbour;  ///< [dx+1][dy+1][dz+1] leaf index, -1: none
};

// Per-leaf results of pass 1 (which writes every field), read by the leaf itself and its -x/-y/-z
// neighbours in pass 2.
struct LeafEdges {
    std::array<std::uint64_t, kEdgeWords> used;    ///< owned edges that carry a vertex
    std::array<std::uint32_t, kEdgeWords> before;  ///< used bits in earlier words
    std::uint32_t vertexCount;
    std::uint32_t triangleCount;

    std::uint32_t rank(int bit) const {
        const int w = bit >> 6;
        const std::uint64_t below = used[w] & ((std::uint64_t{1} << (bit & 63)) - 1);
        return before[w] + static_cast<std::uint32_t>(std::popcount(below));
    }
};

// Label and active masks of the neighbourhood: column (x, y), bit z + 1.
struct Columns {
    std::array<std::array<std::uint16_t, kSpan>, kSpan> label, active;

    std::uint16_t lab(int x, int y) const { return label[x + 1][y + 1]; }
    std::uint16_t act(int x, int y) const { return active[x + 1][y + 1]; }
    bool on(int x, int y, int z) const { return (active[x + 1][y + 1] >> (z + 1)) & 1; }

    // Complete cubes cut by the surface in the cube column at (x, y): bit z + 1 for the cube
    // with minimum corner z, z in -1 .. 7.
    std::uint16_t cutCubes(int x, int y) const {
        const unsigned a = act(x, y) & act(x + 1, y) & act(x, y + 1) & act(x + 1, y + 1);
        const unsigned any = lab(x, y) | lab(x + 1, y) | lab(x, y + 1) | lab(x + 1, y + 1);
        const unsigned all = lab(x, y) & lab(x + 1, y) & lab(x, y + 1) & lab(x + 1, y + 1);
        return static_cast<std::uint16_t>((a & (a >> 1)) & (any | (any >> 1)) &
                                          ~(all & (all >> 1)) & 0x1FFu);
    }

    // Case index of the cube with minimum corner (x, y, z).
    int cubeCase(int x, int y, int z) const {
        int c = 0;
        for (int dy = 0; dy < 2; ++dy) {
            for (int dx = 0; dx < 2; ++dx) {
                const unsigned w = (lab(x + dx, y + dy) >> (z + 1)) & 3u;
                const int at = dx | (dy << 1);
                c |= static_cast<int>(w & 1u) << at;
                c |= static_cast<int>(w >> 1) << (at + 4);
            }
        }
        return c;
    }
};

}  // namespace vdbrecon::detail::mc
