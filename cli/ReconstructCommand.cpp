// vdbrecon splat IN -o OUT.vdb and vdbrecon reconstruct IN -o OUT.{ply,obj,stl}.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <sstream>
#include <vector>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/Reconstruct.h"
#include "vdbrecon/engine/Tiles.h"

namespace vdbrecon::cli {

namespace {

struct Options {
    std::string input, output, vdb, report, orient = "auto", method = "oriented",
                                            compression = "blosc";
    bool half = false, local = false, noPreview = false, allowEmpty = false;
    ReconstructSettings settings;
    bool skipInvalid = false, keepGaps = false;
    std::string box;
    TileSettings tiles;
    std::string memoryLimit, workDir;
};

void addCommonOptions(CLI::App* sub, Options& o) {
    sub->add_option("input", o.input, "Input point file (PLY, XYZ/PTS/CSV, LAS/LAZ/COPC, PCD)")
        ->required();
    sub->add_option("--voxel", o.settings.voxelSize,
                    "Voxel size, world units (default: the mean point spacing)")
        ->check(positiveFinite());
    sub->add_option("--band", o.settings.bandVoxels, "Narrow-band half-width, voxels")
        ->check(CLI::Range(1.0, 64.0))
        ->capture_default_str();
    sub->add_option("--radius", o.settings.radiusVoxels,
                    "Splat support radius, voxels (default: band + 1.5; with --method spheres, the "
                    "sphere radius, "
                    "default 1.5)");
    sub->add_option("--core", o.settings.coreVoxels,
                    "Splat core radius, voxels: where the samples are clean, the surface follows "
                    "those within it instead of averaging over the support (0: off; oriented "
                    "method)")
        ->check(CLI::Range(0.0, 64.0))
        ->capture_default_str();
    sub->add_option("--stretch", o.settings.stretch,
                    "Where the samples are sparse or noisy, the splat's support and band grow up "
                    "to this multiple, so that the surface does not break into islands there (1: "
                    "off; oriented method)")
        ->check(CLI::Range(1.0, 8.0))
        ->capture_default_str();
    addOrientOptions(sub, o.orient, o.settings);
    sub->add_option("--outliers", o.settings.outlierStd,
                    "Remove statistical outliers: mean distance to the -k nearest over the cloud's "
                    "mean by more "
                    "than this many standard deviations (e.g. 2; default off)")
        ->check(CLI::NonNegativeNumber);
    sub->add_option("--downsample", o.settings.downsampleCellSize,
                    "Keep one point per cell of this size, world units (default off)")
        ->check(CLI::NonNegativeNumber);
    sub->add_option("--method", o.method,
                    "oriented (tangent planes of oriented points) or spheres (OpenVDB's sphere "
                    "union: no normals needed, two walls per sheet)")
        ->check(CLI::IsMember({"oriented", "spheres"}))
        ->capture_default_str();
    sub->add_option("--fill-holes", o.settings.fillHolesVoxels,
                    "Close holes up to this many voxels across (oriented method; open edges grow "
                    "by up to half of it)")
        ->check(CLI::Range(0.0, 64.0))
        ->capture_default_str();
    sub->add_option("--smooth", o.settings.smoothSteps,
                    "Mean-curvature smoothing steps on the level set")
        ->check(CLI::Range(0, 100))
        ->capture_default_str();
    sub->add_flag("--segment", o.settings.segment,
                  "One grid and mesh part per planar cluster (see segment) plus one for the rest; "
                  "triangles carry their cluster id");
    addSegmentOptions(sub, o.settings.segmentation);
    sub->add_option("--vdb-compression", o.compression, ".vdb compression")
        ->check(CLI::IsMember({"blosc", "zip", "none"}))
        ->capture_default_str();
    sub->add_flag("--half", o.half, "Store the .vdb grids as half floats (about half the size)");
    sub->add_flag("--allow-empty", o.allowEmpty,
                  "Write the outputs even when the surface is empty (else exit code 8, nothing "
                  "written)");
    sub->add_flag("--local", o.local,
                  "Write the .vdb grids at the local origin, with the georeferenced offset as "
                  "metadata world_offset "
                  "(default: in the grids' transform, at the true coordinates)");
    sub->add_flag("--skip-invalid", o.skipInvalid, "Drop points with NaN/Inf coordinates");
    addBoxOption(sub, o.box);
    sub->add_option("--report", o.report, "Write a JSON report of the run to this file");
}

ReconstructOutputs outputsOf(const Options& o, const std::string& mesh, const std::string& vdb) {
    ReconstructOutputs out;
    out.mesh = mesh;
    out.vdb = vdb;
    out.vdbCompression = o.compression == "zip"    ? VdbCompression::Zip
                         : o.compression == "none" ? VdbCompression::None
                                                   : VdbCompression::Blosc;
    out.vdbHalf = o.half;
    out.vdbLocal = o.local;
    out.allowEmpty = o.allowEmpty;
    return out;
}

void printSummaryLine(const Report& report) {
    std::printf("%lld points -> voxel %.6g, %lld active voxels -> %lld vertices, %lld triangles\n",
                static_cast<long long>(report.count("points")), report.value("voxel_size"),
                static_cast<long long>(report.count("active_voxels")),
                static_cast<long long>(report.count("vertices")),
                static_cast<long long>(report.count("triangles")));
}

}  // namespace

void addOrientOptions(CLI::App* sub, std::string& orient, ReconstructSettings& settings) {
    sub->add_option("--orient", orient,
                    "Normal orientation: auto (file normals; else estimated, toward the file's "
                    "sensor if any, else propagated), keep, up, propagate, sensor or sensor:x,y,z")
        ->capture_default_str();
    sub->add_option("-k,--neighbours", settings.neighbours,
                    "Neighbours for normal estimation (files without normals)")
        ->check(CLI::Range(3, 256))
        ->capture_default_str();
    sub->add_option("--threads", settings.threads, "Worker threads (0: all cores)")
        ->check(threadCount())
        ->capture_default_str();
}

void addBoxOption(CLI::App* sub, std::string& text) {
    sub->add_option("--box", text,
                    "Read only the points in this box, world units: xmin,ymin,xmax,ymax (any z) "
                    "or xmin,ymin,zmin,xmax,ymax,zmax; a COPC file reads only the octree nodes "
                    "that meet it");
}

std::optional<BBoxd> parseBox(const std::string& text) {
    if (text.empty()) return std::nullopt;
    std::vector<double> v;
    std::istringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        std::size_t used = 0;
        double d = 0;
        try {
            d = std::stod(item, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used == 0 || used != item.size() || std::isnan(d)) {
            v.clear();
            break;
        }
        v.push_back(d);
    }
    if (v.size() != 4 && v.size() != 6) {
        throw InputError::ofSetting("box",
                                    "expected xmin,ymin,xmax,ymax or "
                                    "xmin,ymin,zmin,xmax,ymax,zmax, got '" +
                                        text + "'");
    }
    const double inf = std::numeric_limits<double>::infinity();
    BBoxd box;
    box.min = v.size() == 4 ? Vec3d{v[0], v[1], -inf} : Vec3d{v[0], v[1], v[2]};
    box.max = v.size() == 4 ? Vec3d{v[2], v[3], inf} : Vec3d{v[3], v[4], v[5]};
    for (int a = 0; a < 3; ++a) {
        if (!(box.min[a] <= box.max[a])) {
            throw InputError::ofSetting("box", "its minimum exceeds its maximum: '" + text + "'");
        }
    }
    return box;
}

void parseOrientation(const std::string& text, ReconstructSettings& s) {
    if (text == "auto") {
        s.orientation = Orientation::Auto;
    } else if (text == "keep") {
        s.orientation = Orientation::Keep;
    } else if (text == "up") {
        s.orientation = Orientation::Up;
    } else if (text == "propagate") {
        s.orientation = Orientation::Propagate;
    } else if (text.rfind("sensor", 0) == 0) {
        s.orientation = Orientation::Sensor;
        if (text.size() > 6) {
            Vec3d p;
            char c1 = 0, c2 = 0, colon = 0;
            std::istringstream in(text.substr(6));
            if (!(in >> colon >> p[0] >> c1 >> p[1] >> c2 >> p[2]) || colon != ':' || c1 != ',' ||
                c2 != ',') {
                throw InputError::ofSetting("orientation",
                                            "expected sensor:x,y,z, got '" + text + "'");
            }
            s.sensor = p;
        }
    } else {
        throw InputError::ofSetting(
            "orientation",
            "expected auto, keep, up, propagate, sensor or sensor:x,y,z, got '" + text + "'");
    }
}

Command addReconstructCommand(CLI::App& app) {
    auto o = std::make_shared<Options>();
    CLI::App* sub =
        app.add_subcommand("reconstruct",
                           "Points to a mesh: normals (from the file or estimated), a splatted "
                           "narrow-band level set, marching cubes");
    addCommonOptions(sub, *o);
    sub->add_option("-o,--output", o->output, "Output mesh (.ply, .obj or .stl)")->required();
    sub->add_option("--vdb", o->vdb, "Also write the level set to this .vdb file");
    sub->add_flag("--no-preview", o->noPreview, "Do not write preview.png next to the mesh");
    addVerticesOption(sub, o->settings.vertices);
    addTopologyOption(sub, o->settings.topology);
    sub->add_flag("--keep-gaps", o->keepGaps,
                  "Keep the mesh as marching cubes makes it: no removal of pieces of 16 triangles "
                  "or fewer, no filling of holes up to 2 pi R around (R: the support radius)");
    addSimplifyOptions(sub, o->settings.simplify);
    CLI::App* tiling = sub->add_option_group("Tiles", "Inputs larger than memory; see the README");
    tiling
        ->add_option("--tile-size", o->tiles.tileSize,
                     "Process in tiles of this side, world units (default: tiles only when the "
                     "input needs more "
                     "than --memory-limit)")
        ->check(CLI::PositiveNumber);
    tiling->add_option("--memory-limit", o->memoryLimit,
                       "Memory the run may use, e.g. 4G (default: half of this machine's); larger "
                       "inputs are tiled");
    tiling->add_option("--work-dir", o->workDir,
                       "Folder for the tiles' files (default: OUTPUT.tiles; with MPI, on storage "
                       "every rank sees)");
    tiling->add_flag("--resume", o->tiles.resume,
                     "Continue an interrupted tiled run, skipping finished tiles");
    tiling->add_flag("--split-tiles", o->tiles.splitTiles,
                     "One mesh (and .vdb) per tile in STEM_tiles/ with manifest.json, instead of "
                     "one merged mesh");
    tiling->add_option("--max-tiles", o->tiles.maxTiles,
                       "Stop after making this many tiles (exit code 7); --resume continues");
    return {
        sub, [o] {
            parseOrientation(o->orient, o->settings);
            o->settings.method =
                o->method == "spheres" ? SplatMethod::Spheres : SplatMethod::Oriented;
            o->settings.read.skipInvalid = o->skipInvalid;
            o->settings.read.box = parseBox(o->box);
            o->settings.closeGaps = !o->keepGaps;
            if (!o->memoryLimit.empty()) o->tiles.memoryLimit = parseByteSize(o->memoryLimit);
            o->tiles.workDir = o->workDir;
            o->tiles.progress = tileProgressPrinter();
            refuseOverwritingInput(o->input, o->report);
            Report report;
            ReconstructOutputs outputs = outputsOf(*o, o->output, o->vdb);
            if (!o->noPreview)
                outputs.preview = std::filesystem::path(o->output).parent_path() / "preview.png";
            const ReconstructRun run =
                reconstructToFiles(o->input, o->settings, outputs, report, o->tiles);
            if (!run.reports) return 0;
            printWarnings(report);
            writeReport(report, o->report);
            if (!run.complete) {
                std::cout << "stopped after " << report.count("tiles_done") << " of "
                          << report.count("tiles") << " tiles; run again with --resume to finish\n";
                return kExitStopped;
            }
            printSummaryLine(report);
            if (run.tileSize > 0) {
                std::cout << report.count("tiles") << " tiles of " << run.tileSize << "; wrote "
                          << (o->tiles.splitTiles ? report.text("tiles_folder") : o->output)
                          << (o->vdb.empty() || o->tiles.splitTiles ? "" : ", " + o->vdb) << "\n";
            } else {
                std::cout << "wrote " << o->output << (o->vdb.empty() ? "" : ", " + o->vdb)
                          << (o->noPreview ? "" : ", preview.png beside it") << "\n";
            }
            return 0;
        }};
}

Command addSplatCommand(CLI::App& app) {
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand("splat", "Points to a narrow-band level set (.vdb)");
    addCommonOptions(sub, *o);
    sub->add_option("-o,--output", o->output, "Output .vdb file")->required();
    return {sub, [o] {
                parseOrientation(o->orient, o->settings);
                o->settings.method =
                    o->method == "spheres" ? SplatMethod::Spheres : SplatMethod::Oriented;
                o->settings.read.skipInvalid = o->skipInvalid;
                o->settings.read.box = parseBox(o->box);
                if (std::filesystem::path(o->output).extension() != ".vdb") {
                    throw InputError(o->output, "splat writes a .vdb file");
                }
                refuseOverwritingInput(o->input, o->report);
                Report report;
                const ReconstructRun run =
                    reconstructToFiles(o->input, o->settings, outputsOf(*o, {}, o->output), report);
                if (!run.reports) return 0;
                printWarnings(report);
                writeReport(report, o->report);
                printSummaryLine(report);
                std::cout << "wrote " << o->output << "\n";
                return 0;
            }};
}

}  // namespace vdbrecon::cli
