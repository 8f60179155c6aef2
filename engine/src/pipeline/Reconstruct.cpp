// `vdbrecon reconstruct` from top to bottom: the entry point picks an untiled or a tiled run;
// an untiled run reads the cloud, sorts and cleans it, derives the voxel size and runs the
// core (reconstructSurface: orient, splat, extract), then writes the outputs. Each tile of a
// tiled run (tiles/) runs the same core on its own points.
#include "vdbrecon/engine/ReconstructVolume.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <thread>

#include "pipeline/Settings.h"
#include "pipeline/Surface.h"
#include "pipeline/VolumeGrids.h"
#include "segment/SegmentReport.h"
#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Memory.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/engine/Preview.h"
#include "vdbrecon/engine/Tiles.h"
#include "vdbrecon/mesh/MarchingCubes.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/mesh/Simplify.h"
#include "vdbrecon/volume/LevelSetOps.h"
#include "vdbrecon/volume/Splat.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

namespace {

ReconstructRun reconstructUntiled(const std::filesystem::path& input, const ReconstructSettings& s,
                                  const ReconstructOutputs& outputs, Report& report,
                                  std::uint64_t memoryLimit);

// Refuses tile settings in a run without tiles, naming the first one set.
void refuseTileSettings(const std::filesystem::path& input, const TileSettings& tiles) {
    const char* set = tiles.resume       ? "resume"
                      : tiles.splitTiles ? "splitTiles"
                      : tiles.maxTiles   ? "maxTiles"
                                         : nullptr;
    if (set) {
        throw InputError::ofSetting(
            set, input, "resuming, split tiles and a tile limit need a tiled run (a tile size)");
    }
}

}  // namespace

ReconstructRun reconstructToFiles(const std::filesystem::path& input, const ReconstructSettings& s,
                                  const ReconstructOutputs& outputs, Report& report,
                                  const TileSettings& tiles) {
    for (const auto* out : {&outputs.mesh, &outputs.vdb, &outputs.preview})
        refuseOverwritingInput(input, *out);
    const TileGrid grid = chooseTileGrid(input, s, tiles, report);
    if (grid.tileSize > 0) {
        ReconstructOutputs tiled = outputs;
        tiled.preview.clear();  // the merged mesh is never held
        ReconstructRun run;
        run.tileSize = grid.tileSize;
        run.complete = reconstructTiles(input, s, grid, tiles, tiled, report);
        run.reports = mpiRank() == 0;
        return run;
    }
    // Untiled work is one process's: MPI's other ranks have nothing to do.
    if (mpiRank() != 0) return {true, 0.0, false};
    refuseTileSettings(input, tiles);
    return reconstructUntiled(
        input, s, outputs, report,
        tiles.memoryLimit > 0 ? tiles.memoryLimit : physicalMemoryBytes() / 2);
}

namespace detail {

Surface reconstructSurface(PointCloud&& cloud, const ReconstructSettings& s, double voxelSize,
                           const SurfaceTarget& target, Report& report) {
    if (s.method == SplatMethod::Oriented) {
        ScopedStage stage(report, "orient");
        orientCloud(cloud, s, report, voxelSize);
    }
    Surface out;
    const SplatSettings splat = splatSettingsOf(s, voxelSize);
    {
        ScopedStage stage(report, "splat");
        if (s.method == SplatMethod::Oriented) {
            // The points are done with once the splat has its copy: their memory goes
            // before the leaves arrive.
            out.grid = splatPoints(std::move(cloud.positions), std::move(cloud.normals),
                                   cloud.origin, splat);
        } else {
            out.grid = splatSpheres(cloud.positions, cloud.origin, voxelSize, sphereRadiusVoxels(s),
                                    s.bandVoxels);
        }
    }
    // The mesh in the cloud's frame, which every tile of the same cloud shares.
    MarchingCubesSettings mc;
    mc.origin = cloud.origin;
    mc.vertices = s.vertices;
    mc.topology = s.topology;
    cloud = PointCloud{};  // its memory goes before the mesh's arrives
    if (s.smoothSteps > 0) {
        ScopedStage stage(report, "smooth");
        smoothLevelSet(*out.grid, s.smoothSteps);
    }
    ScopedStage stage(report, "extract");
    if (target.cubes) {
        BoxMesh part = extractSurfaceInBox(*out.grid, *target.cubes, mc);
        out.mesh = std::move(part.mesh);
        out.border = std::move(part.border);
    } else if (target.sink) {
        extractSurface(*out.grid, *target.sink, mc);
    } else {
        out.mesh = extractSurface(*out.grid, mc);
    }
    return out;
}

}  // namespace detail

