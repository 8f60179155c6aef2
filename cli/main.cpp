// vdbrecon: point clouds to surfaces through sparse volumes.
//
// Exit codes (also in the README): 0 success, 1 usage error, 2 bad input, 3 I/O error,
// 4 resource limit (memory), 5 internal error, 6 `check` found the mesh open or non-manifold,
// 7 a tiled run stopped at --max-tiles (finish it with --resume).
#include <iostream>
#include <new>

#include "Commands.h"
#include "vdbrecon/engine/Tiles.h"
#include "vdbrecon/volume/Error.h"

namespace {
constexpr int kExitUsage = 1;
constexpr int kExitInput = 2;
constexpr int kExitIo = 3;
constexpr int kExitResource = 4;
constexpr int kExitInternal = 5;
int gRank = 0;

// MPI, when a launcher started this process, lives as long as main().
struct MpiSession {
    MpiSession(int* argc, char*** argv) { gRank = vdbrecon::mpiInit(argc, argv); }
    ~MpiSession() { vdbrecon::mpiFinalize(); }
};
}  // namespace

int vdbrecon::cli::processRank() { return gRank; }

int main(int argc, char** argv) {
    const MpiSession mpi(&argc, &argv);
    CLI::App app{"vdbrecon " VDBRECON_VERSION
                 ": point clouds to surfaces through sparse OpenVDB volumes"};
    app.set_version_flag("--version", "vdbrecon " VDBRECON_VERSION);
    app.require_subcommand(1);
    using namespace vdbrecon::cli;
    const Command commands[] = {addInfoCommand(app),        addConvertCommand(app),
                                addReconstructCommand(app), addSplatCommand(app),
                                addMeshCommand(app),        addCheckCommand(app),
                                addSegmentCommand(app),     addHullCommand(app),
                                addRenderCommand(app),      addDemoCommand(app)};
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? 0 : kExitUsage;
    }
    try {
        for (const Command& c : commands) {
            if (c.app->parsed()) return c.run();
        }
        return kExitUsage;
    } catch (const vdbrecon::InputError& e) {
        std::cerr << "error: " << e.what() << "\n";
        return kExitInput;
    } catch (const vdbrecon::IoError& e) {
        std::cerr << "error: " << e.what() << "\n";
        return kExitIo;
    } catch (const vdbrecon::ResourceError& e) {
        std::cerr << "error: " << e.what() << "\n";
        return kExitResource;
    } catch (const std::bad_alloc&) {
        std::cerr << "error: out of memory\n";
        return kExitResource;
    } catch (const std::exception& e) {
        std::cerr << "internal error: " << e.what() << "\n";
        return kExitInternal;
    }
}
