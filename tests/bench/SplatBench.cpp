// Splatting benchmark (not a test): vdbrecon's oriented splat against OpenVDB's
// tools::particlesToSdf (sphere union) on the same generated city points, same voxel size and
// band, in one process; the speed-up is p2sdf's time over ours at the same thread count.
// Usage: vdbrecon_splat_bench [POINTS...] (default 1000000 10000000)
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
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
    for (int i = 1; i < argc; ++i) sizes.push_back(std::strtoull(argv[i], nullptr, 10));
    if (sizes.empty()) sizes = {1'000'000, 10'000'000};
    vdbrecon::initializeOpenVdb();
    std::printf("%-10s %-8s %-14s %12s %14s %14s %8s\n", "points", "threads", "splat", "seconds",
                "Mpoints/s", "active voxels", "speed-up");
    for (std::uint64_t n : sizes) {
        vdbrecon::DemoSceneSettings s;
        s.pointCount = n;
        s.origin = {0, 0, 0};
        const vdbrecon::PointCloud cloud = vdbrecon::generateDemoScene(s);
        vdbrecon::SplatSettings splat;
        splat.voxelSize = vdbrecon::estimateSpacing(cloud);
        for (int threads : {1, 2}) {
            tbb::task_arena arena(threads);
            openvdb::FloatGrid::Ptr theirs;
            const double b = seconds([&] {
                arena.execute([&] {
                    theirs = openvdb::FloatGrid::create(static_cast<float>(splat.bandVoxels * splat.voxelSize));
                    theirs->setTransform(openvdb::math::Transform::createLinearTransform(splat.voxelSize));
                    theirs->setGridClass(openvdb::GRID_LEVEL_SET);
                    // 1.6 voxels: ParticlesToLevelSet skips particles under 1.5 voxels.
                    openvdb::tools::particlesToSdf(vdbrecon::bench::Particles{cloud, 1.6 * splat.voxelSize}, *theirs);
                });
            });
            std::printf("%-10llu %-8d %-14s %12.3f %14.2f %14llu %8s\n", static_cast<unsigned long long>(n),
                        threads, "p2sdf", b, static_cast<double>(n) / b / 1e6,
                        static_cast<unsigned long long>(theirs->activeVoxelCount()), "");
            theirs.reset();
            // The default support R = W + 1, and R = W (a third less work, noisier on noisy data).
            for (const double radius : {0.0, splat.bandVoxels}) {
                vdbrecon::SplatSettings run = splat;
                run.radiusVoxels = radius;
                openvdb::FloatGrid::Ptr ours;
                const double a = seconds([&] {
                    arena.execute([&] { ours = vdbrecon::splatPoints(cloud.positions, cloud.normals, cloud.origin, run); });
                });
                std::printf("%-10llu %-8d %-14s %12.3f %14.2f %14llu %7.2fx\n", static_cast<unsigned long long>(n),
                            threads, radius > 0 ? "vdbrecon R=W" : "vdbrecon", a, static_cast<double>(n) / a / 1e6,
                            static_cast<unsigned long long>(ours->activeVoxelCount()), b / a);
            }
        }
    }
    return 0;
}
