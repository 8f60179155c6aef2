// vdbrecon: point clouds to surfaces through sparse volumes.
//
// Exit codes (also in the README): 0 success, 1 usage error, 2 bad input, 3 I/O error,
// 4 resource limit (memory), 5 internal error, 6 `check` found the mesh open or non-manifold,
// 7 a tiled run stopped at --max-tiles (finish it with --resume), 8 the result is empty (no
// surface; nothing written unless --allow-empty).
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <new>
#include <string>
#include <string_view>

#if VDBRECON_MIMALLOC
#include <mimalloc.h>
#endif

#include "Commands.h"
#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/engine/Tiles.h"

namespace {
constexpr int kExitUsage = 1;
constexpr int kExitInput = 2;
constexpr int kExitIo = 3;
constexpr int kExitResource = 4;
constexpr int kExitInternal = 5;
constexpr int kExitEmpty = 8;

// A heap of 4 KiB pages faults once per page on first touch, and large clouds touch
// gigabytes. The executable is linked with mimalloc, chosen on measurement (docs/benchmarks.md,
// "The heap"), and asks it to back its memory with 2 MiB pages: with transparent huge pages in
// "madvise" mode, as Debian ships them, an allocator has to ask. mimalloc settles its segments at
// its own start-up, before main() and before this executable's constructors, so the option is set
// from .preinit_array, which the loader runs first of all. VDBRECON_HUGE_PAGES=0, or a
// MIMALLOC_LARGE_OS_PAGES of the user's, leaves mimalloc at its own settings.
//
// VDBRECON_HEAP_ARENA=1 also gives it an arena: mimalloc 2.0 gives the block of each large
// array (a point attribute, the neighbour lists, a sort's scratch) back to the system when it
// is freed, so the next one faults in and zeroes fresh pages again; blocks from an arena are
// reused. The arena, a quarter of the machine's memory and at most 16 GiB, is address space
// until used. It is off by default: on huge pages there are few faults left for it to save,
// and the blocks it keeps raise the peak (docs/benchmarks.md, "The heap: huge pages without
// the arena", has the figures).
// The process maps it itself, advised for huge pages, rather than through mimalloc's
// MIMALLOC_RESERVE_OS_MEMORY: mimalloc 2.0.9 maps that reservation a second time to align it
// and drops the huge-page advice on the way, so every page of it is a 4 KiB one.
#if VDBRECON_MIMALLOC
struct HeapChoice {
    bool largePages = true, arena = false;
};
HeapChoice gHeap;
bool gArenaAttached = false;

void configureHeap(int, char**, char** envp) {
    bool userArena = false;  // the user's own MIMALLOC_RESERVE_OS_MEMORY: theirs is kept
    for (char** e = envp; e && *e; ++e) {
        const std::string_view entry(*e);
        if (entry == "VDBRECON_HUGE_PAGES=0" || entry.starts_with("MIMALLOC_LARGE_OS_PAGES=")) {
            gHeap.largePages = false;
        }
        if (entry == "VDBRECON_HEAP_ARENA=1") gHeap.arena = true;
        if (entry.starts_with("MIMALLOC_RESERVE_OS_MEMORY=")) userArena = true;
    }
    if (userArena) gHeap.arena = false;
    if (gHeap.largePages) mi_option_set(mi_option_large_os_pages, 1);
}
[[gnu::section(".preinit_array"), gnu::used]] void (*const kConfigureHeap)(int, char**,
                                                                           char**) = configureHeap;

// Maps the arena and hands it to mimalloc, once mimalloc is running (main() calls it; what was
// allocated before it, the libraries' static data, is small). Where the mapping fails (an
// address-space limit), the process runs without an arena.
void attachArena() {
    if (!gHeap.arena) return;
    // mimalloc 2.0 finds a block's segment by masking its address, so an arena must start on a
    // segment boundary (32 MiB) and hold whole segments; 64 MiB covers both.
    constexpr std::size_t kAlign = std::size_t(64) << 20;
    constexpr std::size_t kMost = std::size_t(16) << 30;
    const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGESIZE);
    if (pages <= 0 || pageSize <= 0) return;
    const std::size_t bytes =
        std::min(kMost, std::size_t(pages) / 4 * std::size_t(pageSize)) / kAlign * kAlign;
    if (bytes == 0) return;
    void* mapped = mmap(nullptr, bytes + kAlign, PROT_READ | PROT_WRITE,
                        MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (mapped == MAP_FAILED) return;
    const auto start = (reinterpret_cast<std::uintptr_t>(mapped) + kAlign - 1) / kAlign * kAlign;
    void* arena = reinterpret_cast<void*>(start);
    // Advice, as mimalloc gives its own segments; failure is harmless.
    if (mi_option_is_enabled(mi_option_large_os_pages)) madvise(arena, bytes, MADV_HUGEPAGE);
    // Committed (mapped read-write, zero until touched), so mimalloc never decommits its
    // blocks: a freed block keeps its pages for the next.
    gArenaAttached = mi_manage_os_memory(arena, bytes, /*is_committed=*/true, /*is_large=*/false,
                                         /*is_zero=*/true, /*numa_node=*/-1);
}
#else
void attachArena() {}
#endif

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
        {"stretch", "--stretch"},
        {"orientation", "--orient"},
        {"neighbours", "-k"},
        {"outlierStd", "--outliers"},
        {"downsampleCellSize", "--downsample"},
        {"method", "--method"},
        {"smoothSteps", "--smooth"},
        {"segment", "--segment"},
        {"skipInvalid", "--skip-invalid"},
        {"box", "--box"},
        {"distance", "--distance"},
        {"tileSize", "--tile-size"},
        {"memoryLimit", "--memory-limit"},
        {"workDir", "--work-dir"},
        {"resume", "--resume"},
        {"splitTiles", "--split-tiles"},
        {"maxTiles", "--max-tiles"},
        {"cellSize", "--cell"},
        {"threads", "--threads"}};
    for (const auto& [f, option] : kOptions) {
        if (field == f) return option;
    }
    return {};
}

