// vdbrecon demo [-o DIR]: runs the main job on the embedded default sample, so a fresh
// checkout shows what the tool does without any input file.
#include <cstdio>
#include <iostream>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/FileSummary.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/engine/Reconstruct.h"

namespace vdbrecon::cli {

namespace {

struct DemoOptions {
    std::string outDir = "vdbrecon-demo";
    std::uint64_t points = DemoSceneSettings{}.pointCount;
    std::uint64_t seed = DemoSceneSettings{}.seed;
    double noise = DemoSceneSettings{}.noise;
    int threads = 0;
    bool noPreview = false;
    std::uint64_t city = 0;
};

// --city: the synthetic city streamed to a .ply file.
void writeCity(const DemoOptions& o) {
    if (std::filesystem::path(o.outDir).extension() != ".ply") {
        throw InputError(o.outDir, "--city writes a .ply file: give -o CITY.ply");
    }
    DemoCitySettings city;
    city.pointCount = o.city;
    city.seed = o.seed;
    city.noise = o.noise;
    std::uint64_t reported = 0;
    const std::uint64_t blocks =
        writeDemoCity(o.outDir, city, [&](std::uint64_t done, std::uint64_t all) {
            // About ten progress lines for a long run.
            if (done == all || done * 10 / all > reported) {
                reported = done * 10 / all;
                std::fprintf(stderr, "city: %llu of %llu blocks\n",
                             static_cast<unsigned long long>(done),
                             static_cast<unsigned long long>(all));
            }
        });
    std::printf("wrote %s: %llu points in %llu blocks of 60 m\n", o.outDir.c_str(),
                static_cast<unsigned long long>(o.city), static_cast<unsigned long long>(blocks));
}

// The demo scene: its points written, summarized and reconstructed.
void runDemo(const DemoOptions& o) {
    const std::filesystem::path dir = o.outDir;
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw IoError(dir, "cannot create folder: " + ec.message());
    Report report;
    DemoSceneSettings settings;
    settings.pointCount = o.points;
    settings.seed = o.seed;
    settings.noise = o.noise;
    PointCloud cloud;
    {
        ScopedStage stage(report, "generate");
        cloud = generateDemoScene(settings);
    }
    const std::filesystem::path points = dir / "demo_points.ply";
    {
        ScopedStage stage(report, "write");
        writePointCloudPly(cloud, points);
    }
    const FileSummary summary = summarizeFile(points);
    printSummary(std::cout, summary);
    const std::filesystem::path mesh = dir / "demo_mesh.ply";
    const std::filesystem::path vdb = dir / "demo_surface.vdb";
    ReconstructSettings reconstruct;
    reconstruct.threads = o.threads;
    ReconstructOutputs outputs;
    outputs.mesh = mesh;
    outputs.vdb = vdb;
    if (!o.noPreview) outputs.preview = dir / "preview.png";
    reconstructToFiles(points, reconstruct, outputs, report);
    const std::filesystem::path reportPath = dir / "demo_report.json";
    writeReport(report, reportPath);
    printWarnings(report);
    std::printf(
        "\nreconstructed %lld points at voxel %.3f m: %lld active voxels, "
        "%lld vertices, %lld triangles\n",
        static_cast<long long>(report.count("points")), report.value("voxel_size"),
        static_cast<long long>(report.count("active_voxels")),
        static_cast<long long>(report.count("vertices")),
        static_cast<long long>(report.count("triangles")));
    std::cout << "\noutputs:\n  points: " << points.string() << "\n  mesh:   " << mesh.string()
              << "\n  volume: " << vdb.string() << "\n  report: " << reportPath.string() << "\n";
    if (!o.noPreview) std::cout << "  preview: " << outputs.preview.string() << "\n";
}

}  // namespace

Command addDemoCommand(CLI::App& app) {
    auto o = std::make_shared<DemoOptions>();
    CLI::App* sub = app.add_subcommand(
        "demo",
        "Reconstruct the embedded sample (a georeferenced city block and a sphere, "
        "sampled with noise): writes its points, mesh, level set and report");
    sub->add_option("-o,--output", o->outDir, "Output folder (created if missing)")
        ->capture_default_str();
    sub->add_option("--points", o->points, "Number of points to sample")
        ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{2'000'000'000}))
        ->capture_default_str();
    sub->add_option("--seed", o->seed, "Random seed")->capture_default_str();
    sub->add_option("--noise", o->noise, "Noise along the normal, metres")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    sub->add_option("--threads", o->threads, "Worker threads (0: all cores)")
        ->check(threadCount())
        ->capture_default_str();
    sub->add_flag("--no-preview", o->noPreview, "Do not write preview.png");
    sub->add_option(
           "--city", o->city,
           "Instead: stream a synthetic city of this many points (demo blocks on a grid, one in "
           "memory at a time) to the .ply file given by -o, and stop")
        ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{1} << 40));
    return {sub, [o] {
                if (o->city > 0) {
                    writeCity(*o);
                } else {
                    runDemo(*o);
                }
                return 0;
            }};
}

}  // namespace vdbrecon::cli
