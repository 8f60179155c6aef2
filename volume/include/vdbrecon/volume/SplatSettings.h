#pragma once
/// @file SplatSettings.h
/// @brief The splat's settings and how far they reach, without OpenVDB: planners (tiles,
/// halos) ask here how far a point's splat can change the grid.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "vdbrecon/base/Types.h"

namespace vdbrecon {

struct SplatSettings {
    double voxelSize = 0.01;  ///< world units; must be > 0
    double bandVoxels = 3.0;  ///< band half-width W, voxels; must be >= 1
    /// Support radius R in voxels; 0 picks W + 1.5 (supportRadius()), so every band voxel
    /// sees the points that decide its value.
    double radiusVoxels = 0.0;
    /// Core radius C in voxels (0: none). With 0 < C < R, where the samples are clean the
    /// surface follows those within C, weighed (1 - r^2 / C^2)^4 plus 0.02 of their weight over
    /// R, which still bridges the gaps between them; where they are noisy it is the average
    /// over R as without a core (Splat.h states the rule).
    double coreVoxels = 2.0;
    /// Closes holes up to this many voxels across (0: off, the default). Where the splat
    /// above has no value, a second one with band and radius wider by half this size gives
    /// it (clamped to the band): across a hole the rim's tangent planes meet. Open edges of
    /// the data grow by up to half this size too, and faces may then lie up to W plus half
    /// this size from the data.
    double fillHolesVoxels = 0.0;
    /// How far a point's support radius R and band W may stretch where the samples are
    /// sparse or noisy, as a multiple (1: not at all). Sparse: where a point's same-side
    /// neighbours within 0.6 R are too few or do not cover the disc around it (a scan line),
    /// the support grows to where they do. Noisy (with a core): where the spread that sets
    /// the noise share exceeds 0.2 voxel, the support grows with it. Both are evened out over
    /// regions of 3^3 cells (Splat.h states the rules). Clean, dense samples keep R and W.
    double sparseStretch = 2.25;
    bool threaded = true;  ///< run in the caller's task arena; false: serially
    /// The kernel's SIMD width: 8 or 16 floats, or 0 (the default) for 16 where the CPU has
    /// AVX-512 and 8 elsewhere. Both give the same grid, bit for bit; only the speed differs.
    int simdLanes = 0;
};

/// @brief The settings that shape the grid, as exact text: equal texts give the same grid
/// for the same points (threaded and simdLanes never change it). A new setting that shapes
/// the grid joins this text, so that tiled runs do not resume across it.
inline std::string splatFingerprint(const SplatSettings& s) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "curved|%.17g|%.17g|%.17g|%.17g", s.voxelSize, s.bandVoxels,
                  s.radiusVoxels, s.fillHolesVoxels);
    // Without a core the text is as it was before cores, so that such tiled runs still resume.
    if (s.coreVoxels > 0) {
        const std::size_t used = std::strlen(buf);
        std::snprintf(buf + used, sizeof buf - used, "|core %.17g", s.coreVoxels);
    }
    if (s.sparseStretch != 1) {
        const std::size_t used = std::strlen(buf);
        std::snprintf(buf + used, sizeof buf - used, "|stretch %.17g", s.sparseStretch);
    }
    return buf;
}

/// @brief Where index (0, 0, 0) of a grid of voxel size h lies for points stored relative to
/// @p origin: the multiple of 4096 h (the side of an OpenVDB tree's top-level node) nearest
/// to the origin along each axis. The lattice, and every node of the tree on it, are so
/// anchored to world coordinates (index = world / h, but for a whole number of top-level
/// nodes): the same points read with any origin (each file's own, a georeferenced offset) get
/// the same grid, and files of one survey processed separately get grids on one lattice. The
/// anchor lies within 2048 voxels of the origin.
inline Vec3d latticeAnchor(const Vec3d& origin, double voxelSize) {
    const double node = 4096.0 * voxelSize;
    return {node * std::round(origin[0] / node), node * std::round(origin[1] / node),
            node * std::round(origin[2] / node)};
}

/// The support radius R in voxels: SplatSettings::radiusVoxels, or W + 1.5 when that is 0.
inline double supportRadius(const SplatSettings& s) {
    return s.radiusVoxels > 0 ? s.radiusVoxels : s.bandVoxels + 1.5;
}

/// The core radius C in voxels that the splat uses: SplatSettings::coreVoxels when it is
/// positive and below the support radius, else 0 (no core).
inline double coreRadius(const SplatSettings& s) {
    return s.coreVoxels > 0 && s.coreVoxels < supportRadius(s) ? s.coreVoxels : 0.0;
}

/// The most a sparse point's support and band stretch: SplatSettings::sparseStretch, at least 1.
inline double stretchLimit(const SplatSettings& s) {
    return std::max(1.0, s.sparseStretch);
}

/// How far one point's splat reaches, in voxels along each axis from the point. S is
/// stretchLimit(); with hole filling, R and W are the wide splat's (plus half the hole size).
struct SplatReach {
    /// The farthest voxel whose value the point can change: S max(R, W).
    double valueVoxels = 0.0;
    /// The farthest voxel the point can make active: S W.
    double activeVoxels = 0.0;
    /// The farthest voxel whose value the point's position can change through other points
    /// too: valueVoxels plus how far those points may lie. Without a stretch (S = 1): R, the
    /// radius of their curvature fits, plus with a core a cell's diagonal d = 4 sqrt 3 voxels
    /// (a point's noise share is its cell's). With one: the larger of S R + 2 d (a fit's
    /// radius, then the 3^3 cells over which the spreads are averaged into the noisy
    /// stretch) and 0.6 S R + 3 d (the sparse stretch's reach, those cells, and the cell
    /// whose most stretched point sets how far a fit gathers). Halos hold the points this
    /// far out.
    double pointVoxels = 0.0;
};

/// @brief The reach of splatPoints() under @p s (Splat.h). The rule is stated here once:
/// the splat's own checks, tile halos and tile planning all use it.
inline SplatReach splatReach(const SplatSettings& s) {
    const double grow = 0.5 * s.fillHolesVoxels;
    const double W = s.bandVoxels + grow;
    const double R = supportRadius(s) + grow;
    const double S = stretchLimit(s);
    const double cell = 4.0 * std::sqrt(3.0);
    const double others = S > 1 ? std::max(S * R + 2 * cell, 0.6 * S * R + 3 * cell)
                                : R + (coreRadius(s) > 0 ? cell : 0.0);
    return {S * std::max(R, W), S * W, S * std::max(R, W) + others};
}

}  // namespace vdbrecon
