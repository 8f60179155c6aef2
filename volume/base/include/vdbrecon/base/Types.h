#pragma once
/// @file Types.h
/// @brief Plain value types shared by all modules: small fixed vectors and an axis-aligned box.
/// They are aggregates so that arrays of them are contiguous and can be handed to any library.

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

namespace vdbrecon {

using Vec3f = std::array<float, 3>;
using Vec3d = std::array<double, 3>;
using Rgb8 = std::array<std::uint8_t, 3>;

/// @brief Axis-aligned box in double precision; empty until the first expand().
struct BBoxd {
    Vec3d min{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
              std::numeric_limits<double>::infinity()};
    Vec3d max{-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
              -std::numeric_limits<double>::infinity()};

    bool empty() const { return min[0] > max[0]; }

    void expand(const Vec3d& p) {
        for (int a = 0; a < 3; ++a) {
            min[a] = std::min(min[a], p[a]);
            max[a] = std::max(max[a], p[a]);
        }
    }
};

}  // namespace vdbrecon
