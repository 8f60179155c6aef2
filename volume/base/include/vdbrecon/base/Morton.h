#pragma once
/// @file Morton.h
/// @brief Morton (Z-order) keys: three 21-bit coordinates interleaved, so that sorting by key
/// keeps neighbours in space mostly near in order.

#include <cstdint>

namespace vdbrecon {

/// The low 21 bits of @p v spread to every third bit; a key is
/// spreadBits(x) | spreadBits(y) << 1 | spreadBits(z) << 2.
inline std::uint64_t spreadBits(std::uint64_t v) {
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffull;
    v = (v | v << 16) & 0x1f0000ff0000ffull;
    v = (v | v << 8) & 0x100f00f00f00f00full;
    v = (v | v << 4) & 0x10c30c30c30c30c3ull;
    v = (v | v << 2) & 0x1249249249249249ull;
    return v;
}

}  // namespace vdbrecon
