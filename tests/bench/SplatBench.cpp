// Splatting benchmark (not a test): vdbrecon's oriented splat against OpenVDB's
// tools::particlesToSdf (sphere union) on the same generated city points, same voxel size and
// band, in one process; the speed-up is p2sdf's time over ours at the same thread count, in
// the same run. Each (points, threads) is run REPEATS times (default 3), alternating the two,
// and the medians are printed last.
// Usage: vdbrecon_splat_bench [--repeat REPEATS] [POINTS...] (default 1000000 10000000)
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include <openvdb/tools/ParticlesToLevelSet.h>

#include "BenchSupport.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/Reconstruct.h"
#include "vdbrecon/volume/Splat.h"
#include "vdbrecon/volume/VdbIo.h"

namespace {

double seconds(const std::function<void()>& f) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
    std::vector<std::uint64_t> sizes;
    int repeats = 3;
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--repeat") == 0 && i + 1 < argc) {
            repeats = std::max(1, std::atoi(argv[++i]));
        } else {
            sizes.push_back(std::strtoull(argv[i], nullptr, 10));
        }
    }
    if (sizes.empty()) sizes = {1'000'000, 10'000'000};
    vdbrecon::initializeOpenVdb();
    std::printf("%-10s %-8s %-5s %-14s %12s %14s %14s %8s\n", "points", "threads", "run", "splat",
                "seconds", "Mpoints/s", "active voxels", "speed-up");
    auto row = [](std::uint64_t n, int threads, const char* run, const char* splat, double s,
                  std::uint64_t voxels, double speedUp) {
        std::printf("%-10llu %-8d %-5s %-14s %12.3f %14.2f %14llu",
                    static_cast<unsigned long long>(n), threads, run, splat, s,
                    static_cast<double>(n) / s / 1e6, static_cast<unsigned long long>(voxels));
        if (speedUp > 0) std::printf(" %7.2fx", speedUp);
        std::printf("\n");
    };
    for (std::uint64_t n : sizes) {
        vdbrecon::DemoSceneSettings s;
        s.pointCount = n;
        s.origin = {0, 0, 0};
        const vdbrecon::PointCloud cloud = vdbrecon::generateDemoScene(s);
        vdbrecon::SplatSettings splat;
        splat.voxelSize = vdbrecon::estimateSpacing(cloud);
        // The default support R = W + 1.5, and R = W (a third less work, noisier on noisy data).
        const double radii[2] = {0.0, splat.bandVoxels};
        const char* names[2] = {"vdbrecon", "vdbrecon R=W"};
        for (int threads : {1, 2}) {
            tbb::task_arena arena(threads);
            std::vector<double> theirTimes, ourTimes[2], speedUps[2];
            std::uint64_t theirVoxels = 0, ourVoxels[2] = {};
            // Each run: particlesToSdf, then ours right after it (with the memory it freed),
            // then ours with R = W.
            for (int r = 0; r < repeats; ++r) {
                const std::string run = std::to_string(r + 1);
                openvdb::FloatGrid::Ptr theirs;
                const double b = seconds([&] {
                    arena.execute([&] {
                        theirs = openvdb::FloatGrid::create(
                            static_cast<float>(splat.bandVoxels * splat.voxelSize));
                        theirs->setTransform(
                            openvdb::math::Transform::createLinearTransform(splat.voxelSize));
                        theirs->setGridClass(openvdb::GRID_LEVEL_SET);
                        // 1.6 voxels: ParticlesToLevelSet skips particles under 1.5 voxels.
                        openvdb::tools::particlesToSdf(
                            vdbrecon::bench::Particles{cloud, 1.6 * splat.voxelSize}, *theirs);
                    });
                });
                theirVoxels = theirs->activeVoxelCount();
                theirs.reset();
                theirTimes.push_back(b);
                row(n, threads, run.c_str(), "p2sdf", b, theirVoxels, 0);
                for (int k = 0; k < 2; ++k) {
                    vdbrecon::SplatSettings settings = splat;
                    settings.radiusVoxels = radii[k];
                    openvdb::FloatGrid::Ptr ours;
                    const double a = seconds([&] {
                        arena.execute([&] {
                            ours = vdbrecon::splatPoints(cloud.positions, cloud.normals,
                                                         cloud.origin, settings);
                        });
                    });
                    ourVoxels[k] = ours->activeVoxelCount();
                    ourTimes[k].push_back(a);
                    speedUps[k].push_back(b / a);
                    row(n, threads, run.c_str(), names[k], a, ourVoxels[k], b / a);
                }
            }
            // Medians: of the times, and of each run's speed-up (a ratio within one run).
            row(n, threads, "med", "p2sdf", vdbrecon::bench::median(theirTimes), theirVoxels, 0);
            for (int k = 0; k < 2; ++k) {
                row(n, threads, "med", names[k], vdbrecon::bench::median(ourTimes[k]), ourVoxels[k],
                    vdbrecon::bench::median(speedUps[k]));
            }
        }
    }
    return 0;
}
