// Marching cubes benchmark (not a test): vdbrecon's extractor against OpenVDB's
// tools::volumeToMesh (adaptivity 0), side by side in one process on the same grids, at 1 and
// 2 threads, ours with linear and with fitted vertices (reconstruct's default), and with the
// labels-only rule for ambiguous cubes (MeshTopology::Fast) against the default exact one. Prints
// active voxels per second for each, the ratios, and peak memory growth. Each is timed twice:
// into new output (a new mesh; new vectors for volumeToMesh), which pays the first touch of its
// pages, and into the output of the previous repeat (extractSurface() into a mesh; the same
// vectors for volumeToMesh, which clears and resizes them), as a loop over many grids would.
//
// Usage: vdbrecon_mc_bench [WORK_DIR] [REPEATS]
//   Grids: a level-set sphere of radius 400 voxels, and a city scene (the demo scene's
//   points splatted with tools::particlesToSdf, voxel 3.6 cm, ~52 M active voxels), cached
//   in WORK_DIR.
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/ParticlesToLevelSet.h>
#include <openvdb/tools/VolumeToMesh.h>

#include "BenchSupport.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/mesh/MarchingCubes.h"
#include "vdbrecon/volume/VdbIo.h"

namespace {

// Peak resident memory since the last reset (Linux: clear_refs 5 resets VmHWM).
void resetPeak() {
    std::ofstream("/proc/self/clear_refs") << "5";
}
double peakMiB() {
    return vdbrecon::bench::statusMiB("VmHWM:");
}
double rssMiB() {
    return vdbrecon::bench::statusMiB("VmRSS:");
}

struct Sample {
    double seconds;
    double peakGrowthMiB;
};

Sample timeOnce(int threads, const std::function<void()>& work) {
    tbb::task_arena arena(threads);
    const double before = rssMiB();
    resetPeak();
    const auto t0 = std::chrono::steady_clock::now();
    arena.execute(work);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return {s, peakMiB() - before};
}

// Memory growth is largest on the first run; later runs reuse what the allocator kept.
double largest(const std::vector<double>& v) {
    return *std::max_element(v.begin(), v.end());
}

void bench(const std::string& name, const openvdb::FloatGrid& grid, int repeats) {
    const double voxels = static_cast<double>(grid.activeVoxelCount());
    std::printf("\n%s: %.1f M active voxels, %zu leaves\n", name.c_str(), voxels / 1e6,
                static_cast<std::size_t>(grid.tree().leafCount()));
    std::printf("%-8s %-22s %10s %14s %12s %16s\n", "threads", "extractor", "seconds", "Mvoxels/s",
                "+peak MiB", "output");
    double ours1 = 0, ours2 = 0;
    for (int threads : {1, 2}) {
        std::vector<double> ourTimes, vdbTimes, ourPeak, vdbPeak, fitTimes, fitPeak, fastTimes;
        std::vector<double> ourReusedTimes, vdbReusedTimes;
        std::size_t ourTris = 0, fastTris = 0, vdbQuads = 0, vdbTris = 0;
        // The outputs that the reused runs write into, kept across repeats.
        vdbrecon::TriangleMesh kept;
        std::vector<openvdb::Vec3s> keptPoints;
        std::vector<openvdb::Vec3I> keptTris;
        std::vector<openvdb::Vec4I> keptQuads;
        for (int r = 0; r < repeats + 1; ++r) {
            // Reused outputs: the first repeat fills them, and only the later ones count.
            const Sample ar = timeOnce(threads, [&] { vdbrecon::extractSurface(grid, kept); });
            const Sample br = timeOnce(threads, [&] {
                openvdb::tools::volumeToMesh(grid, keptPoints, keptTris, keptQuads, 0.0, 0.0);
            });
            if (r == 0) continue;
            ourReusedTimes.push_back(ar.seconds);
            vdbReusedTimes.push_back(br.seconds);
            // Alternate the two so that machine noise hits both alike.
            vdbrecon::TriangleMesh mesh;
            // The first fresh output after the reused runs costs more than the others (the
            // kernel finds fewer free huge pages beside the kept outputs): an untimed extraction
            // takes that, so that no timed run below depends on its place in the order.
            mesh = vdbrecon::extractSurface(grid);
            mesh = {};
            // The labels-only rule for ambiguous cubes (MeshTopology::Fast), linear vertices,
            // before or after the default exact one by turns.
            vdbrecon::MarchingCubesSettings fast;
            fast.topology = vdbrecon::MeshTopology::Fast;
            auto runFast = [&] {
                const Sample q =
                    timeOnce(threads, [&] { mesh = vdbrecon::extractSurface(grid, fast); });
                fastTris = mesh.triangleCount();
                mesh = {};
                fastTimes.push_back(q.seconds);
            };
            if (r % 2) runFast();
            const Sample a = timeOnce(threads, [&] { mesh = vdbrecon::extractSurface(grid); });
            ourTris = mesh.triangleCount();
            mesh = {};
            if (r % 2 == 0) runFast();
            // reconstruct's default placement (VertexPlacement::Fitted), the same triangles.
            vdbrecon::MarchingCubesSettings fitted;
            fitted.vertices = vdbrecon::VertexPlacement::Fitted;
            const Sample f =
                timeOnce(threads, [&] { mesh = vdbrecon::extractSurface(grid, fitted); });
            mesh = {};
            fitTimes.push_back(f.seconds);
            fitPeak.push_back(f.peakGrowthMiB);

            std::vector<openvdb::Vec3s> points;
            std::vector<openvdb::Vec3I> tris;
            std::vector<openvdb::Vec4I> quads;
            const Sample b = timeOnce(threads, [&] {
                openvdb::tools::volumeToMesh(grid, points, tris, quads, 0.0, 0.0);
            });
            vdbQuads = quads.size();
            vdbTris = tris.size();
            ourTimes.push_back(a.seconds);
            vdbTimes.push_back(b.seconds);
            ourPeak.push_back(a.peakGrowthMiB);
            vdbPeak.push_back(b.peakGrowthMiB);
        }
        const double o = vdbrecon::bench::median(ourTimes), v = vdbrecon::bench::median(vdbTimes);
        std::printf("%-8d %-22s %10.3f %14.1f %12.0f %10zu tris+normals\n", threads, "vdbrecon", o,
                    voxels / o / 1e6, largest(ourPeak), ourTris);
        const double fit = vdbrecon::bench::median(fitTimes);
        std::printf("%-8d %-22s %10.3f %14.1f %12.0f %10zu tris+normals\n", threads,
                    "vdbrecon fitted", fit, voxels / fit / 1e6, largest(fitPeak), ourTris);
        const double fast = vdbrecon::bench::median(fastTimes);
        std::printf("%-8d %-22s %10.3f %14.1f %12s %10zu tris+normals\n", threads,
                    "vdbrecon fast topology", fast, voxels / fast / 1e6, "", fastTris);
        std::printf("%-8d %-22s %10.3f %14.1f %12.0f %10zu quads, %zu tris\n", threads,
                    "openvdb volumeToMesh", v, voxels / v / 1e6, largest(vdbPeak), vdbQuads,
                    vdbTris);
        std::printf(
            "%-8d ratio vdbrecon / volumeToMesh (voxels per second): %.2fx (fitted %.2fx)\n",
            threads, v / o, v / fit);
        const double oReused = vdbrecon::bench::median(ourReusedTimes),
                     vReused = vdbrecon::bench::median(vdbReusedTimes);
        std::printf("%-8d %-22s %10.3f %14.1f %12s %10zu tris+normals\n", threads,
                    "vdbrecon, reused mesh", oReused, voxels / oReused / 1e6, "",
                    kept.triangleCount());
        std::printf("%-8d %-22s %10.3f %14.1f %12s %10zu quads\n", threads, "volumeToMesh, reused",
                    vReused, voxels / vReused / 1e6, "", keptQuads.size());
        std::printf("%-8d ratio with reused output: %.2fx\n", threads, vReused / oReused);
        std::printf("%-8d exact topology / fast topology (time): %.3f\n", threads, o / fast);
        (threads == 1 ? ours1 : ours2) = o;
    }
    std::printf("vdbrecon speed-up from 1 to 2 threads: %.2fx\n", ours1 / ours2);
}

}  // namespace

