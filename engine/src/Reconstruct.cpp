#include "vdbrecon/engine/ReconstructVolume.h"

#include <chrono>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <thread>

#include "SegmentReport.h"
#include "VolumeGrids.h"
#include "Spacing.h"
#include "Threads.h"
#include "vdbrecon/engine/Cleanup.h"
#include "vdbrecon/engine/Normals.h"
#include "vdbrecon/engine/Preview.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/mesh/MarchingCubes.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/VdbIo.h"
#include "vdbrecon/volume/Error.h"
#include "vdbrecon/volume/LevelSetOps.h"
#include "vdbrecon/volume/Splat.h"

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

namespace {

// Flips normals per settings.orientation (Keep and Auto leave them) and normalizes them.
// Propagation uses @p graph when given (the lists normal estimation found), else its own.
void orientNormals(PointCloud& cloud, const ReconstructSettings& s, const NeighbourGraph* graph, Report& report) {
    std::size_t flipped = 0;
    if (s.orientation == Orientation::Sensor) {
        const auto sensor = s.sensor ? s.sensor : cloud.sensorOrigin;
        if (!sensor) throw InputError("--orient sensor needs a sensor position (sensor:x,y,z or a PCD VIEWPOINT)");
        const Vec3d local{(*sensor)[0] - cloud.origin[0], (*sensor)[1] - cloud.origin[1],
                          (*sensor)[2] - cloud.origin[2]};
        for (std::size_t i = 0; i < cloud.size(); ++i) {
            Vec3f& n = cloud.normals[i];
            const Vec3f& p = cloud.positions[i];
            const double d = n[0] * (local[0] - p[0]) + n[1] * (local[1] - p[1]) + n[2] * (local[2] - p[2]);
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
        report.warn(std::to_string(zero) + " points have a zero or invalid normal and do not shape the surface");
    }
}

}  // namespace

void cleanCloud(PointCloud& cloud, const ReconstructSettings& s, Report& report) {
    if (s.outlierStd <= 0 && s.downsampleVoxel <= 0) return;
    ScopedStage stage(report, "cleanup");
    if (s.outlierStd > 0) {
        report.setCount("outliers_removed",
                        static_cast<std::int64_t>(removeStatisticalOutliers(cloud, s.neighbours, s.outlierStd)));
    }
    if (s.downsampleVoxel > 0) {
        report.setCount("downsampled_away", static_cast<std::int64_t>(voxelDownsample(cloud, s.downsampleVoxel)));
    }
    if (cloud.empty()) throw InputError("no points left after clean-up");
}

void orientCloud(PointCloud& cloud, const ReconstructSettings& s, Report& report) {
    Orientation how = s.orientation;
    NeighbourGraph graph;
    if (cloud.normals.size() != cloud.size()) {
        if (how == Orientation::Keep) {
            throw InputError("--orient keep: the points have no normals (nx ny nz) to keep");
        }
        NormalSettings ns;
        ns.neighbours = s.neighbours;
        const auto start = std::chrono::steady_clock::now();
        graph = findNeighbours(cloud, ns.neighbours);
        const std::size_t degenerate = estimateNormals(cloud, graph, ns);
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        report.addStage("normals", seconds);
        report.setCount("normals_degenerate", static_cast<std::int64_t>(degenerate));
        if (seconds > 0) report.setValue("normals_points_per_second", static_cast<double>(cloud.size()) / seconds);
        if (how == Orientation::Auto) {
            how = s.sensor || cloud.sensorOrigin ? Orientation::Sensor : Orientation::Propagate;
        }
    }
    ReconstructSettings effective = s;
    effective.orientation = how;
    orientNormals(cloud, effective, graph.index.empty() ? nullptr : &graph, report);
}

namespace {

// The points given by index, positions and normals only.
PointCloud pointsOf(const PointCloud& cloud, const std::vector<std::uint32_t>& points) {
    PointCloud part;
    part.origin = cloud.origin;
    part.positions.reserve(points.size());
    part.normals.reserve(points.size());
    for (const std::uint32_t i : points) {
        part.positions.push_back(cloud.positions[i]);
        part.normals.push_back(cloud.normals[i]);
    }
    return part;
}

// --segment: one grid per planar cluster (named segment_NNNN, with its plane as metadata)
// and one for the rest (residual), each meshed on the shared lattice; the mesh's triangles
// carry their cluster id (-1 for the residual).
void reconstructSegments(const PointCloud& cloud, const ReconstructSettings& s, const SplatSettings& splat,
                         Reconstruction& r, Report& report) {
    Segmentation seg;
    {
        ScopedStage stage(report, "segment");
        seg = segmentPlanes(cloud, s.segmentation);
    }
    recordSegmentation(seg, s.segmentation, report);
    ScopedStage stage(report, "splat_and_extract");
    const std::vector<std::vector<std::uint32_t>> members = pointsByCluster(seg);
    auto addPart = [&](std::int32_t id, const PlaneCluster* plane, const std::vector<std::uint32_t>& points) {
        const PointCloud part = pointsOf(cloud, points);
        if (part.empty()) return;
        openvdb::FloatGrid::Ptr grid = splatPoints(part.positions, part.normals, part.origin, splat);
        char name[32];
        std::snprintf(name, sizeof name, "segment_%04d", id);
        grid->setName(plane ? name : "residual");
        grid->insertMeta("segment_id", openvdb::Int32Metadata(id));
        grid->insertMeta("point_count", openvdb::Int64Metadata(static_cast<std::int64_t>(part.size())));
        if (plane) {
            grid->insertMeta("plane_normal", openvdb::Vec3DMetadata({plane->normal[0], plane->normal[1], plane->normal[2]}));
            grid->insertMeta("plane_offset", openvdb::DoubleMetadata(plane->offset));
            grid->insertMeta("plane_rms", openvdb::DoubleMetadata(plane->rms));
        }
        r.mesh.append(extractSurface(*grid), id);
        r.grids.push_back(grid);
    };
    for (std::size_t k = 0; k < seg.clusters.size(); ++k) addPart(seg.clusters[k].id, &seg.clusters[k], members[k]);
    addPart(-1, nullptr, members.back());
}

}  // namespace

namespace {

// reconstructCloud(); with @p file (not with s.segment), the mesh goes to the file as it is
// made and the Reconstruction holds none.
Reconstruction reconstructInto(PointCloud cloud, const ReconstructSettings& s, Report& report, PlyMeshFile* file) {
    if (cloud.empty()) throw InputError("no points to reconstruct");
    if (s.method == SplatMethod::Spheres && (s.fillHolesVoxels > 0 || s.segment)) {
        throw InputError(std::string(s.segment ? "--segment" : "--fill-holes") +
                         " needs the oriented method (the sphere union has no tangent planes)");
    }
    if (s.segment && s.smoothSteps > 0) throw InputError("--smooth does not apply per segment; drop one of them");
    Reconstruction r;
    // Every parallel pass below runs in one arena sized by --threads.
    detail::runWithThreads(s.threads, [&] {
        // The stages that visit neighbours (clean-up, normal estimation, propagation,
        // segmentation) run faster on points in spatial order, and break their ties in it. The
        // splat sorts for itself, and its grid does not depend on the order: with normals to
        // keep or flip one by one, nothing else needs the sort.
        const bool neighbours = s.method != SplatMethod::Oriented || s.segment || s.outlierStd > 0 ||
                                s.downsampleVoxel > 0 || cloud.normals.size() != cloud.size() ||
                                s.orientation == Orientation::Propagate;
        if (neighbours) {
            ScopedStage stage(report, "sort");
            sortSpatially(cloud);
        }
        cleanCloud(cloud, s, report);
        if (s.method == SplatMethod::Oriented) {
            ScopedStage stage(report, "orient");
            orientCloud(cloud, s, report);
        }
        r.voxelSize = s.voxelSize > 0 ? s.voxelSize : estimateSpacing(cloud);
        if (!(r.voxelSize > 0)) throw InputError("cannot derive a voxel size (all points coincide); pass --voxel");
        report.setValue("voxel_size", r.voxelSize);
        report.setValue("band_voxels", s.bandVoxels);
        SplatSettings splat;
        splat.voxelSize = r.voxelSize;
        splat.bandVoxels = s.bandVoxels;
        splat.radiusVoxels = s.radiusVoxels;
        splat.fillHolesVoxels = s.fillHolesVoxels;
        if (s.fillHolesVoxels > 0) report.setValue("fill_holes_voxels", s.fillHolesVoxels);
        report.setCount("points", static_cast<std::int64_t>(cloud.size()));
        if (s.segment) {
            reconstructSegments(cloud, s, splat, r, report);
            return;
        }
        {
            ScopedStage stage(report, "splat");
            if (s.method == SplatMethod::Oriented) {
                // The points are done with once the splat has its copy: their memory goes
                // before the leaves arrive.
                r.grid = splatPoints(std::move(cloud.positions), std::move(cloud.normals), cloud.origin, splat);
            } else {
                // Sphere radius: --radius, else 1.5 voxels, OpenVDB's smallest (with points
                // about a voxel apart the spheres overlap along the surface).
                const double radius = std::max(1.5, s.radiusVoxels);
                r.grid = splatSpheres(cloud.positions, cloud.origin, r.voxelSize, radius, s.bandVoxels);
            }
        }
        r.grids = {r.grid};
        // The mesh in the cloud's frame, as tiles of the same cloud make it (Tiles.h).
        MarchingCubesSettings meshSettings;
        meshSettings.origin = cloud.origin;
        // The points are done with: their memory goes before the mesh's arrives.
        cloud = PointCloud{};
        if (s.smoothSteps > 0) {
            ScopedStage stage(report, "smooth");
            smoothLevelSet(*r.grid, s.smoothSteps);
        }
        ScopedStage stage(report, "extract");
        if (file) {
            extractSurface(*r.grid, *file, meshSettings);
        } else {
            r.mesh = extractSurface(*r.grid, meshSettings);
        }
    });
    std::int64_t active = 0, leaves = 0;
    for (const auto& g : r.grids) {
        active += static_cast<std::int64_t>(g->activeVoxelCount());
        leaves += static_cast<std::int64_t>(g->tree().leafCount());
    }
    report.setCount("grids", static_cast<std::int64_t>(r.grids.size()));
    report.setCount("active_voxels", active);
    report.setCount("leaf_nodes", leaves);
    report.setCount("vertices", static_cast<std::int64_t>(file ? file->vertexCount() : r.mesh.vertexCount()));
    report.setCount("triangles", static_cast<std::int64_t>(file ? file->triangleCount() : r.mesh.triangleCount()));
    return r;
}

}  // namespace

Reconstruction reconstructCloud(PointCloud cloud, const ReconstructSettings& settings, Report& report) {
    return reconstructInto(std::move(cloud), settings, report, nullptr);
}

TriangleMesh reconstructMesh(PointCloud cloud, const ReconstructSettings& settings, Report& report) {
    return reconstructCloud(std::move(cloud), settings, report).mesh;
}

void reconstructToFiles(const std::filesystem::path& input, const ReconstructSettings& settings,
                        const ReconstructOutputs& outputs, Report& report) {
    if (!outputs.mesh.empty()) meshFormatFromPath(outputs.mesh);  // refuse before the work
    const std::string previewExt = outputs.preview.extension().string();
    if (!outputs.preview.empty() && previewExt != ".png" && previewExt != ".exr") {
        throw InputError(outputs.preview, "pictures are written as .png or .exr");
    }
    // A PLY mesh of one grid goes to its file while marching cubes makes it: the mesh is never
    // held (about 48 bytes per vertex), and its records are encoded by the extraction's
    // workers. On the 10 M-point city this took the peak RSS from 1.30 to 0.97 GB, and
    // extraction plus writing from 2.1 to 1.8 s (medians of four alternated runs; with the
    // file's blocks reserved up front, PlyMeshFile then took writing from 0.4 to 0.05 s).
    std::optional<PlyMeshFile> streamed;
    if (!outputs.mesh.empty() && meshFormatFromPath(outputs.mesh) == MeshFormat::Ply && !settings.segment) {
        streamed.emplace(outputs.mesh);
    }
    PointCloud cloud = readPointCloud(input, settings.read, report);
    if (cloud.empty()) throw InputError(input, "no points to reconstruct");
    Reconstruction r;
    try {
        r = reconstructInto(std::move(cloud), settings, report, streamed ? &*streamed : nullptr);
    } catch (const InputError& e) {
        throw InputError(input, e.what());
    }
    // Its preview is ray-cast from the level set, which is the same surface (Render.h).
    if (streamed && !outputs.preview.empty() && r.grid) {
        ScopedStage stage(report, "preview");
        detail::runWithThreads(settings.threads, [&] { writeLevelSetPreview(r.grids, outputs.preview); });
    }
    // With no .vdb to write, the grids are freed while the mesh is written, which is serial:
    // freeing the 265 k leaves of the 10 M-point city takes about 0.1 s of CPU time. (In an
    // arena of --threads too: OpenVDB frees a tree's nodes in parallel.)
    std::jthread release;
    if (outputs.vdb.empty()) {
        release = std::jthread([threads = settings.threads, grid = std::move(r.grid), grids = std::move(r.grids)]() mutable {
            detail::runWithThreads(threads, [&] {
                grid.reset();
                grids.clear();
            });
        });
    }
    ScopedStage stage(report, "write");
    // The writers encode in parallel too: in the arena of --threads.
    detail::runWithThreads(settings.threads, [&] {
        if (streamed) {
            streamed->commit();
        } else {
            if (!outputs.mesh.empty()) writeMesh(r.mesh, outputs.mesh);
            if (!outputs.preview.empty() && r.mesh.triangleCount() > 0) writePreview(r.mesh, outputs.preview);
        }
        if (!outputs.vdb.empty()) writeReconstructionVdb(r.grids, input, r.voxelSize, settings, outputs, outputs.vdb);
    });
}

void writeReconstructionVdb(const std::vector<openvdb::FloatGrid::Ptr>& grids, const std::filesystem::path& input,
                            double voxelSize, const ReconstructSettings& settings, const ReconstructOutputs& outputs,
                            const std::filesystem::path& path) {
    openvdb::GridCPtrVec out;
    for (const auto& g : grids) {
        // Shallow copies (the trees are shared) that carry the run's metadata.
        openvdb::GridBase::Ptr copy = g->copyGrid();
        copy->insertMeta("creator", openvdb::StringMetadata("vdbrecon " VDBRECON_VERSION));
        copy->insertMeta("source_file", openvdb::StringMetadata(input.filename().string()));
        copy->insertMeta("voxel_size", openvdb::DoubleMetadata(voxelSize));
        copy->insertMeta("band_width_voxels", openvdb::DoubleMetadata(settings.bandVoxels));
        if (outputs.vdbLocal) {
            // The lattice at the local origin; the offset to true coordinates as metadata.
            const openvdb::Vec3d offset = g->transform().indexToWorld(openvdb::Vec3d(0.0));
            copy->setTransform(openvdb::math::Transform::createLinearTransform(voxelSize));
            copy->insertMeta("world_offset", openvdb::Vec3DMetadata(offset));
        }
        out.push_back(copy);
    }
    writeVdbFile(out, path, {outputs.vdbCompression, outputs.vdbHalf});
}

}  // namespace vdbrecon
