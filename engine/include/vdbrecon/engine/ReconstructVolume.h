#pragma once
/// @file ReconstructVolume.h
/// @brief Reconstruction with its level set, for library users who want the grid itself.

#include <openvdb/openvdb.h>

#include "vdbrecon/engine/Reconstruct.h"

namespace vdbrecon {

struct Reconstruction {
    openvdb::FloatGrid::Ptr grid;  ///< level set "surface", world transform at true coordinates
    TriangleMesh mesh;
    double voxelSize = 0.0;
};

/// @brief Orients (per settings), splats and meshes @p cloud, which must have normals.
/// Adds stages "orient", "splat", "extract" and counts/values to @p report.
/// @throw InputError for an empty cloud, missing normals, or a missing sensor origin.
Reconstruction reconstructCloud(PointCloud cloud, const ReconstructSettings& settings, Report& report);

}  // namespace vdbrecon
