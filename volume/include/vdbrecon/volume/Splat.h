#pragma once
/// @file Splat.h
/// @brief Oriented points to a narrow-band signed-distance level set.
///
/// Method (weighted tangent spheres, in the spirit of Hoppe et al. 1992 with a curvature
/// term): each voxel centre x near the points gets
///     d(x) = sum_i w_i f_i(x) / sum_i w_i,   w_i = (1 - |x - p_i|^2 / R^2)^4,
///     f_i(x) = n_i . (x - p_i) + (k_i / 2) |x - p_i|^2 + q_i(x - p_i),
/// over the points p_i (unit normals n_i) within the support radius R. Without q_i, f_i is the
/// algebraic distance to the sphere of curvature k_i tangent to the surface at p_i (the tangent
/// plane where k_i = 0): its zero set is that sphere, so d is exact on spheres, and the
/// isotropic average removes the leading error of tangent planes, which move a surface off by
/// about R^2 k / 6. q_i(d) = (a_i / 2)(d_u^2 - d_v^2) + b_i d_u d_v, with d_u, d_v the
/// components of d along an orthonormal basis (u, v) of the plane normal to n_i, is the
/// point's anisotropy: with it the zero set of f_i follows the surface's two principal
/// curvatures k_i +- |(a_i, b_i)| to second order, as on a cylinder or a torus. A sphere
/// follows only their mean, and averages over unevenly placed samples do not cancel the
/// difference.
///
/// Core (SplatSettings::coreVoxels = C < R, default 2 voxels): the voxel also gets D_C, the
/// same average with weights (1 - |x - p_i|^2 / C^2)^4 (0 beyond C) + 0.02 w_i, and its value
/// is D_C + v (d - D_C), v = sum_i w_i v_i / sum_i w_i. v_i, point i's noise share, maps the
/// mean over the kept points of its cell (4^3 voxels) of s_j from 0.2 voxel (0) to 0.25 (1),
/// where s_j is the RMS over the same-side neighbours within C (weights (1 - r^2 / C^2)^2, j
/// itself included at 0) of their distance e = n_k . (p_j - p_k) + (k_j / 2) |p_j - p_k|^2,
/// or 0.25 voxel without such a neighbour. Clean samples thus decide the surface within C;
/// noisy ones are averaged over R.
///
/// Curvature: k_i is the point's mean curvature, the weighted least-squares fit of
/// n_j - n_i = k_i (p_j - p_i) over its neighbours p_j within R whose normals lie within 60
/// degrees of n_i (not the far side of a thin part, nor the other face of a crease), with
/// w_ij = (1 - |p_j - p_i|^2 / R^2)^2:
///     k_i = sum_j w_ij (n_j - n_i) . (p_j - p_i) / sum_j w_ij |p_j - p_i|^2,
/// 0 where the denominator is 0, and clamped to 2 / R in magnitude (a radius of curvature
/// below half the support is not resolved).
/// Anisotropy: (a_i, b_i) = ((s11 - s22) / 2, s12) of the symmetric 2 x 2 S that fits
/// (n_j - n_i) = S (p_j - p_i) best in (u, v) (weighted least squares, same neighbours and
/// weights), with its share: 1 where S leaves at most 5 % of sum_j w_ij |n_j - n_i|^2
/// unexplained, 0 from 10 % (noisy normals, or the face normals of a faceted mesh, which
/// leave 30 % or more), linear between; times 0 where the neighbours' spread across their
/// main tangent direction (the smaller eigenvalue of sum_j w_ij d d^T) is at most a tenth of
/// that along it (a scan line, across which the fit is not determined) and 1 from a fifth,
/// linear between. Its size is limited to 2 / R - |k_i|, so no principal curvature passes
/// the limit.
///
/// Isolated points are dropped before the sums. Alone, such a point (an outlier, or a normal
/// at odds with all around it) would make a disc of its own. A point is isolated when
/// - the weights w_ij of those same-side neighbours, its own 1 included, add up to under 2;
/// - or it is outweighed: the w_ij of the samples facing the other way (normals more than 120
///   degrees from n_i) within 0.75 voxel of it along n_i add up to more than half that
///   same-side sum. That is one place sampled as two opposite surfaces, as duplicated faces of
///   opposite orientation are, whose average would cancel: a side with under half the other's
///   weight goes, and two sides sampled alike both go (a part that thin has no voxel centre
///   inside it to hold);
/// - or it lies more than a voxel off its neighbours' surface: the mean over the neighbours
///   j != i of n_j . (p_i - p_j) + (k_i / 2) |p_i - p_j|^2.
///
/// Stretch (SplatSettings::sparseStretch = S, default 2.25): point i's support radius and band
/// are g_i R and g_i W, 1 <= g_i <= S: w_i = (1 - |x - p_i|^2 / (g_i R)^2)^4 within g_i R, and
/// its curvature fit, isolation test and curvature limits use g_i R. g_i is the larger of:
/// - sparse: its own stretch t_i is 1 where more than 6 same-side neighbours (normals within
///   60 degrees, itself included) lie within 0.6 R and cover the disc around it (of the
///   second moments of their tangent offsets about p_i, the smaller eigenvalue is at least 0.2
///   of the larger: not a scan line); else the least of 1.25, 1.5, ..., S for which those
///   within that many times 0.6 R do; else 1 (too sparse to stretch for). The sparse stretch
///   is the mean of t over the points of the 3^3 cells around i's own (before isolated points
///   go), taken as 1 below 1.125;
/// - noisy (with a core only): with m the mean of the spreads s_j (above) over the kept
///   points of those cells, 1 + 0.25 floor((S - 1) min(1, (m - 0.2) / 0.2) / 0.25), at most S,
///   where m > 0.2 (voxels); the point's half curvature is then clamped to 1 / (g_i R) and its
///   anisotropy to 2 / (g_i R) - 2 |k_i|.
/// The surface so reaches across the gaps between sparse samples and averages noisy ones over
/// more of them, while clean, dense samples keep R and W.
///
/// Band: a voxel is active when a point i lies within its band g_i W of it, and d is clamped
/// to [-W, W] (world units: voxels x voxel size). One sampled sheet gives one zero crossing:
/// no double walls, and no surface farther than g_i W from the data (a sheet's boundary
/// follows the data's edge). Inactive voxels hold +W outside and -W inside (sign flood fill).
///
/// Creases: averaging two planes rounds a convex edge outward (by about a voxel at a box's
/// corner) and a concave one inward. So each leaf node first groups the points within their
/// reach g_i max(R, W) of its voxels along every axis by normal: normals fall in 54 direction
/// bins (the cube face a normal points through, cut 3 x 3); bins of at least 8 points merge,
/// transitively, while their mean normals lie within 30 degrees, and smaller bins join the bin
/// of nearest mean normal. Each group has a plane: its mean normal (normalized) through its
/// centroid. The leaf keeps the formula above unless it has 2 to 4 groups, each a plane (the
/// mean of its unit normals at least cos 15 degrees long, RMS distance of its points to its
/// plane at most 0.5 voxel), no two facing more than 135 degrees apart (a thin sheet's two
/// sides). Then group g gets its own average D_g (the formula over its points) and share
/// s_g = min(1, 2 W_g / max_h W_h) of the weight sums W_g; groups a and b are convex when no
/// point of either lies more than 1.5 voxels in front of the other's plane, and
///     M_a = max(D_a, max over present b convex to a of D_a + s_b (D_b - D_a)),
///     U = max_a M_a,   d(x) = min over present a of M_a + (1 - s_a) (U - M_a),
/// over the groups with weight at x: a union of intersections of half-spaces, so a convex
/// crease takes the max of its planes and a concave one the min, continuous as groups come
/// into reach. With one group present this is the formula above.
///
/// Parallel and deterministic: points are bucketed by cells of 4^3 voxels (a radix sort by
/// cell), each cell's points ordered by their values (the bits of their coordinates within the
/// cell, then of their normal); each point's curvature sums its neighbours in that order; each
/// leaf the points reach is computed on its own from the
/// cells around it, visited in a fixed order, with single-precision sums in index units;
/// leaves join the tree in leaf order.
/// The grid is identical for any number of threads, any SIMD width (SplatSettings::simdLanes)
/// and any order of the points.

