// vdbrecon info FILE: what a point or mesh file holds.
#include <iostream>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/engine/FileSummary.h"

namespace vdbrecon::cli {

Command addInfoCommand(CLI::App& app) {
    struct Options {
        std::string input;
        bool json = false;
        bool skipInvalid = false;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "info", "Print kind, counts, bounding box, properties and header facts of a point "
                "cloud (PLY, XYZ/PTS/TXT/CSV, LAS, PCD) or mesh (PLY, OBJ, STL)");
    sub->add_option("file", o->input, "Input file")->required();
    sub->add_flag("--json", o->json, "Print JSON instead of text");
    sub->add_flag("--skip-invalid", o->skipInvalid,
                  "Count points with NaN/Inf coordinates instead of refusing the file");
    return {sub, [o] {
                ReadOptions options;
                options.skipInvalid = o->skipInvalid;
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