namespace {

// The voxel against what an OpenVDB grid can hold: coordinates of the lattice within 2^30
// voxels (the index is a 32-bit integer, and tiles and bands reach beyond the data), and a
// voxel above 1e-5 world units (OpenVDB's transforms refuse a scale whose cube is 1e-15).
void checkLattice(const PointCloud& cloud, double voxel) {
    double extent = 0.0;
    if (!cloud.empty()) {
        const auto [lo, hi] = detail::localBounds(cloud);
        for (int a = 0; a < 3; ++a) extent = std::max(extent, double(hi[a]) - double(lo[a]));
    }
    if (extent / voxel > double(1u << 30)) {
        char msg[300];
        std::snprintf(msg, sizeof msg,
                      "a voxel of %g makes the grid %.3g voxels across, beyond the 2^30 an "
                      "OpenVDB index holds here; give a coarser --voxel",
                      voxel, extent / voxel);
        throw ResourceError(msg);
    }
    if (!(voxel > 1e-5)) {
        throw InputError::ofSetting("voxelSize",
                                    "voxels of 1e-5 world units or less are "
                                    "below what OpenVDB's transforms accept; "
                                    "scale the data or give a coarser voxel");
    }
}

// Settings that do not go together, refused before any work.
void checkSettings(const ReconstructSettings& s) {
    if (s.method == SplatMethod::Spheres && (s.fillHolesVoxels > 0 || s.segment)) {
        throw InputError::ofSetting(s.segment ? "segment" : "fillHolesVoxels",
                                    std::string(s.segment ? "segmentation" : "hole filling") +
                                        " needs the oriented splat method (the sphere union has "
                                        "no tangent planes)");
    }
    if (s.segment && s.smoothSteps > 0) {
        throw InputError::ofSetting("smoothSteps",
                                    "smoothing does not apply per segment; drop one of them");
    }
}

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

// Segmentation: one grid per planar cluster (named segment_NNNN, with its plane as metadata)
// and one for the rest (residual), each meshed on the shared lattice; the mesh's triangles
// carry their cluster id (-1 for the residual). Each part's mesh keeps its own frame (its
// first leaf's) until it is appended.
void reconstructSegments(PointCloud&& cloud, const ReconstructSettings& s, double voxelSize,
                         Reconstruction& r, Report& report) {
    {
        ScopedStage stage(report, "orient");
        orientCloud(cloud, s, report, voxelSize);
    }
    Segmentation seg;
    {
        ScopedStage stage(report, "segment");
        seg = segmentPlanes(cloud, s.segmentation);
    }
    recordSegmentation(seg, s.segmentation, report);
    ScopedStage stage(report, "splat_and_extract");
    const std::vector<std::vector<std::uint32_t>> members = pointsByCluster(seg);
    const SplatSettings splat = detail::splatSettingsOf(s, voxelSize);
    // Each cluster's mesh closes its own gaps: the clusters' meshes are separate pieces.
    const GapSettings gaps = detail::gapSettingsOf(s, voxelSize);
    GapStats closed;
    auto addPart = [&](std::int32_t id, const PlaneCluster* plane,
                       const std::vector<std::uint32_t>& points) {
        const PointCloud part = pointsOf(cloud, points);
        if (part.empty()) return;
        openvdb::FloatGrid::Ptr grid =
            splatPoints(part.positions, part.normals, part.origin, splat);
        char name[32];
        std::snprintf(name, sizeof name, "segment_%04d", id);
        grid->setName(plane ? name : "residual");
        grid->insertMeta("segment_id", openvdb::Int32Metadata(id));
        grid->insertMeta("point_count",
                         openvdb::Int64Metadata(static_cast<std::int64_t>(part.size())));
        if (plane) {
            grid->insertMeta(
                "plane_normal",
                openvdb::Vec3DMetadata({plane->normal[0], plane->normal[1], plane->normal[2]}));
            grid->insertMeta("plane_offset", openvdb::DoubleMetadata(plane->offset));
            grid->insertMeta("plane_rms", openvdb::DoubleMetadata(plane->rms));
        }
        MarchingCubesSettings mc;
        mc.vertices = s.vertices;
        mc.topology = s.topology;
        TriangleMesh mesh = extractSurface(*grid, mc);
        if (s.closeGaps) closed += closeGaps(mesh, gaps);
        r.mesh.append(mesh, id);
        r.grids.push_back(grid);
    };
    for (std::size_t k = 0; k < seg.clusters.size(); ++k)
        addPart(seg.clusters[k].id, &seg.clusters[k], members[k]);
    addPart(-1, nullptr, members.back());
    if (s.closeGaps) detail::reportGaps(closed, report);
}

// The whole cloud at once: reconstructCloud(); with @p file (not with s.segment), the mesh
// goes to the file as it is made and the Reconstruction holds none.
Reconstruction reconstructWhole(PointCloud cloud, const ReconstructSettings& s, Report& report,
                                PlyMeshFile* file) {
    if (cloud.empty()) throw InputError("no points to reconstruct");
    checkSettings(s);
    Reconstruction r;
    // Every parallel pass below runs in one arena sized by s.threads.
    detail::runWithThreads(s.threads, [&] {
        // The stages that visit neighbours (clean-up, normal estimation, propagation,
        // segmentation) run faster on points in spatial order, and break their ties in it. The
        // splat sorts for itself, and its grid does not depend on the order: with normals to
        // keep or flip one by one, nothing else needs the sort.
        const bool neighbours = s.method != SplatMethod::Oriented || s.segment ||
                                s.outlierStd > 0 || s.downsampleCellSize > 0 ||
                                cloud.normals.size() != cloud.size() ||
                                s.orientation == Orientation::Propagate;
        if (neighbours) {
            ScopedStage stage(report, "sort");
            sortSpatially(cloud);
        }
        cleanCloud(cloud, s, report);
        r.voxelSize = detail::deriveVoxelSize(s, [&] { return estimateSpacing(cloud); });
        checkLattice(cloud, r.voxelSize);
        report.setValue("voxel_size", r.voxelSize);
        report.setValue("band_voxels", s.bandVoxels);
        report.setValue("core_voxels", s.coreVoxels);
        report.setValue("stretch", s.stretch);
        report.setText("vertices", placementName(s.vertices));
        report.setText("topology", topologyName(s.topology));
        if (s.fillHolesVoxels > 0) report.setValue("fill_holes_voxels", s.fillHolesVoxels);
        report.setCount("points", static_cast<std::int64_t>(cloud.size()));
        if (s.segment) {
            reconstructSegments(std::move(cloud), s, r.voxelSize, r, report);
        } else {
            detail::SurfaceTarget target;
            target.sink = file;
            detail::Surface surface =
                detail::reconstructSurface(std::move(cloud), s, r.voxelSize, target, report);
            r.grid = std::move(surface.grid);
            r.mesh = std::move(surface.mesh);
            r.grids = {r.grid};
            if (s.closeGaps && !file) {
                ScopedStage stage(report, "close_gaps");
                detail::reportGaps(closeGaps(r.mesh, detail::gapSettingsOf(s, r.voxelSize)),
                                   report);
            }
        }
        // Each segment's part on its own: simplifyMesh() keeps segments apart.
        if (s.simplify.active() && !file) {
            ScopedStage stage(report, "simplify");
            detail::reportSimplify(simplifyMesh(r.mesh, s.simplify.forVoxel(r.voxelSize)), report);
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
    report.setCount("vertices",
                    static_cast<std::int64_t>(file ? file->vertexCount() : r.mesh.vertexCount()));
    report.setCount("triangles", static_cast<std::int64_t>(file ? file->triangleCount()
                                                                : r.mesh.triangleCount()));
    return r;
}

// Refuses outputs that could not be written, before the work.
void checkOutputs(const ReconstructOutputs& outputs) {
    if (!outputs.mesh.empty()) meshFormatFromPath(outputs.mesh);
    const std::string previewExt = outputs.preview.extension().string();
    if (!outputs.preview.empty() && previewExt != ".png" && previewExt != ".exr") {
        throw InputError(outputs.preview, "pictures are written as .png or .exr");
    }
}

// The memory guard. A voxel finer than the points' spacing multiplies the band's voxels, and
// with them the grid and the mesh, by (spacing / voxel)^2, up to pi R^2 (R: the support
// radius in voxels; beyond that the points' supports no longer meet, and points without
// neighbours are left out). Refuse, with advice, what would not fit instead of being killed
// by the kernel. Per point: about 50 bytes for the points and their neighbours, and about 120
// bytes of grid and mesh at a voxel of the spacing and a band of 3, which overestimates the
// finer voxels measured (docs/benchmarks.md, "The memory guard"). The spacing is estimated on
// at most a million points.
void checkGridMemory(const std::filesystem::path& input, const PointCloud& cloud,
                     const ReconstructSettings& s, std::uint64_t limit) {
    if (!(s.voxelSize > 0) || limit == 0 || cloud.size() < 2) return;
    const double n = static_cast<double>(cloud.size());
    const double spacing =
        detail::estimateSpacing(cloud, std::max<std::size_t>(1, cloud.size() / 1'000'000));
    const double ratio = std::max(1.0, spacing / s.voxelSize);
    const double R = supportRadius(detail::splatSettingsOf(s, s.voxelSize));
    const double spread = std::min(ratio * ratio, 3.14159265358979 * R * R);
    const double need = n * (50.0 + 120.0 * spread * std::max(1.0, s.bandVoxels / 3.0));
    if (need <= static_cast<double>(limit)) return;
    char msg[400];
    std::snprintf(msg, sizeof msg,
                  "a voxel of %g is %.3g times finer than the points' spacing (about %g): the "
                  "grid and mesh would need about %.3g GB, over the memory limit of %.3g GB. "
                  "Give a coarser --voxel (the spacing keeps it at about %.2g GB), or tiles "
                  "(--tile-size), or a higher --memory-limit",
                  s.voxelSize, spacing / s.voxelSize, spacing, need / 1e9, double(limit) / 1e9,
                  n * 170.0 / 1e9);
    throw ResourceError(input.string() + ": " + msg);
}

ReconstructRun reconstructUntiled(const std::filesystem::path& input, const ReconstructSettings& s,
                                  const ReconstructOutputs& outputs, Report& report,
                                  std::uint64_t memoryLimit) {
    checkOutputs(outputs);
    // Without gap closing and simplification, which need the whole mesh, a PLY mesh of one grid
    // goes to its file while marching cubes makes it: the mesh is never held (about 48 bytes per
    // vertex), and its records are encoded by the extraction's workers.
    std::optional<PlyMeshFile> streamed;
    const bool plyOfOneGrid =
        !outputs.mesh.empty() && meshFormatFromPath(outputs.mesh) == MeshFormat::Ply && !s.segment;
    if (plyOfOneGrid && !s.closeGaps && !s.simplify.active()) streamed.emplace(outputs.mesh);
    PointCloud cloud = readPointCloud(input, s.read, report);
    if (cloud.empty()) throw InputError(input, "no points to reconstruct");
    checkGridMemory(input, cloud, s, memoryLimit);
    Reconstruction r;
    try {
        r = reconstructWhole(std::move(cloud), s, report, streamed ? &*streamed : nullptr);
    } catch (const InputError& e) {
        throw InputError(input, e);
    }
    const bool noSurface =
        outputs.mesh.empty()
            ? std::none_of(r.grids.begin(), r.grids.end(),
                           [](const auto& g) { return g && g->activeVoxelCount() > 0; })
            : (streamed ? streamed->triangleCount() : r.mesh.triangleCount()) == 0;
    if (noSurface && !outputs.allowEmpty) {
        throw EmptyResultError(input.string() +
                               ": the surface is empty, so nothing was written. No point shaped "
                               "it: check the normals (zero or invalid ones are left out) and "
                               "the voxel size; --allow-empty writes the empty result");
    }
    // A PLY mesh's preview is ray-cast from the level set, the same surface but for the
    // closed gaps (Render.h): at no memory beside the grid, where rasterizing the mesh
    // takes more.
    const bool rayCast = plyOfOneGrid && r.grid;
    if (rayCast && !outputs.preview.empty()) {
        ScopedStage stage(report, "preview");
        detail::runWithThreads(s.threads, [&] { writeLevelSetPreview(r.grids, outputs.preview); });
    }
    // With no .vdb to write, the grids are freed while the mesh is written, which is serial
    // (in an arena of s.threads too: OpenVDB frees a tree's nodes in parallel).
    std::jthread release;
    if (outputs.vdb.empty()) {
        release = std::jthread(
            [threads = s.threads, grid = std::move(r.grid), grids = std::move(r.grids)]() mutable {
                detail::runWithThreads(threads, [&] {
                    grid.reset();
                    grids.clear();
                });
            });
    }
    ScopedStage stage(report, "write");
    // The writers encode in parallel too: in the arena of s.threads.
    detail::runWithThreads(s.threads, [&] {
        if (streamed) {
            streamed->commit();
        } else {
            if (!outputs.mesh.empty()) writeMesh(r.mesh, outputs.mesh);
            if (!rayCast && !outputs.preview.empty() && r.mesh.triangleCount() > 0)
                writePreview(r.mesh, outputs.preview);
        }
        if (!outputs.vdb.empty())
            writeReconstructionVdb(r.grids, input, r.voxelSize, s, outputs, outputs.vdb);
    });
    return {};
}

}  // namespace

Reconstruction reconstructCloud(PointCloud cloud, const ReconstructSettings& settings,
                                Report& report) {
    return reconstructWhole(std::move(cloud), settings, report, nullptr);
}

void writeReconstructionVdb(const std::vector<openvdb::FloatGrid::Ptr>& grids,
                            const std::filesystem::path& input, double voxelSize,
                            const ReconstructSettings& settings, const ReconstructOutputs& outputs,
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
