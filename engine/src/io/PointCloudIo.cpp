#include "vdbrecon/engine/PointCloudIo.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/LocalFrame.h"

namespace vdbrecon {

namespace {
// 64 Ki points per batch: ~2 MB of doubles and attributes, well inside cache-friendly sizes
// and large enough that per-batch overhead is invisible.
constexpr std::size_t kBatchPoints = 1 << 16;
}  // namespace

PointCloud readPointCloud(const std::filesystem::path& path, const ReadOptions& options,
                          Report& report) {
    ScopedStage stage(report, "read");
    auto reader = openPointReader(path, options);
    const PointFileInfo& info = reader->info();
    PointCloud cloud;
    PointBatch batch;
    bool first = true;
    while (reader->read(batch, kBatchPoints) > 0) {
        if (first) {
            cloud.origin = cloudOrigin(info, batch.positions.front());
            // Every format spends at least 3 bytes per point, which bounds what a (possibly
            // lying) header can make us reserve.
            if (info.declaredPoints) {
                cloud.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(
                                  *info.declaredPoints, std::filesystem::file_size(path) / 3)),
                              batch);
            }
            first = false;
        }
        cloud.append(batch);
    }
    cloud.sensorOrigin = info.sensorOrigin;
    report.setText("input", path.string());
    report.setText("input_format", pointFormatName(info.format));
    report.setCount("points_read", static_cast<std::int64_t>(cloud.size()));
    report.setCount("bytes_per_point", static_cast<std::int64_t>(cloud.bytesPerPoint()));
    report.setCount("points_skipped_invalid", static_cast<std::int64_t>(reader->skippedInvalid()));
    report.setCount("points_skipped_no_return",
                    static_cast<std::int64_t>(reader->skippedNoReturn()));
    if (options.box) {
        report.setCount("points_outside_box", static_cast<std::int64_t>(reader->skippedOutside()));
    }
    if (reader->skippedInvalid() > 0) {
        report.warn(std::to_string(reader->skippedInvalid()) +
                    " points with non-finite coordinates were dropped");
    }
    const double reach = cloud.maxLocalMagnitude();
    if (!std::isfinite(reach)) {
        // Finite coordinates (1e300) whose offsets from the origin overflow a float: every
        // later step would compute with infinities.
        throw InputError(path,
                         "coordinates lie too far apart for the local frame's float "
                         "offsets (beyond 3.4e38 units); the file holds values of "
                         "another scale");
    }
    warnBeyondFloatRange(report, reach);
    return cloud;
}

Vec3d cloudOrigin(const PointFileInfo& info, const Vec3d& first) {
    return chooseOrigin(info.originHint.value_or(first));
}

void warnBeyondFloatRange(Report& report, double extent) {
    if (extent < kFloatSafeMagnitude) return;
    char msg[240];
    std::snprintf(
        msg, sizeof(msg),
        "points reach %.0f units from the local origin; beyond %.0f float offsets lose millimetre "
        "precision (tiles share that frame; give the file an origin, e.g. a PLY comment "
        "offset_xyz)",
        extent, kFloatSafeMagnitude);
    report.warn(msg);
}

void writePointCloudPly(const PointCloud& cloud, const std::filesystem::path& path) {
    if (!cloud.consistent()) throw InputError(path, "refusing to write an inconsistent cloud");
    const bool useDouble = !isZeroOrigin(cloud.origin);
    std::string header =
        "ply\nformat binary_little_endian 1.0\ncomment vdbrecon " VDBRECON_VERSION "\n";
    if (!cloud.empty()) {
        // The bounds, as the PLY reader takes them back (declaredBounds).
        const BBoxd box = cloud.bounds();
        char text[200];
        std::snprintf(text, sizeof text, "comment bounds %.17g %.17g %.17g %.17g %.17g %.17g\n",
                      box.min[0], box.min[1], box.min[2], box.max[0], box.max[1], box.max[2]);
        header += text;
    }
    header += "element vertex " + std::to_string(cloud.size()) + "\n";
    const std::string coord = useDouble ? "double" : "float";
    header += "property " + coord + " x\nproperty " + coord + " y\nproperty " + coord + " z\n";
    const bool n = !cloud.normals.empty(), c = !cloud.colors.empty();
    const bool in = !cloud.intensities.empty(), cl = !cloud.classifications.empty();
    const bool lb = !cloud.labels.empty();
    if (n) header += "property float nx\nproperty float ny\nproperty float nz\n";
    if (c) header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    if (in) header += "property ushort intensity\n";
    if (cl) header += "property uchar classification\n";
    if (lb) header += "property int segment\n";
    header += "end_header\n";

    AtomicFile file(path);
    std::ostream& out = file.stream();
    out << header;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        if (useDouble) {
            for (double v : cloud.world(i)) writeLittle(out, v);
        } else {
            for (float v : cloud.positions[i]) writeLittle(out, v);
        }
        if (n) {
            for (float v : cloud.normals[i]) writeLittle(out, v);
        }
        if (c) out.write(reinterpret_cast<const char*>(cloud.colors[i].data()), 3);
        if (in) writeLittle(out, cloud.intensities[i]);
        if (cl) writeLittle(out, cloud.classifications[i]);
        if (lb) writeLittle(out, cloud.labels[i]);
    }
    file.commit();
}

}  // namespace vdbrecon
