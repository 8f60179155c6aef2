#include "pipeline/Settings.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pipeline/Spacing.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon {

double estimateSpacing(const PointCloud& cloud) {
    if (cloud.size() < 2) return 0.0;
    Vec3f lo = cloud.positions[0], hi = lo;
    for (const Vec3f& p : cloud.positions) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
        }
    }
    detail::SpacingEstimator estimator(lo, hi);
    for (const Vec3f& p : cloud.positions) estimator.add(p);
    return estimator.spacing();
}

namespace detail {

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
    splat.fillHolesVoxels = s.fillHolesVoxels;
    return splat;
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
    return f;
}

}  // namespace detail

}  // namespace vdbrecon
