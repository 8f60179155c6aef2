#pragma once
/// @file LevelSetOps.h
/// @brief Level-set operations built on OpenVDB's tools: smoothing, and the sphere-union
/// splat kept as the baseline and as the fallback for unoriented points.

#include <span>

#include <openvdb/openvdb.h>

#include "vdbrecon/base/Types.h"

namespace vdbrecon {

/// @brief @p steps steps of mean-curvature flow (tools::LevelSetFilter::meanCurvature, which
/// renormalizes the band after each step). Smooths noise of about a voxel; shrinks curved
/// parts slightly. 0 steps leaves the grid untouched.
/// @throw InputError for a grid that is not a level set, or negative steps.
void smoothLevelSet(openvdb::FloatGrid& grid, int steps);

/// @brief Sphere-union splat (tools::particlesToSdf): every point becomes a sphere of
/// @p radiusVoxels (at least 1.5) voxels, and the level set is their union's surface.
/// Needs no normals, but a sampled sheet becomes a thin slab with two walls (the method's
/// known flaw: an outer and an inner surface). Index (i, j, k) maps to
/// latticeAnchor(origin, voxelSize) + voxelSize (i, j, k), as for splatPoints().
/// @throw InputError for out-of-range settings.
openvdb::FloatGrid::Ptr splatSpheres(std::span<const Vec3f> positions, const Vec3d& origin,
                                     double voxelSize, double radiusVoxels, double bandVoxels);

}  // namespace vdbrecon
