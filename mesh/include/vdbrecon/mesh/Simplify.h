#pragma once
/// @file Simplify.h
/// @brief Error-bounded simplification of a mesh (meshoptimizer's edge collapses), with its
/// open borders and segment borders locked and its topology checked.
///
/// meshoptimizer collapses edges in order of their quadric error (Garland and Heckbert 1997).
/// Its own error estimate is a mean over the planes merged, which the true distance exceeds
/// several times over, and it does not test the link condition, so on its own it can fold
/// the surface into non-manifold edges. simplifyMesh() therefore checks each result and, where
/// it fails, freezes the vertices concerned (their triangles are kept as they came, which
/// locks their neighbours) and simplifies that piece again, until:
/// - every point of the input lies within SimplifySettings::maxError of the result, and every
///   point of the result within it of the input (a Hausdorff distance within the error, up to
///   rounding): each triangle is shown to be within the error whole, from exact
///   point-to-triangle distances at its corners and at points inside it, where needed, by the
///   convexity of the distance to one triangle and the slope of the distance to a surface
///   (docs/simplification.md). A piece of a triangle that these do not decide at a sixteenth
///   of the error counts as too far;
/// - every vertex's triangles still form a disc, or a half-disc on an open border, as in the
///   input, consistently oriented, with no zero-area triangle: the result is closed, manifold
///   and oriented wherever the input was, and its open borders are the input's, vertex for
///   vertex;
/// - no component has vanished. The genus can drop where a handle is thinner than the error
///   (a tunnel of noise closes); nothing else about the topology changes.
/// Where the input is already no disc (a non-manifold vertex, a zero-area triangle), it is kept
/// as it is.
///
/// Vertices are a subset of the input's, with their normals, so the kept ones do not move
/// and the mesh keeps its shading. Each segment is simplified on its own, with its borders
/// locked. The work is split into runs of SimplifySettings::chunkTriangles triangles in Morton
/// order, simplified in parallel with their shared borders frozen, then each segment once
/// more whole; the result depends on the chunk size, not on the thread count.

#include <cstddef>
#include <cstdint>

#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

struct SimplifySettings {
    /// World units the surface may move (see the file comment); 0 or less: no simplification.
    double maxError = 0.0;
    /// Stop at this fraction of the triangles (0 < ratio <= 1) if the error allows fewer; 0:
    /// as few as the error allows.
    double targetRatio = 0.0;
    /// Triangles per piece of the first, parallel pass.
    std::size_t chunkTriangles = std::size_t{1} << 17;
};

/// The simplification a user asks for: the error in world units, or in voxels of the grid
/// the mesh was made from (`--simplify 0.5v`).
struct SimplifyRequest {
    double error = 0.0;  ///< 0: none
    bool inVoxels = false;
    double targetRatio = 0.0;  ///< SimplifySettings::targetRatio

    bool active() const { return error > 0.0; }
    SimplifySettings forVoxel(double voxel) const {
        SimplifySettings s;
        s.maxError = inVoxels ? error * voxel : error;
        s.targetRatio = targetRatio;
        return s;
    }
};

struct SimplifyStats {
    std::uint64_t trianglesBefore = 0;
    std::uint64_t trianglesAfter = 0;
    double error = 0.0;  ///< the bound that held, world units (0: nothing simplified)
};

/// @brief Simplifies @p mesh in place (SimplifySettings); unreferenced vertices go. The result
/// depends on the surface alone, not on how its vertices and triangles are numbered: they
/// come out in the order of their positions (vertices) and of their corners within each
/// segment (triangles), so that a tiled run's merged mesh, which holds an untiled run's
/// triangles in another order, simplifies to the same mesh. Runs in the calling task arena's
/// threads; deterministic.
/// @throw InputError for settings out of range (a ratio outside [0, 1], a non-finite error)
/// or an inconsistent mesh.
SimplifyStats simplifyMesh(TriangleMesh& mesh, const SimplifySettings& settings);

}  // namespace vdbrecon
