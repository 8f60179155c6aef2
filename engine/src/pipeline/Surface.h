#pragma once
// Private: the core that every reconstruction runs, untiled or as a tile (Reconstruct.cpp).

#include <vector>

#include <openvdb/openvdb.h>

#include "vdbrecon/engine/PointCloud.h"
#include "vdbrecon/engine/Reconstruct.h"
#include "vdbrecon/engine/Report.h"
#include "vdbrecon/mesh/MarchingCubes.h"

namespace vdbrecon::detail {

/// Which mesh reconstructSurface() makes, and where it goes.
struct SurfaceTarget {
    /// Mesh only the cubes whose minimum corners lie in this box (index space, leaf aligned:
    /// a tile's own cubes), listing the vertices it shares with the boxes around it; null:
    /// every cube.
    const openvdb::CoordBBox* cubes = nullptr;
    /// Hand the mesh to this sink as marching cubes makes it (not with cubes); null: keep it.
    MeshSink* sink = nullptr;
};

/// What reconstructSurface() made.
struct Surface {
    openvdb::FloatGrid::Ptr grid;      ///< the level set "surface"
    TriangleMesh mesh;                 ///< empty when it went to SurfaceTarget::sink
    std::vector<BorderVertex> border;  ///< with SurfaceTarget::cubes: the shared vertices
};

/// @brief The one core of every run: orients @p cloud's normals (orientCloud; the oriented
/// method only), splats it at @p voxelSize (splatSettingsOf), smooths the level set
/// (settings.smoothSteps) and extracts the mesh that @p target asks for, in the cloud's frame.
/// The cloud is consumed: its memory goes before the grid's leaves and the mesh arrive.
/// Adds stages "orient", "splat", "smooth", "extract" to @p report.
/// @throw InputError as orientCloud() and splatPoints().
Surface reconstructSurface(PointCloud&& cloud, const ReconstructSettings& settings,
                           double voxelSize, const SurfaceTarget& target, Report& report);

}  // namespace vdbrecon::detail
