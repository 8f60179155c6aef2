#pragma once
// Two meshes of one surface compared without regard to vertex order: for meshes whose
// vertices are numbered differently (grids whose trees sit differently), or whose values
// differ by rounding.

#include <cstddef>

#include "vdbrecon/base/Types.h"
#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon::test {

struct MeshMatch {
    std::size_t unmatchedVertices = 0;   ///< vertices of b (moved back) with none of a near
    std::size_t differingTriangles = 0;  ///< triangles in one mesh and not the other
};

/// @brief Matches each vertex of @p b, moved by -@p shift, to the nearest vertex of @p a
/// within @p tolerance (vertices of a at one position count as one), then compares the two
/// triangle sets through that matching, each triangle as its least rotation.
MeshMatch matchMeshes(const TriangleMesh& a, const TriangleMesh& b, const Vec3d& shift,
                      double tolerance);

}  // namespace vdbrecon::test
