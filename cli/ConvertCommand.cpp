// vdbrecon convert IN -o OUT: point files to a binary PLY point cloud, meshes to PLY/OBJ/STL.
#include <iostream>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/FileSummary.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon::cli {

Command addConvertCommand(CLI::App& app) {
    struct Options {
        std::string input, output, report;
        bool skipInvalid = false;
        std::string box;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "convert",
        "Convert a point file to a binary PLY point cloud, or a mesh between PLY, "
        "OBJ and STL (by the output's extension)");
    sub->add_option("input", o->input, "Input point or mesh file")->required();
    sub->add_option("-o,--output", o->output,
                    "Output file (.ply for points; .ply/.obj/.stl "
                    "for meshes)")
        ->required();
    addBoxOption(sub, o->box);
    sub->add_flag("--skip-invalid", o->skipInvalid,
                  "Drop points with NaN/Inf coordinates instead of refusing the file");
    sub->add_option("--report", o->report, "Write a JSON report of the run to this file");
    return {sub, [o] {
                refuseOverwritingInput(o->input, o->output);
                refuseOverwritingInput(o->input, o->report);
                Report report;
                if (isMeshFile(o->input)) {
                    const TriangleMesh mesh = readMesh(o->input);
                    writeMesh(mesh, o->output);
                    report.setCount("vertices", static_cast<std::int64_t>(mesh.vertexCount()));
                    report.setCount("triangles", static_cast<std::int64_t>(mesh.triangleCount()));
                } else {
                    if (meshFormatFromPath(o->output) != MeshFormat::Ply) {
                        throw InputError(o->output, "point clouds are written as .ply");
                    }
                    ReadOptions options;
                    options.skipInvalid = o->skipInvalid;
                    options.box = parseBox(o->box);
                    const PointCloud cloud = readPointCloud(o->input, options, report);
                    if (cloud.empty()) throw InputError(o->input, "no points to convert");
                    ScopedStage stage(report, "write");
                    writePointCloudPly(cloud, o->output);
                }
                printWarnings(report);
                writeReport(report, o->report);
                std::cout << "wrote " << o->output << "\n";
                return 0;
            }};
}

}  // namespace vdbrecon::cli
