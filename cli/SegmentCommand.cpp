// vdbrecon segment IN -o LABELS.ply: planar clusters of the points.
#include <cstdio>
#include <iostream>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/engine/Reconstruct.h"

namespace vdbrecon::cli {

namespace {

struct Options {
    std::string input, output, polygons, report, orient = "auto";
    double cell = 0.0;
    ReconstructSettings settings;
    bool skipInvalid = false;
    std::string box;
};

}  // namespace

void addSegmentOptions(CLI::App* sub, SegmentSettings& s) {
    sub->add_option("--angle", s.angleDegrees, "Normals agree within this angle, degrees")
        ->check(CLI::Range(0.1, 89.9))
        ->capture_default_str();
    sub->add_option(
           "--distance", s.distance,
           "Points closer than this are connected, world units (default: 3 x the point spacing)")
        ->check(CLI::NonNegativeNumber);
    sub->add_option(
           "--tolerance", s.tolerance,
           "Distance to a plane that counts as on it, world units (default: the point spacing)")
        ->check(CLI::NonNegativeNumber);
    sub->add_option("--min-points", s.minPoints, "Smallest cluster, points")
        ->check(CLI::Range(std::size_t(3), std::size_t(1) << 40))
        ->capture_default_str();
}

Command addSegmentCommand(CLI::App& app) {
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "segment",
        "Planar clusters: points with similar normals, connected in space and on one plane; "
        "writes the points with a segment id (-1: none)");
    sub->add_option("input", o->input, "Input point file (PLY, XYZ/PTS/CSV, LAS/LAZ/COPC, PCD)")
        ->required();
    sub->add_option("-o,--output", o->output, "Output .ply point file with an int segment property")
        ->required();
    sub->add_option("--polygons", o->polygons,
                    "Also write each cluster's outline polygons, triangulated, as one mesh "
                    "(.ply/.obj/.stl; segment "
                    "ids per triangle) and list the polygons in the report");
    sub->add_option("--cell", o->cell,
                    "Polygon raster cell, world units (default: 2 x the point spacing)")
        ->check(CLI::NonNegativeNumber);
    addSegmentOptions(sub, o->settings.segmentation);
    addOrientOptions(sub, o->orient, o->settings);
    sub->add_flag("--skip-invalid", o->skipInvalid, "Drop points with NaN/Inf coordinates");
    addBoxOption(sub, o->box);
    sub->add_option("--report", o->report, "Write a JSON report (with every cluster) to this file");
    return {sub, [o] {
                parseOrientation(o->orient, o->settings);
                o->settings.read.skipInvalid = o->skipInvalid;
                o->settings.read.box = parseBox(o->box);
                Report report;
                segmentToFiles(o->input, o->settings, {o->output, o->polygons, o->cell}, report);
                printWarnings(report);
                writeReport(report, o->report);
                std::printf(
                    "%lld points -> %lld planar clusters, %lld points unclustered (spacing %.4g, "
                    "distance %.4g, tolerance %.4g)\n",
                    static_cast<long long>(report.count("points")),
                    static_cast<long long>(report.count("clusters")),
                    static_cast<long long>(report.count("unclustered")), report.value("spacing"),
                    report.value("distance"), report.value("tolerance"));
                std::cout << "wrote " << o->output
                          << (o->polygons.empty() ? "" : " and " + o->polygons) << "\n";
                return 0;
            }};
}

Command addHullCommand(CLI::App& app) {
    auto o = std::make_shared<Options>();
    auto convex = std::make_shared<bool>(false), concave = std::make_shared<bool>(false);
    CLI::App* sub = app.add_subcommand("hull",
                                       "Hulls: the 3D convex hull of the points, or the concave "
                                       "planar outline of each planar cluster");
    sub->add_option("input", o->input, "Input point file (PLY, XYZ/PTS/CSV, LAS/LAZ/COPC, PCD)")
        ->required();
    sub->add_option("-o,--output", o->output, "Output mesh (.ply, .obj or .stl)")->required();
    // Exactly one kind: a parse error (exit 1) otherwise.
    CLI::Option_group* kinds = sub->add_option_group("kind", "Which hull (one of them)");
    kinds->add_flag("--convex", *convex, "The convex hull (Qhull), closed and facing outward");
    kinds->add_flag(
        "--concave", *concave,
        "Each planar cluster's outline polygons, triangulated (see segment --polygons)");
    kinds->require_option(1);
    sub->add_option("--cell", o->cell,
                    "Outline raster cell, world units (default: 2 x the point spacing)")
        ->check(CLI::NonNegativeNumber);
    addSegmentOptions(sub, o->settings.segmentation);
    addOrientOptions(sub, o->orient, o->settings);
    sub->add_flag("--skip-invalid", o->skipInvalid, "Drop points with NaN/Inf coordinates");
    addBoxOption(sub, o->box);
    sub->add_option("--report", o->report, "Write a JSON report to this file");
    return {sub, [o, convex, concave] {
                parseOrientation(o->orient, o->settings);
                o->settings.read.skipInvalid = o->skipInvalid;
                o->settings.read.box = parseBox(o->box);
                Report report;
                hullToFiles(o->input, o->settings, *convex ? HullKind::Convex : HullKind::Concave,
                            o->output, o->cell, report);
                printWarnings(report);
                writeReport(report, o->report);
                if (*convex) {
                    std::printf(
                        "%lld points -> convex hull of %lld vertices, %lld triangles, volume %.6g, "
                        "area %.6g\n",
                        static_cast<long long>(report.count("points")),
                        static_cast<long long>(report.count("hull_vertices")),
                        static_cast<long long>(report.count("triangles")), report.value("volume"),
                        report.value("area"));
                } else {
                    std::printf("%lld points -> %lld planar outlines, %lld triangles\n",
                                static_cast<long long>(report.count("points")),
                                static_cast<long long>(report.count("clusters")),
                                static_cast<long long>(report.count("triangles")));
                }
                std::cout << "wrote " << o->output << "\n";
                return 0;
            }};
}

}  // namespace vdbrecon::cli
