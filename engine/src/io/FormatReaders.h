#pragma once
// Private: one factory per point format; openPointReader() dispatches to them.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <vector>

#include "vdbrecon/base/InputFile.h"
#include "vdbrecon/engine/PointReader.h"

namespace vdbrecon::detail {

/// @brief An attribute value as the integer type that stores it: clamped to the type's range,
/// then truncated; NaN gives @p ifNaN. Files hold any number (NaN, 1e300) in any field, and a
/// float-to-integer conversion of a value out of range is undefined.
template <typename T>
T clampedCast(double v, T ifNaN = T{0}) {
    if (std::isnan(v)) return ifNaN;
    constexpr double lo = static_cast<double>(std::numeric_limits<T>::lowest());
    constexpr double hi = static_cast<double>(std::numeric_limits<T>::max());
    return static_cast<T>(std::clamp(v, lo, hi));
}

std::unique_ptr<PointReader> openPlyPoints(std::unique_ptr<InputFile> file,
                                           const ReadOptions& options);
std::unique_ptr<PointReader> openTextPoints(std::unique_ptr<InputFile> file,
                                            const ReadOptions& options);
std::unique_ptr<PointReader> openLasPoints(std::unique_ptr<InputFile> file,
                                           const ReadOptions& options);
std::unique_ptr<PointReader> openPcdPoints(std::unique_ptr<InputFile> file,
                                           const ReadOptions& options);

/// LAZ chunks of more points than this are decoded alone, this many points at a time.
constexpr std::uint32_t kLazStepPoints = 1u << 20;

/// @brief Every point record of a LAS or LAZ file, as uncompressed LAS bytes (record length
/// each, extra bytes included), read as the LAS reader reads them: LAZ through its chunk
/// table, several chunks at once, and chunks of more than @p stepPoints points (tests make it
/// small) in steps of that many. For the tests and the decoder's benchmark.
/// @throw InputError, IoError as openPointReader().
std::vector<unsigned char> readLasRecords(const std::filesystem::path& path,
                                          std::uint32_t stepPoints = kLazStepPoints);

/// LZF decompression (the format of liblzf, used by PCD binary_compressed).
/// @p out must hold exactly @p outSize bytes; the data must decode to exactly that many.
/// @return false for corrupt data (a back-reference before the start, a run past the end of
/// input or output, or a size mismatch).
bool lzfDecompress(const unsigned char* in, std::size_t inSize, unsigned char* out,
                   std::size_t outSize);

}  // namespace vdbrecon::detail
