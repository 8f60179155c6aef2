// vdbrecon segment: the file pipeline around segmentPlanes().
#include <nlohmann/json.hpp>

#include "SegmentReport.h"
#include "Threads.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/engine/Reconstruct.h"
#include "vdbrecon/volume/Error.h"

namespace vdbrecon {

namespace {

template <typename T>
void unpermute(std::vector<T>& values, const std::vector<std::uint32_t>& order) {
    if (values.empty()) return;
    std::vector<T> out(values.size());
    for (std::size_t i = 0; i < order.size(); ++i) out[order[i]] = values[i];
    values = std::move(out);
}

std::string clustersJson(const Segmentation& seg) {
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const PlaneCluster& c : seg.clusters) {
        list.push_back({{"id", c.id},
                        {"normal", {c.normal[0], c.normal[1], c.normal[2]}},
                        {"offset", c.offset},
                        {"centroid", {c.centroid[0], c.centroid[1], c.centroid[2]}},
                        {"points", c.points},
                        {"rms", c.rms}});
    }
    return list.dump();
}

}  // namespace

void recordSegmentation(const Segmentation& seg, const SegmentSettings& settings, Report& report) {
    report.setCount("clusters", static_cast<std::int64_t>(seg.clusters.size()));
    report.setCount("unclustered", static_cast<std::int64_t>(seg.unclustered));
    report.setCount("segment_rounds", seg.rounds);
    report.setValue("spacing", seg.spacing);
    report.setValue("distance", seg.distance);
    report.setValue("tolerance", seg.tolerance);
    report.setValue("angle_degrees", settings.angleDegrees);
    report.setSection("clusters", clustersJson(seg));
}

void segmentToFiles(const std::filesystem::path& input, const ReconstructSettings& settings,
                    const std::filesystem::path& output, Report& report) {
    if (output.extension() != ".ply") throw InputError(output, "segment writes a .ply point file");
    PointCloud cloud = readPointCloud(input, settings.read, report);
    if (cloud.empty()) throw InputError(input, "no points to segment");
    detail::runWithThreads(settings.threads, [&] {
        std::vector<std::uint32_t> order;
        {
            ScopedStage stage(report, "sort");
            order = sortSpatially(cloud);
        }
        try {
            {
                ScopedStage stage(report, "orient");
                orientCloud(cloud, settings, report);
            }
            ScopedStage stage(report, "segment");
            Segmentation seg = segmentPlanes(cloud, settings.segmentation);
            recordSegmentation(seg, settings.segmentation, report);
            cloud.labels = std::move(seg.labels);
        } catch (const InputError& e) {
            throw InputError(input, e.what());
        }
        // Back to the file's order.
        unpermute(cloud.positions, order);
        unpermute(cloud.normals, order);
        unpermute(cloud.colors, order);
        unpermute(cloud.intensities, order);
        unpermute(cloud.classifications, order);
        unpermute(cloud.labels, order);
    });
    report.setCount("points", static_cast<std::int64_t>(cloud.size()));
    ScopedStage stage(report, "write");
    writePointCloudPly(cloud, output);
}

}  // namespace vdbrecon
