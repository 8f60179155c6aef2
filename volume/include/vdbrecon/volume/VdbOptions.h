#pragma once
/// @file VdbOptions.h
/// @brief How `.vdb` files are stored; a light header (no OpenVDB) for option tables.

namespace vdbrecon {

enum class VdbCompression {
    Blosc,  ///< the default: fast, and what Houdini and Blender write (zip where OpenVDB lacks
            ///< Blosc)
    Zip,
    None,
};

struct VdbWriteOptions {
    VdbCompression compression = VdbCompression::Blosc;
    bool half = false;  ///< store float grids as 16-bit halves (values within 2^-11 relative)
};

}  // namespace vdbrecon
