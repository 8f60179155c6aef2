#include "vdbrecon/engine/VolumeMeshing.h"

#include "pipeline/Settings.h"
#include "pipeline/VolumeGrids.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/mesh/MarchingCubes.h"
#include "vdbrecon/mesh/Simplify.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

namespace {

bool isScalar(const openvdb::GridBase& g) {
    return g.isType<openvdb::FloatGrid>() || g.isType<openvdb::DoubleGrid>();
}

std::string describe(const openvdb::GridPtrVec& grids) {
    std::string s;
    for (const auto& g : grids) {
        if (!s.empty()) s += ", ";
        s += "'" + g->getName() + "' (" + g->valueType() + ")";
    }
    return s.empty() ? "none" : s;
}

}  // namespace

TriangleMesh meshVolumeFile(const std::filesystem::path& path, const VolumeMeshSettings& settings,
                            Report& report, PlyMeshFile* file) {
    openvdb::GridPtrVec grids;
    {
        ScopedStage stage(report, "read_vdb");
        grids = readVdbFile(path);
    }
    return meshVolumeGrids(grids, path, settings, report, file);
}

TriangleMesh meshVolumeGrids(const openvdb::GridPtrVec& grids, const std::filesystem::path& path,
                             const VolumeMeshSettings& settings, Report& report,
                             PlyMeshFile* file) {
    if (file && settings.allGrids) {
        throw InputError("meshing every grid gives segment ids, which a streamed PLY has not");
    }
    if (file && settings.simplify.active())
        throw InputError("simplification needs the whole mesh, which a streamed PLY never holds");
    openvdb::GridPtrVec scalar;
    for (const auto& g : grids) {
        if (isScalar(*g)) scalar.push_back(g);
    }
    // The grids to mesh, with their segment ids.
    std::vector<std::pair<openvdb::GridBase::Ptr, std::int32_t>> chosen;
    if (settings.allGrids) {
        for (std::size_t i = 0; i < scalar.size(); ++i)
            chosen.emplace_back(scalar[i], static_cast<std::int32_t>(i));
    } else if (!settings.gridName.empty()) {
        for (const auto& g : grids) {
            if (g->getName() != settings.gridName) continue;
            if (!isScalar(*g)) {
                throw InputError(path, "grid '" + settings.gridName + "' holds " + g->valueType() +
                                           " values; only float and double grids can be meshed");
            }
            chosen.emplace_back(g, 0);
            break;
        }
        if (chosen.empty()) {
            throw InputError(
                path, "no grid named '" + settings.gridName + "'; the file has " + describe(grids));
        }
    } else if (!scalar.empty()) {
        auto pick = scalar.front();
        for (const auto& g : scalar) {
            if (g->getName() == "surface") pick = g;
        }
        chosen.emplace_back(pick, 0);
    }
    if (chosen.empty())
        throw InputError(path, "no float or double grid to mesh; the file has " + describe(grids));

    TriangleMesh mesh;
    std::int64_t activeVoxels = 0, leaves = 0;
    std::string names;
    MarchingCubesSettings mc;
    mc.isovalue = settings.isovalue;
    mc.vertices = settings.vertices;
    mc.topology = settings.topology;
    {
        ScopedStage stage(report, "extract");
        const auto start = std::chrono::steady_clock::now();
        detail::runWithThreads(settings.threads, [&] {
            // One part for all grids: each float grid's extraction reuses the storage of the
            // one before (the parts are appended to the mesh).
            TriangleMesh part;
            for (const auto& [grid, segment] : chosen) {
                activeVoxels += static_cast<std::int64_t>(grid->activeVoxelCount());
                auto f = openvdb::GridBase::grid<openvdb::FloatGrid>(grid);
                auto d = openvdb::GridBase::grid<openvdb::DoubleGrid>(grid);
                leaves +=
                    static_cast<std::int64_t>(f ? f->tree().leafCount() : d->tree().leafCount());
                if (f && file) {
                    extractSurface(*f, *file, mc);
                } else if (f) {
                    extractSurface(*f, part, mc);
                } else {
                    part = extractSurface(*d, mc);
                }
                if (settings.allGrids) {
                    mesh.append(part, segment);
                } else if (file && !f) {
                    // A double grid's mesh, made whole: the file takes it as one part.
                    file->begin(part.origin, part.vertexCount(), part.triangleCount());
                    if (!part.positions.empty())
                        file->write(0, part.positions, part.normals, 0, part.triangles);
                } else if (!file) {
                    mesh = std::move(part);
                }
                names += (names.empty() ? "" : ",") + grid->getName();
            }
        });
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (seconds > 0)
            report.setValue("active_voxels_per_second",
                            static_cast<double>(activeVoxels) / seconds);
    }
    if (settings.simplify.active()) {
        // An error in voxels needs one voxel size; segments are simplified each on its own.
        const double voxel = chosen.front().first->voxelSize()[0];
        for (const auto& [grid, segment] : chosen) {
            if (settings.simplify.inVoxels && grid->voxelSize()[0] != voxel) {
                throw InputError(path,
                                 "the grids to mesh have different voxel sizes, so an "
                                 "error in voxels for --simplify means nothing; give it "
                                 "in world units");
            }
        }
        ScopedStage stage(report, "simplify");
        SimplifyStats stats;
        detail::runWithThreads(settings.threads, [&] {
            stats = simplifyMesh(mesh, settings.simplify.forVoxel(voxel));
        });
        detail::reportSimplify(stats, report);
    }
    report.setText("input", path.string());
    report.setText("grids", names);
    report.setCount("grids", static_cast<std::int64_t>(chosen.size()));
    report.setCount("active_voxels", activeVoxels);
    report.setCount("leaf_nodes", leaves);
    const std::uint64_t triangles = file ? file->triangleCount() : mesh.triangleCount();
    report.setCount("vertices",
                    static_cast<std::int64_t>(file ? file->vertexCount() : mesh.vertexCount()));
    report.setCount("triangles", static_cast<std::int64_t>(triangles));
    if (triangles == 0) {
        char iso[64];  // %g: an isovalue of 1e308 is not 309 digits
        std::snprintf(iso, sizeof iso, "%g", settings.isovalue);
        report.warn(std::string("the isosurface is empty at isovalue ") + iso);
    }
    return mesh;
}

}  // namespace vdbrecon
