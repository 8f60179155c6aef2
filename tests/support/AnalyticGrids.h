#pragma once
// Test support: narrow-band level sets of analytic shapes with exact distances, and small
// hand-made grids.

#include <functional>

#include <openvdb/openvdb.h>

namespace vdbrecon::test {

/// Samples an exact signed-distance function (negative inside, world units) at every voxel of
/// the index box @p box; voxels within @p halfWidth voxels of the surface become active.
openvdb::FloatGrid::Ptr sampleLevelSet(const std::function<double(const openvdb::Vec3d&)>& sdf,
                                       const openvdb::CoordBBox& box, double voxelSize,
                                       double halfWidth = 3.0);

/// Torus around the z axis through @p center: ring radius @p major, tube radius @p minor.
openvdb::FloatGrid::Ptr torusLevelSet(double major, double minor, const openvdb::Vec3d& center,
                                      double voxelSize, double halfWidth = 3.0);

/// Axis-aligned box [lo, hi] (world units) with its exact signed distance.
openvdb::FloatGrid::Ptr boxLevelSet(const openvdb::Vec3d& lo, const openvdb::Vec3d& hi,
                                    double voxelSize, double halfWidth = 3.0);

}  // namespace vdbrecon::test