int main(int argc, char** argv) {
    const std::filesystem::path work = argc > 1 ? argv[1] : "/tmp/vdbrecon-bench";
    const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 3;
    std::filesystem::create_directories(work);
    vdbrecon::initializeOpenVdb();

    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        400.0f, openvdb::Vec3f(0.25f, 0.5f, 0.75f), 1.0f, 3.0f);
    bench("sphere r=400 voxels", *sphere, repeats);
    sphere.reset();

    const auto scenePath = work / "mc_bench_scene_36mm.vdb";
    openvdb::FloatGrid::Ptr scene;
    if (std::filesystem::exists(scenePath)) {
        scene = openvdb::GridBase::grid<openvdb::FloatGrid>(vdbrecon::readVdbFile(scenePath).at(0));
    } else {
        std::printf("\nbuilding the scene grid (cached in %s) ...\n", scenePath.string().c_str());
        vdbrecon::DemoSceneSettings s;
        s.pointCount = 6'000'000;
        s.origin = {0, 0, 0};
        s.noise = 0.005;
        const vdbrecon::PointCloud cloud = vdbrecon::generateDemoScene(s);
        const double voxel = 0.036;
        scene = openvdb::FloatGrid::create(static_cast<float>(3 * voxel));
        scene->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
        scene->setGridClass(openvdb::GRID_LEVEL_SET);
        scene->setName("scene");
        // Radius 1.6 voxels: ParticlesToLevelSet skips particles under 1.5 voxels.
        openvdb::tools::particlesToSdf(vdbrecon::bench::Particles{cloud, 1.6 * voxel}, *scene);
        if (scene->activeVoxelCount() == 0) {
            std::fprintf(stderr, "the scene grid came out empty\n");
            return 1;
        }
        vdbrecon::writeVdbFile({scene}, scenePath);
    }
    bench("city scene (particlesToSdf, voxel 3.6 cm)", *scene, repeats);
    std::printf("\nprocess peak RSS: %.0f MiB\n", peakMiB());
    return 0;
}
