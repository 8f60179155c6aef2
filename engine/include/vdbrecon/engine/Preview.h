#pragma once
/// @file Preview.h
/// @brief `vdbrecon render` and the previews that reconstruct and demo write.

#include <filesystem>
#include <optional>

#include "vdbrecon/engine/RenderOptions.h"
#include "vdbrecon/engine/Report.h"
#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

struct RenderSettings {
    int width = 800, height = 600;
    View view = View::Iso;
    std::optional<ColorMode>
        color;              ///< unset: segment colours where there are segments, else normals
    double isovalue = 0.0;  ///< for .vdb input: 0 ray-casts level sets; other values mesh first
    int threads = 0;        ///< 0: every core
};

/// @brief Renders @p input (a mesh: PLY, OBJ, STL; or a .vdb file from any tool) to @p output
/// (.png or .exr) with a camera fitted to its bounds. A .vdb file whose float grids are all
/// level sets is ray-cast at isovalue 0, grid by grid (segment colours by grid); any other
/// (fog volumes, double grids, another isovalue) is meshed first (as meshVolumeFile() with
/// allGrids). Adds stages "read", "render", "write" and the count "covered_pixels".
/// @throw InputError for unreadable input or a bad extension; IoError when writing fails.
void renderToFile(const std::filesystem::path& input, const RenderSettings& settings,
                  const std::filesystem::path& output, Report& report);

/// @brief The preview of a reconstructed mesh: 800 x 600, iso view, segment colours when the
/// mesh has segments, else normals.
void writePreview(const TriangleMesh& mesh, const std::filesystem::path& output);

}  // namespace vdbrecon
