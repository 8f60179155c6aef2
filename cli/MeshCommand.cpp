// vdbrecon mesh IN.vdb -o OUT: marching cubes over level sets and fog volumes from any tool.
#include <cstdio>
#include <iostream>
#include <optional>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/VolumeMeshing.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon::cli {

Command addMeshCommand(CLI::App& app) {
    struct Options {
        std::string input, output, report;
        bool allowEmpty = false;
        VolumeMeshSettings settings;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "mesh", "Extract a triangle mesh (with normals) from a .vdb level set or fog volume");
    sub->add_option("input", o->input, "Input .vdb file")->required();
    sub->add_option("-o,--output", o->output, "Output mesh (.ply, .obj or .stl)")->required();
    auto* grid = sub->add_option("--grid", o->settings.gridName,
                                 "Grid to mesh (default: the only one, else 'surface', else the "
                                 "first float/double grid)");
    sub->add_flag("--all", o->settings.allGrids,
                  "Mesh every float/double grid; triangles carry the grid's index as segment id")
        ->excludes(grid);
    sub->add_option("--isovalue", o->settings.isovalue, "Surface value (0 for level sets)")
        ->capture_default_str();
    addVerticesOption(sub, o->settings.vertices);
    addTopologyOption(sub, o->settings.topology);
    addSimplifyOptions(sub, o->settings.simplify);
    sub->add_option("--threads", o->settings.threads, "Worker threads (0: all cores)")
        ->check(threadCount())
        ->capture_default_str();
    sub->add_option("--report", o->report, "Write a JSON report of the run to this file");
    sub->add_flag("--allow-empty", o->allowEmpty,
                  "Write the mesh even when the isosurface is empty (else exit code 8, nothing "
                  "written)");
    return {
        sub, [o] {
            refuseOverwritingInput(o->input, o->output);
            refuseOverwritingInput(o->input, o->report);
            // A PLY mesh of one grid, not simplified, goes to its file while marching cubes makes
            // it: the mesh is never held, and its records are encoded by the workers.
            const bool stream = meshFormatFromPath(o->output) == MeshFormat::Ply &&
                                !o->settings.allGrids && !o->settings.simplify.active();
            std::optional<PlyMeshFile> streamed;
            if (stream) streamed.emplace(o->output);
            Report report;
            const TriangleMesh mesh =
                meshVolumeFile(o->input, o->settings, report, stream ? &*streamed : nullptr);
            if (report.count("triangles") == 0 && !o->allowEmpty) {
                char iso[64];
                std::snprintf(iso, sizeof iso, "%g", o->settings.isovalue);
                throw vdbrecon::EmptyResultError(o->input + ": the isosurface at isovalue " + iso +
                                                 " is empty, so nothing was written; --allow-empty "
                                                 "writes the empty mesh");
            }
            {
                ScopedStage stage(report, "write");
                if (streamed) {
                    streamed->commit();
                } else {
                    writeMesh(mesh, o->output);
                }
            }
            printWarnings(report);
            writeReport(report, o->report);
            char line[256];
            std::snprintf(line, sizeof(line),
                          "meshed %s: %lld active voxels -> %lld vertices, %lld triangles "
                          "(%.1f M active voxels/s)\n",
                          report.text("grids").c_str(),
                          static_cast<long long>(report.count("active_voxels")),
                          static_cast<long long>(report.count("vertices")),
                          static_cast<long long>(report.count("triangles")),
                          report.value("active_voxels_per_second") / 1e6);
            std::cout << line << "wrote " << o->output << "\n";
            return 0;
        }};
}

}  // namespace vdbrecon::cli