#include <cstdint>
#include <span>
#include <vector>

#include <openvdb/openvdb.h>

#include "vdbrecon/base/Types.h"
#include "vdbrecon/volume/SplatSettings.h"

namespace vdbrecon {

/// @brief Splats oriented points into a level set whose world transform maps index (i, j, k)
/// to latticeAnchor(origin, voxelSize) + voxelSize * (i, j, k): the lattice is anchored to
/// world coordinates, not to the origin the points were stored with.
/// @param positions points relative to @p origin (world units)
/// @param normals unit normals, one per point, pointing out of the surface
/// @return a FloatGrid of class level set, named "surface", background W * voxelSize.
/// @throw InputError when the sizes differ, the settings are out of range (band, radius and
/// half the hole size together at most 256 voxels), or a point is not finite or lies 2^22
/// voxels or more (less that reach and a leaf) from the origin along an axis.
openvdb::FloatGrid::Ptr splatPoints(std::span<const Vec3f> positions,
                                    std::span<const Vec3f> normals, const Vec3d& origin,
                                    const SplatSettings& settings);

/// @brief As above (the same grid, bit for bit), but takes the points and frees them as soon
/// as the splat has its own copy, before the grid's leaves are made: the peak memory is 24
/// bytes per point lower.
openvdb::FloatGrid::Ptr splatPoints(std::vector<Vec3f>&& positions, std::vector<Vec3f>&& normals,
                                    const Vec3d& origin, const SplatSettings& settings);

}  // namespace vdbrecon
