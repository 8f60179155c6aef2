#pragma once
// Private to marching cubes (MarchingCubes.cpp): a leaf's neighbourhood as bit columns, and
// how cube corners, edges and neighbour leaves are numbered in it.

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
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
    std::uint32_t vertexCount;                     ///< edge vertices, then centreCount inside cubes
    std::uint32_t centreCount;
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
    bool on(int x, int y, int z) const { return (active[x + 1][y + 1] >> (z + 1)) & 1; }
    bool in(int x, int y, int z) const { return (label[x + 1][y + 1] >> (z + 1)) & 1; }

    // How many of the six edges at the active corner (x, y, z), each of x, y, z in 0 .. 8,
    // the surface crosses: to an active neighbour of the other label.
    int crossingsAt(int x, int y, int z) const {
        const bool own = in(x, y, z);
        int n = 0;
        for (int a = 0; a < 3; ++a) {
            for (const int s : {-1, 1}) {
                const int nx = x + (a == 0) * s, ny = y + (a == 1) * s, nz = z + (a == 2) * s;
                n += on(nx, ny, nz) && in(nx, ny, nz) != own;
            }
        }
        return n;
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

// Where on an edge the values cross zero, from the values at -1, 0, 1, 2 along its line (b and
// c, the edge's ends, straddle zero: b < 0 <= c or the reverse) and @p linear, the linear
// crossing: the root of the cubic through the four, where that cubic runs monotonically from b
// to c. Where it does not (the surface grazes the edge, or the values are noisy), its root may
// lie far from the linear one, or be one of three, and would jump as a value crosses zero: the
// crossing stays linear there, and in between the two are blended by how monotone the cubic
// is, so the crossing is a continuous function of the values that reaches the corner as that
// corner's value reaches zero, as the linear one does.
// Values that are not finite beyond the edge (a, d) leave the crossing linear.
inline double cubicCrossing(double a, double b, double c, double d, double linear) {
    if (!std::isfinite(a) || !std::isfinite(d)) return linear;
    // Lagrange's cubic in monomial form: b + c1 u + c2 u^2 + c3 u^3.
    const double c1 = -a / 3.0 - b / 2.0 + c - d / 6.0;
    const double c2 = (a + c) / 2.0 - b;
    const double c3 = (d - a) / 6.0 + (b - c) / 2.0;
    auto derivative = [&](double u) { return c1 + u * (2.0 * c2 + 3.0 * u * c3); };
    // The smallest slope on [0, 1] toward c, at an end or where the slope turns, relative to
    // the chord's (1 for a line).
    const double chord = c - b;
    double least = std::min(derivative(0.0) / chord, derivative(1.0) / chord);
    if (c3 != 0.0) {
        const double turn = -c2 / (3.0 * c3);
        if (turn > 0.0 && turn < 1.0) least = std::min(least, derivative(turn) / chord);
    }
    constexpr double kMonotone = 0.25;  // least relative slope at which the cubic counts fully
    const double weight = std::clamp(least / kMonotone, 0.0, 1.0);
    if (!(weight > 0.0)) return linear;
    // Newton steps from the linear crossing to a millionth of a voxel. The cubic is monotonic
    // here, so the root lies between lo, the last u on b's side of it, and hi, the last on c's;
    // a step that leaves them bisects instead.
    double lo = 0.0, hi = 1.0;
    double u = std::clamp(linear, 0.0, 1.0);
    for (int i = 0; i < 8; ++i) {
        const double fu = b + u * (c1 + u * (c2 + u * c3));
        if (fu == 0.0) break;
        ((fu < 0.0) == (b < 0.0) ? lo : hi) = u;
        const double next = u - fu / derivative(u);
        // Converged: done, wherever the step lands (u itself is an end of the bracket now).
        if (std::abs(next - u) < 1e-6) {
            u = std::clamp(next, 0.0, 1.0);
            break;
        }
        u = next > lo && next < hi ? next : 0.5 * (lo + hi);
    }
    return linear + weight * (u - linear);
}

// Index units a vertex moves along the unit gradient, given kappa = Laplacian / |gradient|
// there (kappa1 + kappa2 of a distance, per voxel). The flat triangles between vertices on a
// surface lie on its concave side by about (kappa1 + kappa2) / 2 times the sum of their
// squared edge lengths over 24; the factor below is that for the mean marching-cubes triangle,
// set by measurement on spheres (docs/marching-cubes.md). Where the surface turns within
// less than about four voxels (|kappa| over 0.5: a crease, a thin part, noise) the model does
// not hold, and the move tapers to none at 0.6, continuously so that the vertex is a
// continuous function of the values.
inline double facetShift(double kappa) {
    constexpr double kFactor = 0.05, kResolved = 0.5, kUnresolved = 0.6;
    if (!std::isfinite(kappa)) return 0.0;  // a value around that is not finite
    const double k = std::abs(kappa);
    const double taper = std::clamp((kUnresolved - k) / (kUnresolved - kResolved), 0.0, 1.0);
    return kFactor * kappa * taper;
}

}  // namespace vdbrecon::detail::mc
