// vdbrecon segment: the file pipeline around segmentPlanes().
#include <tbb/parallel_for.h>

#include <nlohmann/json.hpp>

#include "segment/SegmentReport.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/engine/Reconstruct.h"
#include "vdbrecon/mesh/Hull.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon {

namespace {

template <typename T>
void unpermute(std::vector<T>& values, const std::vector<std::uint32_t>& order) {
    if (values.empty()) return;
    std::vector<T> out(values.size());
    for (std::size_t i = 0; i < order.size(); ++i) out[order[i]] = values[i];
    values = std::move(out);
}

nlohmann::ordered_json worldRing(const PlaneFrame& frame, const std::vector<Point2>& ring) {
    nlohmann::ordered_json out = nlohmann::ordered_json::array();
    for (const Point2& p : ring) {
        const Vec3d w = frame.world(p);
        out.push_back({w[0], w[1], w[2]});
    }
    return out;
}

std::string clustersJson(const Segmentation& seg, const std::vector<PlanarOutline>& outlines,
                         bool polygons) {
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (std::size_t k = 0; k < seg.clusters.size(); ++k) {
        const PlaneCluster& c = seg.clusters[k];
        nlohmann::ordered_json j = {
            {"id", c.id},         {"normal", {c.normal[0], c.normal[1], c.normal[2]}},
            {"offset", c.offset}, {"centroid", {c.centroid[0], c.centroid[1], c.centroid[2]}},
            {"points", c.points}, {"rms", c.rms}};
        if (k < outlines.size()) {
            j["area"] = outlines[k].area;
            if (polygons) {
                j["polygons"] = nlohmann::ordered_json::array();
                for (const Polygon2& poly : outlines[k].polygons) {
                    nlohmann::ordered_json holes = nlohmann::ordered_json::array();
                    for (const auto& h : poly.holes)
                        holes.push_back(worldRing(outlines[k].frame, h));
                    j["polygons"].push_back(
                        {{"outer", worldRing(outlines[k].frame, poly.outer)}, {"holes", holes}});
                }
            }
        }
        list.push_back(std::move(j));
    }
    return list.dump();
}

}  // namespace

std::vector<PlanarOutline> outlineClusters(const PointCloud& cloud, const Segmentation& seg,
                                           double cellSize) {
    const std::vector<std::vector<std::uint32_t>> members = pointsByCluster(seg);
    OutlineSettings settings;
    settings.cellSize = cellSize;
    std::vector<PlanarOutline> out(seg.clusters.size());
    tbb::parallel_for(std::size_t(0), seg.clusters.size(), [&](std::size_t k) {
        std::vector<Vec3f> points(members[k].size());
        for (std::size_t e = 0; e < points.size(); ++e) points[e] = cloud.positions[members[k][e]];
        out[k] = outlinePlanarPoints(points, cloud.origin, seg.clusters[k].normal, settings);
    });
    return out;
}

void recordSegmentation(const Segmentation& seg, const SegmentSettings& settings, Report& report,
                        const std::vector<PlanarOutline>& outlines, bool polygons) {
    report.setCount("clusters", static_cast<std::int64_t>(seg.clusters.size()));
    report.setCount("unclustered", static_cast<std::int64_t>(seg.unclustered));
    report.setCount("segment_rounds", seg.rounds);
    report.setValue("spacing", seg.spacing);
    report.setValue("distance", seg.distance);
    report.setValue("tolerance", seg.tolerance);
    report.setValue("angle_degrees", settings.angleDegrees);
    report.setSection("clusters", clustersJson(seg, outlines, polygons));
}

void segmentToFiles(const std::filesystem::path& input, const ReconstructSettings& settings,
                    const SegmentOutputs& outputs, Report& report) {
    if (outputs.points.extension() != ".ply")
        throw InputError(outputs.points, "segment writes a .ply point file");
    if (!outputs.polygons.empty()) meshFormatFromPath(outputs.polygons);  // refuse before the work
    PointCloud cloud = readPointCloud(input, settings.read, report);
    if (cloud.empty()) throw InputError(input, "no points to segment");
    TriangleMesh polygonMesh;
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
            Segmentation seg;
            {
                ScopedStage stage(report, "segment");
                seg = segmentPlanes(cloud, settings.segmentation);
            }
            std::vector<PlanarOutline> outlines;
            {
                ScopedStage stage(report, "polygons");
                const double cell = outputs.cellSize > 0 ? outputs.cellSize : 2.0 * seg.spacing;
                report.setValue("polygon_cell", cell);
                outlines = outlineClusters(cloud, seg, cell);
                for (std::size_t k = 0; k < outlines.size(); ++k)
                    polygonMesh.append(outlines[k].mesh, seg.clusters[k].id);
            }
            recordSegmentation(seg, settings.segmentation, report, outlines,
                               !outputs.polygons.empty());
            cloud.labels = std::move(seg.labels);
        } catch (const InputError& e) {
            throw InputError(input, e);
        }
        // Back to the file's order.
        cloud.forEachArray([&](auto& values) { unpermute(values, order); });
    });
    report.setCount("points", static_cast<std::int64_t>(cloud.size()));
    ScopedStage stage(report, "write");
    writePointCloudPly(cloud, outputs.points);
    if (!outputs.polygons.empty()) writeMesh(polygonMesh, outputs.polygons);
}

void hullToFiles(const std::filesystem::path& input, const ReconstructSettings& settings,
                 HullKind kind, const std::filesystem::path& output, double cellSize,
                 Report& report) {
    meshFormatFromPath(output);  // refuse before the work
    PointCloud cloud = readPointCloud(input, settings.read, report);
    if (cloud.empty()) throw InputError(input, "no points");
    TriangleMesh mesh;
    detail::runWithThreads(settings.threads, [&] {
        try {
            if (kind == HullKind::Convex) {
                ScopedStage stage(report, "hull");
                mesh = convexHull(cloud.positions, cloud.origin);
                report.setCount("hull_vertices", static_cast<std::int64_t>(mesh.vertexCount()));
                report.setValue("volume", enclosedVolume(mesh));
                report.setValue("area", checkMesh(mesh).area);
                return;
            }
            {
                ScopedStage stage(report, "sort");
                sortSpatially(cloud);
            }
            {
                ScopedStage stage(report, "orient");
                orientCloud(cloud, settings, report);
            }
            Segmentation seg;
            {
                ScopedStage stage(report, "segment");
                seg = segmentPlanes(cloud, settings.segmentation);
            }
            if (seg.clusters.empty()) throw InputError("no planar cluster to outline");
            ScopedStage stage(report, "polygons");
            const double cell = cellSize > 0 ? cellSize : 2.0 * seg.spacing;
            report.setValue("polygon_cell", cell);
            const std::vector<PlanarOutline> outlines = outlineClusters(cloud, seg, cell);
            for (std::size_t k = 0; k < outlines.size(); ++k)
                mesh.append(outlines[k].mesh, seg.clusters[k].id);
            recordSegmentation(seg, settings.segmentation, report, outlines, true);
        } catch (const InputError& e) {
            throw InputError(input, e);
        }
    });
    report.setCount("points", static_cast<std::int64_t>(cloud.size()));
    report.setCount("triangles", static_cast<std::int64_t>(mesh.triangleCount()));
    ScopedStage stage(report, "write");
    writeMesh(mesh, output);
}

}  // namespace vdbrecon
