#pragma once
// Private: dropping points from structure-of-arrays point data (clouds and reader batches).

#include <cstddef>
#include <cstdint>
#include <vector>

namespace vdbrecon::detail {

/// Keeps values[i] where keep[i] is set, in order. An empty array (an attribute the points
/// lack) stays empty; any other must be as long as keep.
template <typename T>
void keepMarked(std::vector<T>& values, const std::vector<std::uint8_t>& keep) {
    if (values.empty()) return;
    std::size_t out = 0;
    for (std::size_t i = 0; i < values.size(); ++i) {
        if (keep[i]) values[out++] = values[i];
    }
    values.resize(out);
}

}  // namespace vdbrecon::detail
