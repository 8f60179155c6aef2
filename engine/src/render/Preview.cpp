#include "vdbrecon/engine/Preview.h"

#include "pipeline/VolumeGrids.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/engine/Render.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

namespace {

void checkPictureName(const std::filesystem::path& output) {
    const std::string ext = output.extension().string();
    if (ext != ".png" && ext != ".exr")
        throw InputError(output, "pictures are written as .png or .exr");
}

ColorMode colorFor(const TriangleMesh& mesh, const std::optional<ColorMode>& chosen) {
    if (chosen) return *chosen;
    return mesh.segments.empty() ? ColorMode::Normal : ColorMode::Segment;
}

// World bounds of the level sets' active voxels (empty when they have none).
BBoxd activeBounds(const std::vector<openvdb::FloatGrid::ConstPtr>& grids) {
    BBoxd box;
    for (const auto& g : grids) {
        const openvdb::CoordBBox ib = g->evalActiveVoxelBoundingBox();
        if (ib.empty()) continue;
        const openvdb::BBoxd wb = g->transform().indexToWorld(ib);
        box.expand({wb.min()[0], wb.min()[1], wb.min()[2]});
        box.expand({wb.max()[0], wb.max()[1], wb.max()[2]});
    }
    return box;
}

ColorMode colorFor(const std::vector<openvdb::FloatGrid::ConstPtr>& levelSets,
                   const std::optional<ColorMode>& chosen) {
    return chosen.value_or(levelSets.size() > 1 ? ColorMode::Segment : ColorMode::Normal);
}

}  // namespace

void writeLevelSetPreview(const std::vector<openvdb::FloatGrid::Ptr>& grids,
                          const std::filesystem::path& output) {
    checkPictureName(output);
    const std::vector<openvdb::FloatGrid::ConstPtr> levelSets(grids.begin(), grids.end());
    const BBoxd box = activeBounds(levelSets);
    if (box.empty()) return;
    writeImage(renderLevelSets(levelSets, fitCamera(box, View::Iso, 800, 600),
                               colorFor(levelSets, std::nullopt), box),
               output);
}

void writePreview(const TriangleMesh& mesh, const std::filesystem::path& output) {
    checkPictureName(output);
    const BBoxd box = mesh.bounds();
    const Image img =
        renderMesh(mesh, fitCamera(box, View::Iso, 800, 600), colorFor(mesh, std::nullopt), box);
    writeImage(img, output);
}

void renderToFile(const std::filesystem::path& input, const RenderSettings& s,
                  const std::filesystem::path& output, Report& report) {
    checkPictureName(output);
    if (s.width <= 0 || s.height <= 0) throw InputError("render: the size must be positive");
    Image img;
    detail::runWithThreads(s.threads, [&] {
        if (input.extension() == ".vdb") {
            std::vector<openvdb::FloatGrid::ConstPtr> levelSets;
            bool allLevelSets = s.isovalue == 0.0;
            openvdb::GridPtrVec grids;
            {
                ScopedStage stage(report, "read");
                grids = readVdbFile(input);
                for (const auto& g : grids) {
                    auto f = openvdb::gridConstPtrCast<openvdb::FloatGrid>(g);
                    if (f && f->getGridClass() == openvdb::GRID_LEVEL_SET &&
                        f->hasUniformVoxels()) {
                        levelSets.push_back(f);
                    } else if (f || openvdb::gridConstPtrCast<openvdb::DoubleGrid>(g)) {
                        allLevelSets = false;
                    }
                }
            }
            if (allLevelSets && !levelSets.empty()) {
                const BBoxd box = activeBounds(levelSets);
                if (box.empty())
                    throw InputError(input, "the level sets are empty: nothing to render");
                ScopedStage stage(report, "render");
                img = renderLevelSets(levelSets, fitCamera(box, s.view, s.width, s.height),
                                      colorFor(levelSets, s.color), box);
                return;
            }
            VolumeMeshSettings ms;
            ms.allGrids = true;
            ms.isovalue = s.isovalue;
            ms.threads = s.threads;
            const TriangleMesh mesh = meshVolumeGrids(grids, input, ms, report);
            if (mesh.triangleCount() == 0)
                throw InputError(input, "no surface at this isovalue: nothing to render");
            ScopedStage stage(report, "render");
            const BBoxd box = mesh.bounds();
            img = renderMesh(mesh, fitCamera(box, s.view, s.width, s.height),
                             colorFor(mesh, s.color), box);
            return;
        }
        TriangleMesh mesh;
        {
            ScopedStage stage(report, "read");
            mesh = readMesh(input);
        }
        if (mesh.triangleCount() == 0)
            throw InputError(input, "the mesh has no triangles: nothing to render");
        ScopedStage stage(report, "render");
        const BBoxd box = mesh.bounds();
        img = renderMesh(mesh, fitCamera(box, s.view, s.width, s.height), colorFor(mesh, s.color),
                         box);
    });
    report.setCount("covered_pixels", static_cast<std::int64_t>(img.covered()));
    ScopedStage stage(report, "write");
    writeImage(img, output);
}

}  // namespace vdbrecon
