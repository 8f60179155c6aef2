#pragma once
/// @file MeshCheck.h
/// @brief Topological and geometric checks of triangle meshes, used by `vdbrecon check` and
/// by the tests: boundary and non-manifold edges, non-manifold vertices, orientation,
/// components, Euler characteristic, degenerate triangles, coincident vertices; distances
/// between two meshes.

#include <cstdint>

#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

struct MeshCheck {
    std::uint64_t vertices = 0;  ///< referenced by at least one triangle
    std::uint64_t unreferencedVertices = 0;
    std::uint64_t edges = 0;  ///< distinct undirected edges
    std::uint64_t triangles = 0;
    std::uint64_t boundaryEdges = 0;        ///< used by exactly one triangle
    std::uint64_t nonManifoldEdges = 0;     ///< used by three or more triangles
    std::uint64_t nonManifoldVertices = 0;  ///< whose triangles form more than one fan
    std::uint64_t misorientedEdges = 0;     ///< two triangles traverse them the same way
    std::uint64_t degenerateTriangles = 0;  ///< repeated corner or zero area
    std::uint64_t duplicateTriangles = 0;   ///< same three corners as another triangle
    std::uint64_t coincidentVertices = 0;   ///< referenced, at an earlier one's position
    std::uint64_t components = 0;           ///< edge-connected components of triangles
    std::int64_t eulerCharacteristic = 0;   ///< vertices - edges + triangles
    double area = 0.0;                      ///< world units squared

    bool closed() const { return boundaryEdges == 0; }
    bool manifold() const { return nonManifoldEdges == 0 && nonManifoldVertices == 0; }
    bool oriented() const { return misorientedEdges == 0; }
};

/// @brief Checks @p mesh. O(T log T) for T triangles; single-threaded.
/// @throw InputError for an inconsistent mesh (indices out of range).
MeshCheck checkMesh(const TriangleMesh& mesh);

struct MeshDistance {
    double chamfer = 0.0;          ///< mean of the two directed mean distances
    double hausdorff = 0.0;        ///< largest distance either way
    double meshToReference = 0.0;  ///< largest distance from the mesh's samples to the reference
    double referenceToMesh = 0.0;  ///< largest distance from the reference's samples to the mesh
    double fScore = 0.0;           ///< harmonic mean of precision and recall within threshold
    double precision = 0.0;  ///< fraction of the mesh's samples within threshold of the reference
    double recall = 0.0;     ///< fraction of the reference's samples within threshold of the mesh
    double threshold = 0.0;
};

/// @brief Distances between the surfaces of @p mesh and @p reference, from samples on each
/// (every vertex, plus about @p samplesPerMesh points inside the triangles, weighted by area)
/// to the other's nearest triangle (exact point-triangle distances over a uniform grid).
/// Deterministic.
/// @param threshold F-score distance in world units; <= 0 picks 1 % of the reference's
/// bounding-box diagonal.
MeshDistance compareMeshes(const TriangleMesh& mesh, const TriangleMesh& reference,
                           double threshold = 0.0, std::size_t samplesPerMesh = 200'000);

}  // namespace vdbrecon
