// Tiles across MPI ranks (built with VDBRECON_MPI): rank 0 plans, hands out tiles one at a
// time to whichever rank asks, and merges; ranks 1 .. N-1 make tiles. The work folder, on a
// file system every rank sees, carries the plan and the tiles' results, so the messages are
// only tile numbers, and the output is the single-process output.
#include <cstdlib>
#include <string>
#include <vector>

#include "tiles/TileRun.h"
#include "vdbrecon/base/Error.h"

#if VDBRECON_HAVE_MPI
#include <mpi.h>
#endif

namespace vdbrecon {

namespace {

bool gStarted = false;
int gRank = 0, gSize = 1;

// Launchers set these in every rank they start (Open MPI, MPICH/Hydra, PMIx).
bool launchedByMpi() {
    return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") ||
           std::getenv("PMIX_RANK");
}

}  // namespace

int mpiInit(int* argc, char*** argv) {
#if VDBRECON_HAVE_MPI
    if (!launchedByMpi()) return 0;
    int provided = 0;
    MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
    gStarted = true;
    MPI_Comm_rank(MPI_COMM_WORLD, &gRank);
    MPI_Comm_size(MPI_COMM_WORLD, &gSize);
    return gRank;
#else
    (void)argc;
    (void)argv;
    return 0;
#endif
}

void mpiFinalize() {
#if VDBRECON_HAVE_MPI
    if (gStarted) MPI_Finalize();
    gStarted = false;
#endif
}

bool mpiEnabled() {
    return gStarted && gSize > 1;
}

int mpiRank() {
    return gRank;
}

namespace detail {

#if VDBRECON_HAVE_MPI

namespace {

constexpr int kTagRequest = 1;  // worker -> 0: {kind, value}
constexpr int kTagTile = 2;     // 0 -> worker: tile number, or -1 for "stop"
constexpr int kTagError = 3;    // worker -> 0: the error's text
enum Kind : long long { kReady = 0, kFailed = 1 };
// Error categories, as the command line's exit codes.
enum Category : long long { kInput = 2, kIo = 3, kResource = 4, kOther = 5 };

[[noreturn]] void rethrow(long long category, const std::string& what) {
    switch (category) {
        case kInput:
            throw InputError(what);
        case kIo:
            throw IoError(what);
        case kResource:
            throw ResourceError(what);
        default:
            throw Error(what);
    }
}

template <typename F>
bool attempt(const F& f, long long& category, std::string& what) {
    try {
        f();
        return true;
    } catch (const InputError& e) {
        category = kInput;
        what = e.what();
    } catch (const IoError& e) {
        category = kIo;
        what = e.what();
    } catch (const ResourceError& e) {
        category = kResource;
        what = e.what();
    } catch (const std::exception& e) {
        category = kOther;
        what = e.what();
    }
    return false;
}

}  // namespace

bool runTilesMpi(TileRun& run) {
    long long category = 0;
    std::string what;
    // Rank 0 plans; the others learn whether it worked (0) or how it failed.
    if (gRank == 0 && attempt([&] { run.plan(); }, category, what)) category = 0;
    MPI_Bcast(&category, 1, MPI_LONG_LONG, 0, MPI_COMM_WORLD);
    if (category != 0) {
        if (gRank == 0) rethrow(category, what);
        rethrow(category, "rank 0 could not plan the tiles (its message says why)");
    }
    if (gRank != 0) {
        run.loadPlan();
        long long message[2] = {kReady, -1};
        for (;;) {
            MPI_Send(message, 2, MPI_LONG_LONG, 0, kTagRequest, MPI_COMM_WORLD);
            long long tile = -1;
            MPI_Recv(&tile, 1, MPI_LONG_LONG, 0, kTagTile, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            if (tile < 0) return true;
            if (!attempt([&] { run.makeTile(static_cast<std::size_t>(tile)); }, category, what)) {
                const long long failed[2] = {kFailed, category};
                MPI_Send(failed, 2, MPI_LONG_LONG, 0, kTagRequest, MPI_COMM_WORLD);
                MPI_Send(what.data(), static_cast<int>(what.size()), MPI_CHAR, 0, kTagError,
                         MPI_COMM_WORLD);
                MPI_Recv(&tile, 1, MPI_LONG_LONG, 0, kTagTile, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
                rethrow(category, what);
            }
            message[1] = tile;
        }
    }

    // Rank 0: the tiles still to make (a resume skips finished ones), in order.
    std::vector<std::size_t> todo;
    std::uint64_t done = 0, points = 0;
    for (std::size_t t = 0; t < run.tileCount(); ++t) {
        if (run.tileDone(t)) {
            ++done;
        } else if (run.tileSettings().maxTiles == 0 || todo.size() < run.tileSettings().maxTiles) {
            todo.push_back(t);
        }
    }
    std::size_t next = 0;
    int working = gSize - 1;
    bool failed = false;
    std::vector<std::int64_t> made(static_cast<std::size_t>(gSize), 0);  // tiles per rank
    Report& report = run.report();
    // Answers one worker's request: records its result, then sends its next tile, or -1 to
    // stop it (no tiles left, or a rank failed).
    auto serve = [&](int source) {
        long long message[2];
        MPI_Recv(message, 2, MPI_LONG_LONG, source, kTagRequest, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        if (message[0] == kFailed) {
            int length = 0;
            MPI_Status es;
            MPI_Probe(source, kTagError, MPI_COMM_WORLD, &es);
            MPI_Get_count(&es, MPI_CHAR, &length);
            std::string text(static_cast<std::size_t>(length), '\0');
            MPI_Recv(text.data(), length, MPI_CHAR, source, kTagError, MPI_COMM_WORLD,
                     MPI_STATUS_IGNORE);
            if (!failed) {
                category = message[1];
                what = "rank " + std::to_string(source) + ": " + text;
            }
            failed = true;
        } else if (message[1] >= 0) {
            ++done;
            ++made[static_cast<std::size_t>(source)];
            points += run.tilePoints(static_cast<std::size_t>(message[1]));
            run.progress("tiles", done, run.tileCount(), points);
        }
        long long tile = -1;
        if (!failed && next < todo.size()) tile = static_cast<long long>(todo[next++]);
        MPI_Send(&tile, 1, MPI_LONG_LONG, source, kTagTile, MPI_COMM_WORLD);
        if (tile < 0) --working;
    };
    {
        ScopedStage stage(report, "tiles");
        run.startStage();
        // Every worker's first tile in rank order, so that each has work whenever there are
        // as many tiles as workers, however their start-up times differ; then whoever asks.
        for (int r = 1; r < gSize; ++r) serve(r);
        while (working > 0) {
            MPI_Status status;
            MPI_Probe(MPI_ANY_SOURCE, kTagRequest, MPI_COMM_WORLD, &status);
            serve(status.MPI_SOURCE);
        }
    }
    std::string perRank = "[";
    for (std::size_t r = 0; r < made.size(); ++r) {
        perRank += (r ? "," : "") + std::to_string(made[r]);
    }
    report.setSection("tiles_per_rank", perRank + "]");
    report.setCount("tiles", static_cast<std::int64_t>(run.tileCount()));
    report.setCount("tiles_done", static_cast<std::int64_t>(done));
    report.setCount("ranks", gSize);
    if (failed) rethrow(category, what);
    if (done < run.tileCount()) return false;
    run.merge();
    return true;
}

#else

bool runTilesMpi(TileRun&) {
    throw Error("this vdbrecon was built without MPI");
}

#endif

}  // namespace detail

}  // namespace vdbrecon
