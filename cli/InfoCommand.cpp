// vdbrecon info FILE: what a point, mesh or .vdb file holds.
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/engine/FileSummary.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon::cli {

namespace {

// Every grid of a .vdb file: name, class, value type, voxel size, active voxels, leaf nodes,
// world bounds, memory, metadata.
void printVdb(const std::filesystem::path& path, bool json) {
    const std::vector<VdbGridInfo> grids = describeVdbFile(path);
    if (json) {
        nlohmann::ordered_json j;
        j["file"] = path.string();
        j["grids"] = nlohmann::ordered_json::array();
        for (const VdbGridInfo& g : grids) {
            nlohmann::ordered_json meta = nlohmann::ordered_json::object();
            for (const auto& [k, v] : g.metadata) meta[k] = v;
            j["grids"].push_back(
                {{"name", g.name},
                 {"class", g.gridClass},
                 {"value_type", g.valueType},
                 {"voxel_size", {g.voxelSize[0], g.voxelSize[1], g.voxelSize[2]}},
                 {"active_voxels", g.activeVoxels},
                 {"leaf_nodes", g.leafNodes},
                 {"bounds_min",
                  {g.worldBounds.min()[0], g.worldBounds.min()[1], g.worldBounds.min()[2]}},
                 {"bounds_max",
                  {g.worldBounds.max()[0], g.worldBounds.max()[1], g.worldBounds.max()[2]}},
                 {"memory_bytes", g.memoryBytes},
                 {"metadata", meta}});
        }
        std::cout << j.dump(2) << "\n";
        return;
    }
    std::printf("file:        %s\nkind:        OpenVDB volume, %zu grid%s\n", path.string().c_str(),
                grids.size(), grids.size() == 1 ? "" : "s");
    for (const VdbGridInfo& g : grids) {
        std::printf("\ngrid:        %s (%s, %s)\n", g.name.c_str(), g.gridClass.c_str(),
                    g.valueType.c_str());
        std::printf(
            "voxel size:  %.6g\nactive:      %llu voxels in %llu leaf nodes, %.1f MB in memory\n",
            g.voxelSize[0], static_cast<unsigned long long>(g.activeVoxels),
            static_cast<unsigned long long>(g.leafNodes), static_cast<double>(g.memoryBytes) / 1e6);
        std::printf("bounds min:  (%.3f, %.3f, %.3f)\nbounds max:  (%.3f, %.3f, %.3f)\n",
                    g.worldBounds.min()[0], g.worldBounds.min()[1], g.worldBounds.min()[2],
                    g.worldBounds.max()[0], g.worldBounds.max()[1], g.worldBounds.max()[2]);
        for (const auto& [k, v] : g.metadata)
            std::printf("  %-22s %s\n", (k + ":").c_str(), v.c_str());
    }
}

}  // namespace

Command addInfoCommand(CLI::App& app) {
    struct Options {
        std::string input;
        bool json = false;
        bool skipInvalid = false;
        std::string box;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "info",
        "Print kind, counts, bounding box, properties and header facts of a point "
        "cloud (PLY, XYZ/PTS/TXT/CSV, LAS/LAZ/COPC, PCD) or mesh (PLY, OBJ, STL); the grids of a "
        ".vdb file");
    sub->add_option("file", o->input, "Input file")->required();
    sub->add_flag("--json", o->json, "Print JSON instead of text");
    addBoxOption(sub, o->box);
    sub->add_flag("--skip-invalid", o->skipInvalid,
                  "Count points with NaN/Inf coordinates instead of refusing the file");
    return {sub, [o] {
                if (std::filesystem::path(o->input).extension() == ".vdb") {
                    printVdb(o->input, o->json);
                    return 0;
                }
                ReadOptions options;
                options.skipInvalid = o->skipInvalid;
                options.box = parseBox(o->box);
                const FileSummary s = summarizeFile(o->input, options);
                if (o->json) {
                    std::cout << summaryJson(s) << "\n";
                } else {
                    printSummary(std::cout, s);
                }
                return 0;
            }};
}

}  // namespace vdbrecon::cli
