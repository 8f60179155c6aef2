#pragma once
/// @file VdbIo.h
/// @brief Reading and writing `.vdb` files, and the one place OpenVDB is initialized.

#include <filesystem>

#include <openvdb/openvdb.h>

namespace vdbrecon {

/// @brief Registers OpenVDB's grid and metadata types. Idempotent and thread-safe; every
/// function of vdbrecon that needs it calls it, so callers never have to.
void initializeOpenVdb();

/// @brief Reads every grid of a `.vdb` file (any tree layout OpenVDB reads), with metadata.
/// @throw IoError when the file cannot be opened; InputError when it is not a valid VDB file.
openvdb::GridPtrVec readVdbFile(const std::filesystem::path& path);

/// @brief Writes @p grids to @p path (Blosc compression where available), atomically.
/// @throw IoError when writing fails.
void writeVdbFile(const openvdb::GridCPtrVec& grids, const std::filesystem::path& path);

}  // namespace vdbrecon
