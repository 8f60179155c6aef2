#pragma once
/// @file ReconstructVolume.h
/// @brief Reconstruction with its level set, for library users who want the grid itself.

#include <openvdb/openvdb.h>

#include "vdbrecon/engine/Reconstruct.h"

namespace vdbrecon {

struct Reconstruction {
    openvdb::FloatGrid::Ptr grid;  ///< level set "surface", world transform at true coordinates
                                   ///< (null with settings.segment)
    /// Every grid made: {grid}, or with settings.segment one per planar cluster
    /// ("segment_0001", ... with metadata segment_id, point_count, plane_normal, plane_offset,
    /// plane_rms) and "residual" for the unclustered points, all on one lattice.
    std::vector<openvdb::FloatGrid::Ptr> grids;
    TriangleMesh
        mesh;  ///< with settings.segment, segments holds each triangle's cluster id (-1: residual)
    double voxelSize = 0.0;
};

/// @brief Orients (per settings), splats and meshes @p cloud, which must have normals.
/// Adds stages "orient", "splat", "extract" and counts/values to @p report.
/// @throw InputError for an empty cloud, missing normals, or a missing sensor origin.
Reconstruction reconstructCloud(PointCloud cloud, const ReconstructSettings& settings,
                                Report& report);

}  // namespace vdbrecon
