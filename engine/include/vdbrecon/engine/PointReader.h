#pragma once
/// @file PointReader.h
/// @brief Streaming readers for point files: PLY, XYZ/PTS/TXT/CSV, LAS 1.0–1.4 (and LAZ / COPC,
/// LASzip-compressed LAS) and PCD 0.7.
///
/// A reader parses the header when opened and then hands out points in batches of a size the
/// caller chooses, so memory never depends on the file. Coordinates are parsed in double and
/// batches carry world coordinates; PointCloud converts them to its local frame.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "vdbrecon/base/Types.h"

namespace vdbrecon {

class InputFile;

enum class PointFormat { Ply, Text, Las, Pcd };

/// @brief Display name: "PLY", "XYZ text", "LAS", "PCD".
const char* pointFormatName(PointFormat format);

struct ReadOptions {
    /// Drop points with a NaN or infinite coordinate (counted in skippedInvalid()) instead of
    /// refusing the file.
    bool skipInvalid = false;
    /// Keep only the points inside this box, world coordinates, its faces included (the rest
    /// are counted in skippedOutside()). A COPC file reads only the octree nodes that meet it.
    std::optional<BBoxd> box;
};

/// @brief Which optional attributes a file provides.
struct PointAttributes {
    bool normals = false;
    bool colors = false;
    bool intensity = false;
    bool classification = false;
    bool labels = false;
};

/// @brief What the header of a point file says.
struct PointFileInfo {
    std::filesystem::path path;
    PointFormat format = PointFormat::Ply;
    std::string encoding;                         ///< e.g. "binary_little_endian", "ascii"
    std::optional<std::uint64_t> declaredPoints;  ///< count stated by the header, if any
    PointAttributes attributes;
    std::vector<std::string> properties;  ///< per-point fields in file order
    std::optional<Vec3d> sensorOrigin;    ///< e.g. a PCD VIEWPOINT's translation
    std::optional<Vec3d> originHint;      ///< a good local origin (LAS minimum, PLY offset)
    std::optional<BBoxd> declaredBounds;  ///< world bounds the header states (LAS)
    std::vector<std::pair<std::string, std::string>> facts;  ///< header facts for `info`
};

/// @brief A batch of points in world coordinates; an attribute array is empty when the file
/// has no such attribute, else sized like positions.
struct PointBatch {
    std::vector<Vec3d> positions;
    std::vector<Vec3f> normals;
    std::vector<Rgb8> colors;
    std::vector<std::uint16_t> intensities;
    std::vector<std::uint8_t> classifications;
    std::vector<std::int32_t> labels;

    std::size_t size() const { return positions.size(); }
    void clear();

    /// @brief Calls @p f on every per-point array, as PointCloud::forEachArray does.
    template <typename F>
    void forEachArray(F&& f) {
        f(positions);
        f(normals);
        f(colors);
        f(intensities);
        f(classifications);
        f(labels);
    }
};

/// @brief Base of the format readers. Not thread-safe; one reader per file and thread.
class PointReader {
public:
    virtual ~PointReader() = default;

    const PointFileInfo& info() const { return mInfo; }

    /// @brief Reads up to @p maxPoints (must be > 0) valid points into @p batch, which is
    /// cleared first; with ReadOptions::box, only points inside it.
    /// @return the number of points read; 0 once the file is exhausted.
    /// @throw InputError for malformed data (naming the byte offset or line) and, unless
    /// ReadOptions::skipInvalid, for the first point with a non-finite coordinate.
    std::size_t read(PointBatch& batch, std::size_t maxPoints);

    /// @brief Points dropped so far for non-finite coordinates (only with skipInvalid).
    std::uint64_t skippedInvalid() const { return mSkippedInvalid; }
    /// @brief Points dropped so far by the format's convention for "no return" (a PCD
    /// organized cloud's NaN points). Always skipped, never an error.
    std::uint64_t skippedNoReturn() const { return mSkippedNoReturn; }
    /// @brief Points dropped so far for lying outside ReadOptions::box (not counting those of
    /// COPC nodes that were never read).
    std::uint64_t skippedOutside() const { return mSkippedOutside; }

protected:
    PointReader(PointFileInfo info, ReadOptions options)
        : mInfo(std::move(info)), mOptions(std::move(options)) {}

    /// @brief The format's own read(): up to @p maxPoints points, the box not applied.
    virtual std::size_t readBatch(PointBatch& batch, std::size_t maxPoints) = 0;

    /// @brief Deals with a point that has a non-finite coordinate: counts it when
    /// skipInvalid is set, otherwise throws an InputError naming point @p index (0-based,
    /// file order) and @p where (line or byte offset).
    void rejectInvalid(std::uint64_t index, const std::string& where);

    static bool finite(const Vec3d& p);

    PointFileInfo mInfo;
    ReadOptions mOptions;
    std::uint64_t mSkippedInvalid = 0;
    std::uint64_t mSkippedNoReturn = 0;
    std::uint64_t mSkippedOutside = 0;
};

/// @brief Recognizes the format of @p path from its first bytes, then from its extension
/// (.ply, .las, .laz, .pcd, .xyz, .xyzn, .pts, .txt, .csv, .asc). LAZ and COPC are LAS.
/// @throw InputError for unknown formats.
/// @throw IoError when the file cannot be opened.
PointFormat detectPointFormat(const std::filesystem::path& path);

/// @brief Opens @p path with the reader for its format and parses the header.
/// @throw InputError, IoError as detectPointFormat() and the header parsers.
std::unique_ptr<PointReader> openPointReader(const std::filesystem::path& path,
                                             const ReadOptions& options = {});

/// @brief Opens the reader for the format of @p input (an open file or bytes in memory),
/// recognized as detectPointFormat() does from its first bytes and its name's extension.
/// @throw InputError, IoError as openPointReader(path).
std::unique_ptr<PointReader> openPointReader(std::unique_ptr<InputFile> input,
                                             const ReadOptions& options = {});

}  // namespace vdbrecon
