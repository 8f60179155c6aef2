#pragma once
/// @file MarchingCubesTable.h
/// @brief The 256-case marching cubes table (Lorensen and Cline 1987), generated in code from
/// the 14 base patterns by the cube's 24 rotations and label complement.
///
/// Conventions. Corner c of a cube sits at offset (c & 1, (c >> 1) & 1, (c >> 2) & 1) from the
/// cube's minimum corner. A corner's label is 1 when its value is >= the isovalue, else 0; the
/// case index has bit c set for label 1. Edge e runs along axis a = e / 4 from corner
/// kEdgeCorners[e][0] to kEdgeCorners[e][1] (= [0] + (1 << a)).
///
/// Consistency. Naive complement symmetry leaves holes where two cubes resolve a shared
/// ambiguous face (diagonal corners with equal labels) differently. Here every face is resolved
/// by one rule that depends only on the face's own four labels: the surface curves on a face
/// cut off each label-1 corner separately (label-0 corners connect across the face). Each base
/// pattern is triangulated from its face curves, once as given and once complemented, so a
/// complemented case is not merely the reversed triangles of its base pattern: both cubes that
/// share a face always produce the same curve on it, and closed level sets give closed meshes.
///
/// Orientation. Triangles are counter-clockwise seen from the label-1 side: their normals point
/// toward values above the isovalue (outward for a signed-distance level set).

#include <array>
#include <cstdint>

namespace vdbrecon::mc {

inline constexpr int kCorners = 8;
inline constexpr int kEdges = 12;
/// Most triangles any case produces under the face rule above: the complements of base
/// patterns 6 and 7, whose label-0 corners join across ambiguous faces, give 5.
inline constexpr int kMaxTriangles = 5;

/// Corners joined by each edge, lower corner first.
inline constexpr std::array<std::array<std::uint8_t, 2>, kEdges> kEdgeCorners = {{
    {0, 1},
    {2, 3},
    {4, 5},
    {6, 7},  // along x
    {0, 2},
    {1, 3},
    {4, 6},
    {5, 7},  // along y
    {0, 4},
    {1, 5},
    {2, 6},
    {3, 7},  // along z
}};

/// The 14 base patterns of Lorensen and Cline (index 0 is the empty cube), as case indices
/// with at most four label-1 corners. Every case is a rotation of one of them or of its
/// complement.
inline constexpr std::array<std::uint8_t, 15> kBasePatterns = {
    0x00,  //  0: nothing
    0x01,  //  1: one corner
    0x03,  //  2: one edge
    0x06,  //  3: two corners across a face
    0x18,  //  4: two corners across the cube
    0x07,  //  5: three corners of a face
    0x19,  //  6: an edge and a corner across the cube from it
    0x16,  //  7: three corners, pairwise across faces
    0x0F,  //  8: a whole face
    0x17,  //  9: a corner and its three neighbours
    0x3C,  // 10: two opposite edges
    0x1B,  // 11: a zig-zag of four corners
    0x1E,  // 12: three corners of a face and one across the cube
    0x69,  // 13: four corners, pairwise across faces (checkerboard)
    0x1D,  // 14: the other zig-zag (mirror image of 11)
};

struct CubeCase {
    std::uint16_t edgeMask = 0;  ///< bit e set when edge e changes label
    std::uint8_t triangleCount = 0;
    std::uint8_t basePattern = 0;  ///< index into kBasePatterns
    std::uint8_t rotation = 0;     ///< index of the rotation taking the base pattern here
    bool complemented = false;     ///< whether the base pattern's labels were complemented
    /// Edge indices, three per triangle, triangleCount triangles.
    std::array<std::uint8_t, 3 * kMaxTriangles> triangles{};
};

/// @brief The table, built on first use (thread-safe) and immutable afterwards.
const std::array<CubeCase, 256>& cubeCases();

/// @brief The 24 proper rotations of the cube as corner permutations: rotation r moves
/// corner c to cubeRotations()[r][c]. Rotation 0 is the identity.
const std::array<std::array<std::uint8_t, kCorners>, 24>& cubeRotations();

}  // namespace vdbrecon::mc