CLI::Validator vdbrecon::cli::positiveFinite() {
    return CLI::Validator(
        [](const std::string& text) -> std::string {
            double value = 0.0;
            if (!CLI::detail::lexical_cast(text, value) || !std::isfinite(value) || value <= 0) {
                return "must be a positive, finite number, not " + text;
            }
            return {};
        },
        "POSITIVE");
}

CLI::Validator vdbrecon::cli::threadCount() {
    return CLI::Range(0, vdbrecon::detail::kMaxThreads);
}

CLI::Option* vdbrecon::cli::addVerticesOption(CLI::App* sub, VertexPlacement& placement) {
    return sub
        ->add_option_function<std::string>(
            "--vertices",
            [&placement](const std::string& name) {
                placement = name == "fitted" ? VertexPlacement::Fitted : VertexPlacement::Linear;
            },
            "Marching cubes' vertices: fitted (signed-distance level sets: on the cubic through "
            "the distances along each edge, moved to centre the facets on curved surfaces) or "
            "linear (the classic interpolation)")
        ->check(CLI::IsMember({"fitted", "linear"}))
        ->default_str(placementName(placement));
}

CLI::Option* vdbrecon::cli::addTopologyOption(CLI::App* sub, MeshTopology& topology) {
    return sub
        ->add_option_function<std::string>(
            "--topology",
            [&topology](const std::string& name) {
                topology = name == "fast" ? MeshTopology::Fast : MeshTopology::Exact;
            },
            "Marching cubes' ambiguous cubes: exact (as the trilinear interpolant of the samples "
            "is: asymptotic decider on faces, exact interior test) or fast (one rule on the "
            "signs alone; closed, but may join or split what the samples do not)")
        ->check(CLI::IsMember({"exact", "fast"}))
        ->default_str(topologyName(topology));
}

void vdbrecon::cli::addSimplifyOptions(CLI::App* sub, SimplifyRequest& request) {
    sub->add_option_function<std::string>(
           "--simplify",
           [&request](const std::string& text) {
               const bool voxels = !text.empty() && (text.back() == 'v' || text.back() == 'V');
               const std::string number = voxels ? text.substr(0, text.size() - 1) : text;
               std::size_t used = 0;
               double error = 0.0;
               try {
                   error = std::stod(number, &used);
               } catch (const std::exception&) {
                   used = 0;
               }
               if (used != number.size() || number.empty() || !std::isfinite(error) ||
                   !(error > 0.0)) {
                   throw CLI::ValidationError("--simplify",
                                              "'" + text +
                                                  "' is not an error > 0 in world units or, "
                                                  "with a v, in voxels (e.g. 0.05 or 0.5v)");
               }
               request.error = error;
               request.inVoxels = voxels;
           },
           "Simplify the mesh (meshoptimizer's edge collapses, each result checked): every "
           "vertex of the mesh stays within ERROR of the result; open borders, segment borders "
           "and topology are kept. ERROR in world units, or in voxels with a v (0.5v)")
        ->type_name("ERROR");
    sub->add_option("--target-ratio", request.targetRatio,
                    "With --simplify: stop at this fraction of the triangles when the error "
                    "allows fewer (default: as few as the error allows)")
        ->check(CLI::Range(0.0, 1.0).description("in [0, 1]"));
}

std::uint64_t vdbrecon::cli::hugePageBytes() {
    // The kernel's count of this process's anonymous memory on transparent huge pages.
    std::ifstream rollup("/proc/self/smaps_rollup");
    std::string key;
    std::uint64_t kib = 0;
    while (rollup >> key) {
        if (key == "AnonHugePages:") {
            rollup >> kib;
            return kib * 1024;
        }
        rollup.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
    }
    return 0;
}

std::string vdbrecon::cli::heapPages() {
#if VDBRECON_MIMALLOC
    // Whether malloc really is mimalloc's: a library loaded ahead of it (a preload, a
    // sanitizer) would take the calls.
    const auto probe = std::make_unique<char[]>(64);
    // (mi_is_in_heap_region does not see blocks of a reserved arena.)
    if (mi_check_owned(probe.get())) {
        std::string name = "mimalloc";
        if (mi_option_is_enabled(mi_option_large_os_pages)) name += ", large pages";
        if (gArenaAttached || mi_option_get(mi_option_reserve_os_memory) > 0) name += ", arena";
        return name;
    }
#endif
    return "system";
}

int main(int argc, char** argv) {
    attachArena();
    // Interrupted runs leave no temporary file (finished tiles stay for --resume).
    vdbrecon::removeTemporaryFilesOnSignals();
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
    } catch (const vdbrecon::EmptyResultError& e) {
        std::cerr << "error: " << e.what() << "\n";
        return kExitEmpty;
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
