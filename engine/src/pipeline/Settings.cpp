#include "pipeline/Settings.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pipeline/Spacing.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon {

double estimateSpacing(const PointCloud& cloud) {
    return detail::estimateSpacing(cloud, 1);
}

namespace detail {

std::pair<Vec3f, Vec3f> localBounds(const PointCloud& cloud) {
    Vec3f lo = cloud.positions.at(0), hi = lo;
    for (const Vec3f& p : cloud.positions) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
        }
    }
    return {lo, hi};
}

double estimateSpacing(const PointCloud& cloud, std::size_t stride) {
    if (cloud.size() < 2) return 0.0;
    const auto [lo, hi] = localBounds(cloud);
    SpacingEstimator estimator(lo, hi);
    std::size_t sampled = 0;
    for (std::size_t i = 0; i < cloud.size(); i += stride, ++sampled)
        estimator.add(cloud.positions[i]);
    if (sampled == cloud.size()) return estimator.spacing();
    return estimator.spacing() * std::sqrt(double(sampled) / double(cloud.size()));
}

double deriveVoxelSize(const ReconstructSettings& s,
                       const std::function<double()>& measureSpacing) {
    if (!std::isfinite(s.voxelSize) || s.voxelSize < 0) {
        throw InputError::ofSetting("voxelSize",
                                    "the voxel size must be a positive, finite number (or 0: from "
                                    "the point spacing)");
    }
    const double voxel = s.voxelSize > 0 ? s.voxelSize : measureSpacing();
    if (!(voxel > 0)) {
        throw InputError::ofSetting("voxelSize",
                                    "cannot derive a voxel size (all points coincide); give one");
    }
    return voxel;
}

SplatSettings splatSettingsOf(const ReconstructSettings& s, double voxelSize) {
    SplatSettings splat;
    splat.voxelSize = voxelSize;
    splat.bandVoxels = s.bandVoxels;
    splat.radiusVoxels = s.radiusVoxels;
    splat.coreVoxels = s.coreVoxels;
    splat.sparseStretch = s.stretch;
    splat.fillHolesVoxels = s.fillHolesVoxels;
    return splat;
}

double sphereRadiusVoxels(const ReconstructSettings& s) {
    return std::max(1.5, s.radiusVoxels);
}

GapSettings gapSettingsOf(const ReconstructSettings& s, double voxelSize) {
    GapSettings g;
    const double R = s.method == SplatMethod::Oriented
                         ? supportRadius(splatSettingsOf(s, voxelSize))
                         : sphereRadiusVoxels(s);
    g.holePerimeter = 2.0 * 3.14159265358979323846 * R * voxelSize;
    g.fragmentSize = R * voxelSize;
    return g;
}

void reportGaps(const GapStats& g, Report& report) {
    report.setCount("fragments_removed", static_cast<std::int64_t>(g.fragments));
    report.setCount("fragment_triangles_removed", static_cast<std::int64_t>(g.fragmentTriangles));
    report.setCount("holes_filled", static_cast<std::int64_t>(g.holesFilled));
    report.setCount("fill_triangles", static_cast<std::int64_t>(g.fillTriangles));
    report.setCount("boundary_loops_left", static_cast<std::int64_t>(g.loopsLeft));
}

void reportSimplify(const SimplifyStats& stats, Report& report) {
    report.setCount("triangles_before_simplify", static_cast<std::int64_t>(stats.trianglesBefore));
    report.setValue("simplify_error", stats.error);
}

std::optional<NamedSetting> wholeCloudSetting(const ReconstructSettings& s) {
    if (s.segment) return NamedSetting{"segment", "segmentation"};
    if (s.smoothSteps > 0) return NamedSetting{"smoothSteps", "smoothing"};
    if (s.outlierStd > 0) return NamedSetting{"outlierStd", "outlier removal"};
    if (s.downsampleCellSize > 0) return NamedSetting{"downsampleCellSize", "down-sampling"};
    if (s.method == SplatMethod::Spheres) return NamedSetting{"method", "the spheres method"};
    return std::nullopt;
}

namespace {

std::string exact(double v) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

}  // namespace

std::string describeSettings(const ReconstructSettings& s) {
    std::string f = splatFingerprint(splatSettingsOf(s, s.voxelSize)) + "|";
    f += std::to_string(s.neighbours) + "|" + std::to_string(static_cast<int>(s.orientation));
    if (s.sensor) {
        for (double v : *s.sensor) f += "|" + exact(v);
    }
    f += std::string("|") + (s.read.skipInvalid ? "skip" : "strict");
    if (s.read.box) {
        for (int a = 0; a < 3; ++a)
            f += "|" + exact(s.read.box->min[a]) + "|" + exact(s.read.box->max[a]);
    }
    f += std::string("|") + placementName(s.vertices) + "|" + topologyName(s.topology);
    return f;
}

}  // namespace detail

}  // namespace vdbrecon
