#pragma once
/// @file Splat.h
/// @brief Oriented points to a narrow-band signed-distance level set.
///
/// Method (weighted tangent planes, in the spirit of Hoppe et al. 1992): each voxel centre x
/// near the points gets
///     d(x) = sum_i w_i n_i . (x - p_i) / sum_i w_i,   w_i = (1 - |x - p_i|^2 / R^2)^2,
/// over the points p_i (unit normals n_i) within the support radius R. A voxel is active when
/// its nearest point lies within the band half-width W, and d is clamped to [-W, W] (world
/// units: voxels x voxel size). One sampled sheet gives one zero crossing: no double walls,
/// and no surface farther than W from the data (a sheet's boundary follows the data's edge).
/// Inactive voxels hold +W outside and -W inside (sign flood fill).
///
/// Parallel and deterministic: points are bucketed by the leaf node that holds them (a sort by
/// leaf and point index); each leaf the points reach is computed on its own from the buckets
/// around it, visited in a fixed order and each in point order, with single-precision sums in
/// index units; leaves join the tree in leaf order. The grid is identical for any number of
/// threads.

#include <cstdint>
#include <span>

#include <openvdb/openvdb.h>

#include "vdbrecon/volume/Types.h"

namespace vdbrecon {

struct SplatSettings {
    double voxelSize = 0.01;   ///< world units; must be > 0
    double bandVoxels = 3.0;   ///< band half-width W, voxels; must be >= 1
    /// Support radius R in voxels; 0 picks W + 1, so every band voxel sees the points that
    /// decide its value.
    double radiusVoxels = 0.0;
    /// Closes holes up to this many voxels across (0: off, the default). Where the splat
    /// above has no value, a second one with band and radius wider by half this size gives
    /// it (clamped to the band): across a hole the rim's tangent planes meet. Open edges of
    /// the data grow by up to half this size too, and faces may then lie up to W plus half
    /// this size from the data.
    double fillHolesVoxels = 0.0;
    bool threaded = true;      ///< run in the caller's task arena; false: serially
};

/// @brief Splats oriented points into a level set whose world transform maps index (i, j, k)
/// to origin + voxelSize * (i, j, k).
/// @param positions points relative to @p origin (world units)
/// @param normals unit normals, one per point, pointing out of the surface
/// @return a FloatGrid of class level set, named "surface", background W * voxelSize.
/// @throw InputError when the sizes differ or the settings are out of range.
openvdb::FloatGrid::Ptr splatPoints(std::span<const Vec3f> positions, std::span<const Vec3f> normals,
                                    const Vec3d& origin, const SplatSettings& settings);

}  // namespace vdbrecon
