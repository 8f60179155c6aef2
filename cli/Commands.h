#pragma once
// Each subcommand registers its option table on the app and returns the action to run when
// it was chosen. Actions return the exit code; errors propagate as exceptions to main().

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "vdbrecon/engine/Reconstruct.h"

namespace vdbrecon::cli {

/// Exit code of a tiled run that stopped at --max-tiles (0 .. 6: see main.cpp).
constexpr int kExitStopped = 7;

/// Which allocator serves this process: "mimalloc, large pages" (the default), with ", large
/// pages" left out under VDBRECON_HUGE_PAGES=0 and ", arena" added under VDBRECON_HEAP_ARENA=1,
/// or "system" when malloc is another's (a build without mimalloc, a preloaded allocator or
/// sanitizer). Reports carry it as "heap".
std::string heapPages();
/// The bytes of this process's anonymous memory on transparent huge pages, as the kernel
/// counts them (/proc/self/smaps_rollup; 0 where it has no such file). Reports carry it as
/// "huge_page_bytes": whether the large pages asked for were given.
std::uint64_t hugePageBytes();

/// Option checks shared by the commands: a number > 0 that is finite (not nan or inf), and a
/// thread count in 0 .. detail::kMaxThreads.
CLI::Validator positiveFinite();
CLI::Validator threadCount();
/// --vertices fitted|linear into @p placement, whose value is the default.
CLI::Option* addVerticesOption(CLI::App* sub, VertexPlacement& placement);
CLI::Option* addTopologyOption(CLI::App* sub, MeshTopology& topology);
/// --simplify ERROR[v] and --target-ratio R into @p request.
void addSimplifyOptions(CLI::App* sub, SimplifyRequest& request);

struct Command {
    CLI::App* app;             ///< the subcommand's option table
    std::function<int()> run;  ///< runs it; returns the exit code
};

Command addInfoCommand(CLI::App& app);
Command addConvertCommand(CLI::App& app);
Command addDemoCommand(CLI::App& app);
Command addMeshCommand(CLI::App& app);
Command addCheckCommand(CLI::App& app);
Command addReconstructCommand(CLI::App& app);
Command addSplatCommand(CLI::App& app);
Command addSegmentCommand(CLI::App& app);
Command addHullCommand(CLI::App& app);
Command addRenderCommand(CLI::App& app);

/// The option that sets the library setting @p field (InputError::setting()), e.g.
/// "fillHolesVoxels" -> "--fill-holes"; empty for a setting no option sets.
std::string optionForSetting(const std::string& field);

// Option groups shared by several subcommands.
/// --orient (into @p orient, parsed later by parseOrientation), -k, --threads.
void addOrientOptions(CLI::App* sub, std::string& orient, ReconstructSettings& settings);
/// "auto", "keep", "up", "propagate", "sensor" or "sensor:x,y,z" into settings.orientation
/// (and settings.sensor). @throw InputError for anything else.
void parseOrientation(const std::string& text, ReconstructSettings& settings);
/// --box into @p text, parsed later by parseBox().
void addBoxOption(CLI::App* sub, std::string& text);
/// "xmin,ymin,xmax,ymax" (every z) or "xmin,ymin,zmin,xmax,ymax,zmax", world units; none for
/// an empty @p text. @throw InputError (setting "box") for anything else.
std::optional<BBoxd> parseBox(const std::string& text);
/// --angle, --distance, --tolerance, --min-points.
void addSegmentOptions(CLI::App* sub, SegmentSettings& settings);

}  // namespace vdbrecon::cli
