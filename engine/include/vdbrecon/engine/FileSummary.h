#pragma once
/// @file FileSummary.h
/// @brief What `vdbrecon info` tells about a file: kind, format, counts, bounds, attributes
/// and header facts. Point files are streamed (constant memory); meshes are loaded.

#include <cstdint>
#include <filesystem>
#include <optional>

#include "vdbrecon/base/Types.h"
#include "vdbrecon/engine/PointReader.h"

namespace vdbrecon {

struct FileSummary {
    enum class Kind { PointCloud, Mesh };
    Kind kind = Kind::PointCloud;
    std::filesystem::path path;
    std::uint64_t fileBytes = 0;
    std::string format;  ///< e.g. "PLY binary_little_endian", "LAS 1.2 point format 3", "OBJ"
    BBoxd bounds;        ///< world coordinates; empty for a file without points
    double readSeconds = 0.0;

    // Point clouds.
    std::optional<PointFileInfo> points;
    std::uint64_t pointCount = 0;  ///< valid points read
    std::uint64_t skippedInvalid = 0;
    std::uint64_t skippedNoReturn = 0;

    // Meshes.
    std::uint64_t vertexCount = 0;
    std::uint64_t triangleCount = 0;
    bool meshHasNormals = false;
    bool meshHasSegments = false;
};

/// @brief Whether @p path is a mesh (OBJ, STL, or PLY with a non-empty face element); only
/// a PLY header is read.
/// @throw InputError, IoError for an unreadable PLY header.
bool isMeshFile(const std::filesystem::path& path);

/// @brief Reads @p path completely and summarizes it: a mesh when isMeshFile(), else a point
/// cloud. A file with zero points is summarized, not refused.
/// @throw InputError, IoError as the readers.
FileSummary summarizeFile(const std::filesystem::path& path, const ReadOptions& options = {});

}  // namespace vdbrecon
