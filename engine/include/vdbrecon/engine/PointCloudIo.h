#pragma once
/// @file PointCloudIo.h
/// @brief Whole-file point cloud reading into a PointCloud, and the PLY point writer.

#include <filesystem>

#include "vdbrecon/engine/PointCloud.h"
#include "vdbrecon/engine/PointReader.h"
#include "vdbrecon/engine/Report.h"

namespace vdbrecon {

/// @brief Reads every point of @p path (streamed in batches) into a cloud whose origin is
/// the file's origin hint, else its first point, by chooseOrigin().
///
/// Adds to @p report the stage "read", the counts "points_read", "bytes_per_point",
/// "points_skipped_invalid" and "points_skipped_no_return", and a warning when the cloud is
/// too large for millimetre precision in one local frame. An empty result is not an error here:
/// commands that need points check for it.
/// @throw InputError, IoError as openPointReader() and PointReader::read().
PointCloud readPointCloud(const std::filesystem::path& path, const ReadOptions& options,
                          Report& report);

/// @brief The local origin of the cloud read from a file with header @p info whose first
/// point is @p first: the header's hint, else the first point, by chooseOrigin(). Whatever
/// reads a file's points (whole or in tiles) takes its frame from here.
Vec3d cloudOrigin(const PointFileInfo& info, const Vec3d& first);

/// @brief Warns on @p report when points reach @p extent units (largest |offset|) from their
/// local origin, beyond which float offsets lose millimetre precision.
void warnBeyondFloatRange(Report& report, double extent);

/// @brief Writes @p cloud as a binary little-endian PLY: `x y z` (float when the origin is
/// zero, else double world coordinates, exact either way), then `nx ny nz` (float),
/// `red green blue` (uchar), `intensity` (ushort), `classification` (uchar) and
/// `segment` (int) for the attributes present. The file appears only when complete.
/// @throw InputError for an inconsistent cloud; IoError when writing fails.
void writePointCloudPly(const PointCloud& cloud, const std::filesystem::path& path);

}  // namespace vdbrecon
