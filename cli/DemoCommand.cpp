// vdbrecon demo [-o DIR]: runs the main job on the embedded default sample, so a fresh
// checkout shows what the tool does without any input file.
#include <iostream>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/FileSummary.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/volume/Error.h"

namespace vdbrecon::cli {

Command addDemoCommand(CLI::App& app) {
    struct Options {
        std::string outDir = "vdbrecon-demo";
        std::uint64_t points = DemoSceneSettings{}.pointCount;
        std::uint64_t seed = DemoSceneSettings{}.seed;
        double noise = DemoSceneSettings{}.noise;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "demo", "Generate the embedded sample (a georeferenced city block and a sphere, "
                "sampled with noise), write it, read it back and summarize it");
    sub->add_option("-o,--output", o->outDir, "Output folder (created if missing)")
        ->capture_default_str();
    sub->add_option("--points", o->points, "Number of points to sample")
        ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{2'000'000'000}))
        ->capture_default_str();
    sub->add_option("--seed", o->seed, "Random seed")->capture_default_str();
    sub->add_option("--noise", o->noise, "Noise along the normal, metres")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    return {sub, [o] {
                const std::filesystem::path dir = o->outDir;
                std::error_code ec;
                std::filesystem::create_directories(dir, ec);
                if (ec) throw IoError(dir, "cannot create folder: " + ec.message());
                Report report;
                DemoSceneSettings settings;
                settings.pointCount = o->points;
                settings.seed = o->seed;
                settings.noise = o->noise;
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
                report.setCount("points", static_cast<std::int64_t>(cloud.size()));
                const FileSummary summary = summarizeFile(points);
                report.addStage("read_back", summary.readSeconds);
                printSummary(std::cout, summary);
                const std::filesystem::path reportPath = dir / "demo_report.json";
                writeReport(report, reportPath);
                printWarnings(report);
                std::cout << "\noutputs:\n  points: " << points.string()
                          << "\n  report: " << reportPath.string() << "\n";
                return 0;
            }};
}

}  // namespace vdbrecon::cli
