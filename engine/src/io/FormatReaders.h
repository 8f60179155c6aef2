#pragma once
// Private: one factory per point format; openPointReader() dispatches to them.

#include <filesystem>
#include <memory>

#include "vdbrecon/engine/PointReader.h"

namespace vdbrecon::detail {

std::unique_ptr<PointReader> openPlyPoints(const std::filesystem::path& path,
                                           const ReadOptions& options);
std::unique_ptr<PointReader> openTextPoints(const std::filesystem::path& path,
                                            const ReadOptions& options);
std::unique_ptr<PointReader> openLasPoints(const std::filesystem::path& path,
                                           const ReadOptions& options);
std::unique_ptr<PointReader> openPcdPoints(const std::filesystem::path& path,
                                           const ReadOptions& options);

/// LZF decompression (the format of liblzf, used by PCD binary_compressed).
/// @p out must hold exactly @p outSize bytes; the data must decode to exactly that many.
/// @return false for corrupt data (a back-reference before the start, a run past the end of
/// input or output, or a size mismatch).
bool lzfDecompress(const unsigned char* in, std::size_t inSize, unsigned char* out,
                   std::size_t outSize);

}  // namespace vdbrecon::detail
