#pragma once
/// @file LocalFrame.h
/// @brief The rule by which every cloud, mesh and tile picks its double-precision origin.
/// Georeferenced coordinates (UTM easting ~6e5 m, northing ~5e6 m) do not fit float; all
/// geometry is stored as float offsets from a double origin instead.

#include <cmath>

#include "vdbrecon/base/Types.h"

namespace vdbrecon {

/// @brief The largest offset from the origin within which a float offset lies within 2^-11
/// units of its double value (0.49 mm in metres): below 8,192 = 2^13 floats are 2^-10 units
/// (0.98 mm) apart or closer, and rounding moves a value by at most half of that. The one
/// precision rule of the project: clouds, meshes and tiles all keep to it.
constexpr double kFloatSafeMagnitude = 8192.0;

/// @brief Origin for data whose first point is @p first: zero when the point is already near
/// zero (data stays in its own coordinates and float files stay float), otherwise the point
/// rounded down to whole units, so offsets are short and the origin prints exactly.
inline Vec3d chooseOrigin(const Vec3d& first) {
    const bool small = std::abs(first[0]) < kFloatSafeMagnitude &&
                       std::abs(first[1]) < kFloatSafeMagnitude &&
                       std::abs(first[2]) < kFloatSafeMagnitude;
    if (small) return {0.0, 0.0, 0.0};
    return {std::floor(first[0]), std::floor(first[1]), std::floor(first[2])};
}

/// @brief Whether @p origin is exactly zero (no offset to apply or to write).
inline bool isZeroOrigin(const Vec3d& origin) {
    return origin[0] == 0.0 && origin[1] == 0.0 && origin[2] == 0.0;
}

}  // namespace vdbrecon
