// vdbrecon: point clouds to surfaces through sparse volumes.
//
// Exit codes (also in the README): 0 success, 1 usage error, 2 bad input, 3 I/O error,
// 4 resource limit (memory), 5 internal error, 6 `check` found the mesh open or non-manifold,
// 7 a tiled run stopped at --max-tiles (finish it with --resume).
#include <cstdlib>
#include <iostream>
#include <new>
#include <string>
#include <string_view>

#if defined(__linux__) && defined(__GLIBC__)
#include <unistd.h>
#endif

#include "Commands.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/Tiles.h"

namespace {
constexpr int kExitUsage = 1;
constexpr int kExitInput = 2;
constexpr int kExitIo = 3;
constexpr int kExitResource = 4;
constexpr int kExitInternal = 5;

// The glibc tunable that backs malloc with transparent huge pages, with its "=".
constexpr std::string_view kHugeTlb = "glibc.malloc.hugetlb=";

// GLIBC_TUNABLES, or "" when unset.
std::string tunables() {
    const char* value = std::getenv("GLIBC_TUNABLES");
    return value ? value : "";
}

// Large clouds spent a third of their time in page faults: a heap of 4 KiB pages faults once
// per page on first touch. glibc backs malloc with transparent huge pages when its tunable
// glibc.malloc.hugetlb asks for it, and reads tunables only at start-up, so the process starts
// itself once more with the tunable set (an exec: same process id, arguments and
// environment). VDBRECON_HUGE_PAGES=0, or any glibc.malloc.hugetlb already in GLIBC_TUNABLES,
// leaves the process as it started.
void restartWithHugePages(char** argv) {
#if defined(__linux__) && defined(__GLIBC__)
    const char* optOut = std::getenv("VDBRECON_HUGE_PAGES");
    if (optOut && std::string(optOut) == "0") return;
    std::string value = tunables();
    if (value.find(kHugeTlb) != std::string::npos) return;
    value += (value.empty() ? "" : ":") + std::string(kHugeTlb) + "1";
    if (setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
    execv("/proc/self/exe", argv);  // returns only when it failed: run on as started
#else
    (void)argv;
#endif
}

// MPI, when a launcher started this process, lives as long as main().
struct MpiSession {
    MpiSession(int* argc, char*** argv) { vdbrecon::mpiInit(argc, argv); }
    ~MpiSession() { vdbrecon::mpiFinalize(); }
};
}  // namespace

std::string vdbrecon::cli::optionForSetting(const std::string& field) {
    static const std::pair<const char*, const char*> kOptions[] = {
        {"voxelSize", "--voxel"},
        {"bandVoxels", "--band"},
        {"radiusVoxels", "--radius"},
        {"fillHolesVoxels", "--fill-holes"},
        {"orientation", "--orient"},
        {"neighbours", "-k"},
        {"outlierStd", "--outliers"},
        {"downsampleCellSize", "--downsample"},
        {"method", "--method"},
        {"smoothSteps", "--smooth"},
        {"segment", "--segment"},
        {"skipInvalid", "--skip-invalid"},
        {"distance", "--distance"},
        {"tileSize", "--tile-size"},
        {"memoryLimit", "--memory-limit"},
        {"workDir", "--work-dir"},
        {"resume", "--resume"},
        {"splitTiles", "--split-tiles"},
        {"maxTiles", "--max-tiles"},
        {"cellSize", "--cell"}};
    for (const auto& [f, option] : kOptions) {
        if (field == f) return option;
    }
    return {};
}

std::string vdbrecon::cli::heapPages() {
    const std::string value = tunables();
    const auto at = value.find(kHugeTlb);
    if (at == std::string::npos) return "default";
    const std::size_t modeAt = at + kHugeTlb.size();
    const char mode = modeAt < value.size() ? value[modeAt] : '0';
    return mode == '0' ? "default" : "huge (" + std::string(kHugeTlb) + mode + ")";
}

int main(int argc, char** argv) {
    restartWithHugePages(argv);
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
        // The library names its settings; the user knows them by their options.
        const std::string option = optionForSetting(e.setting());
        std::cerr << "error: " << e.what() << (option.empty() ? "" : " (option " + option + ")")
                  << "\n";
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
