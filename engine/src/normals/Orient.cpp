// The clean-up and orientation steps of a reconstruction: what happens to the points between
// reading them and splatting them.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "pipeline/Settings.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/Cleanup.h"
#include "vdbrecon/engine/Normals.h"
#include "vdbrecon/engine/Reconstruct.h"

namespace vdbrecon {

namespace {

// Flips normals per settings.orientation (Keep and Auto leave them) and normalizes them.
// Propagation uses @p graph when given (the lists normal estimation found), else its own.
void orientNormals(PointCloud& cloud, const ReconstructSettings& s, const NeighbourGraph* graph,
                   Report& report) {
    std::size_t flipped = 0;
    if (s.orientation == Orientation::Sensor) {
        const auto sensor = s.sensor ? s.sensor : cloud.sensorOrigin;
        if (!sensor) {
            throw InputError::ofSetting("orientation",
                                        "orienting toward the sensor needs its position (a sensor "
                                        "setting or a PCD VIEWPOINT)");
        }
        const Vec3d local{(*sensor)[0] - cloud.origin[0], (*sensor)[1] - cloud.origin[1],
                          (*sensor)[2] - cloud.origin[2]};
        for (std::size_t i = 0; i < cloud.size(); ++i) {
            Vec3f& n = cloud.normals[i];
            const Vec3f& p = cloud.positions[i];
            const double d =
                n[0] * (local[0] - p[0]) + n[1] * (local[1] - p[1]) + n[2] * (local[2] - p[2]);
            if (d < 0) {
                n = {-n[0], -n[1], -n[2]};
                ++flipped;
            }
        }
    } else if (s.orientation == Orientation::Up) {
        for (Vec3f& n : cloud.normals) {
            if (n[2] < 0) {
                n = {-n[0], -n[1], -n[2]};
                ++flipped;
            }
        }
    } else if (s.orientation == Orientation::Propagate) {
        NormalSettings ns;
        ns.neighbours = s.neighbours;
        ScopedStage stage(report, "propagate");
        flipped = graph ? propagateOrientation(cloud, *graph, ns) : propagateOrientation(cloud, ns);
    }
    // Splatting needs unit normals; files carry all sorts.
    std::size_t zero = 0;
    for (Vec3f& n : cloud.normals) {
        const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (len > 0 && std::isfinite(len)) {
            n = {n[0] / len, n[1] / len, n[2] / len};
        } else {
            ++zero;
        }
    }
    report.setCount("normals_flipped", static_cast<std::int64_t>(flipped));
    if (zero > 0) {
        report.warn(std::to_string(zero) +
                    " points have a zero or invalid normal and do not shape the surface");
    }
}

}  // namespace

void cleanCloud(PointCloud& cloud, const ReconstructSettings& s, Report& report) {
    if (s.outlierStd <= 0 && s.downsampleCellSize <= 0) return;
    ScopedStage stage(report, "cleanup");
    if (s.outlierStd > 0) {
        report.setCount("outliers_removed", static_cast<std::int64_t>(removeStatisticalOutliers(
                                                cloud, s.neighbours, s.outlierStd)));
    }
    if (s.downsampleCellSize > 0) {
        report.setCount("downsampled_away",
                        static_cast<std::int64_t>(voxelDownsample(cloud, s.downsampleCellSize)));
    }
    if (cloud.empty()) throw InputError("no points left after clean-up");
}

void orientCloud(PointCloud& cloud, const ReconstructSettings& s, Report& report,
                 double voxelSize) {
    Orientation how = s.orientation;
    NeighbourGraph graph;
    // Normals of which none is usable (all zero, NaN or infinite) are no normals: unless they
    // are to be kept, they are estimated as for a file without them.
    const auto usable = [](const Vec3f& n) {
        const float len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
        return len2 > 0 && std::isfinite(len2);
    };
    if (!cloud.normals.empty() && how != Orientation::Keep &&
        std::none_of(cloud.normals.begin(), cloud.normals.end(), usable)) {
        report.warn("the file's normals are all zero or invalid; estimating them instead");
        cloud.normals.clear();
    }
    if (cloud.normals.size() != cloud.size()) {
        if (how == Orientation::Keep) {
            throw InputError::ofSetting(
                "orientation",
                "keeping the file's normals: the points have no normals (nx ny nz) to keep");
        }
        NormalSettings ns;
        ns.neighbours = s.neighbours;
        const auto start = std::chrono::steady_clock::now();
        ns.wideRadius =
            detail::kNormalReachVoxels * (voxelSize > 0 ? voxelSize : estimateSpacing(cloud));
        const std::size_t degenerate = estimateNormals(cloud, ns, &graph);
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        report.addStage("normals", seconds);
        report.setCount("normals_degenerate", static_cast<std::int64_t>(degenerate));
        if (seconds > 0)
            report.setValue("normals_points_per_second",
                            static_cast<double>(cloud.size()) / seconds);
        if (how == Orientation::Auto) {
            how = s.sensor || cloud.sensorOrigin ? Orientation::Sensor : Orientation::Propagate;
        }
    }
    ReconstructSettings effective = s;
    effective.orientation = how;
    orientNormals(cloud, effective, graph.index.empty() ? nullptr : &graph, report);
}

}  // namespace vdbrecon
