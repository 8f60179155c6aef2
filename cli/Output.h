#pragma once
// Terminal rendering shared by the subcommands.

#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string>

#include "vdbrecon/engine/FileSummary.h"
#include "vdbrecon/engine/Report.h"
#include "vdbrecon/engine/Tiles.h"

namespace vdbrecon::cli {

/// Human-readable summary of a file, as `vdbrecon info` prints it.
void printSummary(std::ostream& out, const FileSummary& summary);
/// The same summary as a JSON object.
std::string summaryJson(const FileSummary& summary);
/// Prints the report's warnings to stderr, one "warning: ..." line each.
void printWarnings(const Report& report);
/// Writes the report's JSON to @p path (atomically) when @p path is not empty.
void writeReport(const Report& report, const std::filesystem::path& path);

/// Progress of a tiled run on stderr: a bar redrawn in place on a terminal (tiles done of
/// all, points/s, time left), otherwise a plain line every ten seconds and at each stage's end.
std::function<void(const TileProgress&)> tileProgressPrinter();

}  // namespace vdbrecon::cli
