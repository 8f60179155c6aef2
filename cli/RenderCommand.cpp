// vdbrecon render IN -o OUT.{png,exr}: a preview picture of a mesh or a .vdb file.
#include <cstdio>
#include <iostream>

#include "Commands.h"
#include "Output.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/Preview.h"

namespace vdbrecon::cli {

Command addRenderCommand(CLI::App& app) {
    struct Options {
        std::string input, output, size = "800x600", view = "iso", color, report;
        double isovalue = 0.0;
        int threads = 0;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "render",
        "A picture of a mesh (PLY, OBJ, STL) or .vdb file: PNG (8-bit RGBA) or EXR (half RGBA and "
        "depth Z), camera fitted to the bounds, key light plus ambient");
    sub->add_option("input", o->input, "Mesh or .vdb file")->required();
    sub->add_option("-o,--output", o->output, "Output picture (.png or .exr)")->required();
    sub->add_option("--size", o->size, "Width x height in pixels")->capture_default_str();
    sub->add_option("--view", o->view, "Camera")
        ->check(CLI::IsMember({"iso", "top", "front", "side"}))
        ->capture_default_str();
    sub->add_option(
           "--color", o->color,
           "normal, segment or height (default: segment where there are segments, else normal)")
        ->check(CLI::IsMember({"normal", "segment", "height"}));
    sub->add_option("--isovalue", o->isovalue,
                    ".vdb input: the surface value (0 ray-casts level sets; e.g. 0.5 for fog)");
    sub->add_option("--threads", o->threads, "Worker threads (0: all cores)")->check(threadCount());
    sub->add_option("--report", o->report, "Write a JSON report of the run to this file");
    return {sub, [o] {
                RenderSettings s;
                char x = 0;
                if (std::sscanf(o->size.c_str(), "%d%c%d", &s.width, &x, &s.height) != 3 ||
                    x != 'x' || s.width <= 0 || s.height <= 0 || s.width > 16384 ||
                    s.height > 16384) {
                    throw InputError("--size: expected WIDTHxHEIGHT (1 to 16384 each), got '" +
                                     o->size + "'");
                }
                s.view = o->view == "top"     ? View::Top
                         : o->view == "front" ? View::Front
                         : o->view == "side"  ? View::Side
                                              : View::Iso;
                if (o->color == "normal") s.color = ColorMode::Normal;
                if (o->color == "segment") s.color = ColorMode::Segment;
                if (o->color == "height") s.color = ColorMode::Height;
                s.isovalue = o->isovalue;
                s.threads = o->threads;
                Report report;
                renderToFile(o->input, s, o->output, report);
                printWarnings(report);
                writeReport(report, o->report);
                std::printf("%d x %d pixels, %lld of them on the surface\n", s.width, s.height,
                            static_cast<long long>(report.count("covered_pixels")));
                std::cout << "wrote " << o->output << "\n";
                return 0;
            }};
}

}  // namespace vdbrecon::cli
