#pragma once
// Private: what every run (untiled, each tile, each MPI rank's tile) derives from the
// reconstruct settings, in one place each.

#include <functional>
#include <optional>
#include <string>
#include <utility>

#include "vdbrecon/engine/Reconstruct.h"
#include "vdbrecon/engine/Report.h"
#include "vdbrecon/mesh/GapClosing.h"
#include "vdbrecon/mesh/Simplify.h"
#include "vdbrecon/volume/SplatSettings.h"

namespace vdbrecon::detail {

/// @brief The voxel size of a run: settings.voxelSize when set, else @p measureSpacing() (the
/// mean point spacing, estimateSpacing()), which is called only then.
/// @throw InputError (setting "voxelSize") when that is not > 0 (all points coincide).
double deriveVoxelSize(const ReconstructSettings& settings,
                       const std::function<double()>& measureSpacing);

/// How far from a point, in voxels, the wider neighbourhoods of normal estimation reach
/// (NormalSettings::wideRadius): a tile's halo holds the neighbours within it.
constexpr double kNormalReachVoxels = 8.0;

/// The smallest and largest local (float) coordinates of a non-empty cloud, per axis.
std::pair<Vec3f, Vec3f> localBounds(const PointCloud& cloud);

/// @brief estimateSpacing() from every @p stride-th point: their cells' area over the whole
/// count. Stride 1 is estimateSpacing() itself; a larger one bounds the cost on large clouds
/// where every cell holds many points.
double estimateSpacing(const PointCloud& cloud, std::size_t stride);

/// @brief The splat of a run at @p voxelSize: the one mapping from reconstruct settings to
/// splat settings.
SplatSettings splatSettingsOf(const ReconstructSettings& settings, double voxelSize);

/// @brief The spheres method's sphere radius, voxels: the splat radius when set, else 1.5,
/// OpenVDB's smallest (with points about a voxel apart the spheres overlap along the surface).
double sphereRadiusVoxels(const ReconstructSettings& settings);

/// @brief The gap closing of a run at @p voxelSize (settings.closeGaps): holes up to 2 pi R
/// around, R the splat's support radius (the spheres' radius for that method).
GapSettings gapSettingsOf(const ReconstructSettings& settings, double voxelSize);

/// @brief Adds what closing the gaps did to @p report: counts "fragments_removed",
/// "fragment_triangles_removed", "holes_filled", "fill_triangles", "boundary_loops_left".
void reportGaps(const GapStats& stats, Report& report);

/// @brief Adds what simplification did to @p report: the count "triangles_before_simplify" and
/// the value "simplify_error" (the bound that held, world units).
void reportSimplify(const SimplifyStats& stats, Report& report);

/// A setting by its field name and in words.
struct NamedSetting {
    const char* field;
    const char* words;
};

/// @brief The first setting that needs the whole cloud at once, and so does not run in tiles:
/// segment, smoothSteps, outlierStd, downsampleCellSize or the spheres method; empty when
/// there is none.
std::optional<NamedSetting> wholeCloudSetting(const ReconstructSettings& settings);

/// @brief The settings that shape a run's grid and mesh, as text: equal texts give equal
/// results for the same input (a tiled run's resume compares them).
std::string describeSettings(const ReconstructSettings& settings);

}  // namespace vdbrecon::detail
