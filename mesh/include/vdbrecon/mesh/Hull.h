#pragma once
/// @file Hull.h
/// @brief Convex hull of a point set (Qhull), as a closed triangle mesh.

#include <span>

#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

/// @brief The convex hull of origin + positions[i]: its vertices (a subset of the points,
/// renumbered in point order) and triangles facing outward (Qhull's "Qt": merged coplanar
/// facets triangulated, so a sampled cube gives 12 triangles). Computed in double precision
/// relative to @p origin; the mesh's origin is @p origin.
/// @throw InputError when the points span no volume (fewer than 4, or all on a plane or line:
/// use an outline for planar points).
TriangleMesh convexHull(std::span<const Vec3f> positions, const Vec3d& origin);

/// @brief Volume enclosed by a closed, outward-oriented mesh (divergence theorem).
double enclosedVolume(const TriangleMesh& mesh);

}  // namespace vdbrecon
