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
#include <vector>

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

/// Topologically exact extraction (the asymptotic decider of Nielson and Hamann 1991 on the
/// faces, and an exact interior test), as an extension of the table above. The isosurface of
/// the trilinear interpolant of a cube's eight values meets the cube's faces in curves that
/// depend on each ambiguous face's saddle: the label-1 corners of the face join across it when
/// the bilinear interpolant's saddle value is at or above the isovalue, else its label-0
/// corners do. The curves form loops on the cube's boundary; inside, each component of the
/// surface is a disc bounded by one loop or a tube joining two (there are no closed pieces,
/// since the interpolant is harmonic and has no interior extremum). Which loops a tube joins
/// follows from which boundary regions of each label the interior connects, found exactly by
/// slicing the cube across z (MarchingCubesTable.cpp). A case with ambiguous faces has one
/// FaceResolution per decision of its faces, and each resolution one ExactVariant per way of
/// joining its loops into tubes. Cases without ambiguity keep cubeCases()'s triangles.
inline constexpr int kMaxLoops = 4;
inline constexpr int kMaxExactTriangles = 16;
/// The vertices inside the cube that some variants need, as triangle corners after the 12
/// edges: kCentreVertex + k for the k-th.
inline constexpr int kCentreVertex = kEdges;
inline constexpr int kMaxCentres = 3;
inline constexpr int kFaces = 6;  ///< face f = 2 * axis + side: the corners with that coordinate

/// Loops i < j as a bit: pairs 01, 02, 03, 12, 13, 23 are bits 0 .. 5.
constexpr int loopPairBit(int i, int j) {
    return i == 0 ? j - 1 : i == 1 ? j + 1 : 5;
}

struct ExactVariant {
    std::uint8_t tubes = 0;  ///< loopPairBit() of each pair of loops one tube joins
    /// Vertices inside the cube, where a disc or tube has no triangulation between its loops'
    /// vertices without an edge in a cube face (MC33 puts such vertices in too): vertex
    /// kCentreVertex + k is the mean of the vertices of the edges in centreEdges[k].
    std::uint8_t centreCount = 0;
    std::array<std::uint16_t, kMaxCentres> centreEdges{};
    std::uint8_t triangleCount = 0;
    std::array<std::uint8_t, 3 * kMaxExactTriangles> triangles{};  ///< edges, or kCentreVertex
};

/// The surface's loops on the cube's boundary for one decision of the ambiguous faces.
struct FaceResolution {
    std::uint8_t loopCount = 0;
    /// A corner on each loop's label-1 side and one on its label-0 side.
    std::array<std::uint8_t, kMaxLoops> oneCorner{}, zeroCorner{};
    /// Per corner, the smallest corner joined to it on the cube's boundary (same label).
    std::array<std::uint8_t, kCorners> boundaryClass{};
    std::array<std::uint8_t, kMaxLoops> loopSize{};
    std::array<std::uint8_t, kEdges> loopEdges{};  ///< the loops, one after the other
    std::uint16_t firstVariant = 0;
    std::uint8_t variantCount = 0;  ///< the first joins no loops
};

struct ExactCase {
    std::uint8_t ambiguousFaces = 0;  ///< bit f for each ambiguous face
    /// Whether the triangles depend on the values: an ambiguous face, or several loops that a
    /// tube may join.
    bool decides = false;
    std::uint16_t firstResolution = 0;  ///< one per subset of the ambiguous faces
};

struct ExactTable {
    std::array<ExactCase, 256> cases;
    std::vector<FaceResolution> resolutions;
    std::vector<ExactVariant> variants;
};

/// @brief The exact table, built on first use (thread-safe) and immutable afterwards.
const ExactTable& exactTable();

/// @brief Which ambiguous faces of case @p caseIndex join their label-1 corners, for corner
/// values @p d relative to the isovalue (label 1: d >= 0), as bits in the order of the set bits
/// of ExactCase::ambiguousFaces. The rule for ties: a saddle exactly at the isovalue joins the
/// label-1 corners, as a corner exactly at it has label 1. The products compared are of the
/// face's own four values, so both cubes that share a face decide it alike.
int decideFaces(int caseIndex, const std::array<double, kCorners>& d);

/// @brief The pairs of loops of @p resolution that one tube joins, for values @p d: those whose
/// label-1 sides and label-0 sides the cube connects through its interior. The same tie rule.
int decideTubes(const FaceResolution& resolution, const std::array<double, kCorners>& d);

/// @brief The triangles of the trilinear interpolant's topology for values @p d (relative to
/// the isovalue) of case @p caseIndex; only for cases where exactTable().cases[].decides.
const ExactVariant& exactVariant(int caseIndex, const std::array<double, kCorners>& d);

/// @brief The 24 proper rotations of the cube as corner permutations: rotation r moves
/// corner c to cubeRotations()[r][c]. Rotation 0 is the identity.
const std::array<std::array<std::uint8_t, kCorners>, 24>& cubeRotations();

}  // namespace vdbrecon::mc
