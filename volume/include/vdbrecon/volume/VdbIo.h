#pragma once
/// @file VdbIo.h
/// @brief Reading and writing `.vdb` files, and the one place OpenVDB is initialized.

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <openvdb/openvdb.h>

#include "vdbrecon/volume/VdbOptions.h"

namespace vdbrecon {

/// @brief Registers OpenVDB's grid and metadata types. Idempotent and thread-safe; every
/// function of vdbrecon that needs it calls it, so callers never have to.
void initializeOpenVdb();

/// @brief Reads every grid of a `.vdb` file (any tree layout OpenVDB reads), with metadata,
/// in name order (OpenVDB's index of a file is by name).
/// @throw IoError when the file cannot be opened; InputError when it is not a valid VDB file.
openvdb::GridPtrVec readVdbFile(const std::filesystem::path& path);

/// @brief Writes @p grids to @p path, atomically. The grids themselves are not modified
/// (half storage is set on shallow copies).
/// @throw IoError when writing fails.
void writeVdbFile(const openvdb::GridCPtrVec& grids, const std::filesystem::path& path,
                  const VdbWriteOptions& options = {});

/// What `vdbrecon info` shows of one grid of a `.vdb` file.
struct VdbGridInfo {
    std::string name, gridClass, valueType;
    openvdb::Vec3d voxelSize{0, 0, 0};
    std::uint64_t activeVoxels = 0, leafNodes = 0, memoryBytes = 0;
    openvdb::BBoxd worldBounds;  ///< of the active voxels, in world coordinates
    std::vector<std::pair<std::string, std::string>> metadata;  ///< name, value as text
};

/// @brief Reads @p path and describes each of its grids.
/// @throw as readVdbFile().
std::vector<VdbGridInfo> describeVdbFile(const std::filesystem::path& path);

}  // namespace vdbrecon
