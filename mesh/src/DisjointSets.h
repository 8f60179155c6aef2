#pragma once
// Union-find over indices, shared by the mesh module's passes.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

namespace vdbrecon::detail {

/// Union-find with path halving. The smaller index becomes the root, so the roots do not
/// depend on the order of the unions.
template <typename Index = std::uint32_t>
struct DisjointSets {
    std::vector<Index> parent;

    DisjointSets() = default;
    explicit DisjointSets(std::size_t n) { grow(n); }

    /// Adds @p n singletons after the existing elements.
    void grow(std::size_t n) {
        const std::size_t old = parent.size();
        parent.resize(old + n);
        std::iota(parent.begin() + static_cast<std::ptrdiff_t>(old), parent.end(),
                  static_cast<Index>(old));
    }
    Index find(Index x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    }
    void unite(Index a, Index b) {
        a = find(a);
        b = find(b);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
};

}  // namespace vdbrecon::detail
