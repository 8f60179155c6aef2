#pragma once
// Exact point-to-triangle distances over a uniform grid of triangles: `vdbrecon check`'s
// distances (MeshCheck.cpp) and simplification's error bound (Simplify.cpp).

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <span>
#include <utility>
#include <vector>

namespace vdbrecon::detail {

struct D3 {
    double x, y, z;
};
inline D3 operator-(const D3& a, const D3& b) {
    return {a.x - b.x, a.y - b.y, a.z - b.z};
}
inline D3 operator+(const D3& a, const D3& b) {
    return {a.x + b.x, a.y + b.y, a.z + b.z};
}
inline D3 operator*(const D3& a, double s) {
    return {a.x * s, a.y * s, a.z * s};
}
inline double dot(const D3& a, const D3& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
inline D3 cross(const D3& a, const D3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double length(const D3& a) {
    return std::sqrt(dot(a, a));
}

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
inline D3 closestOnTriangle(const D3& p, const D3& a, const D3& b, const D3& c) {
    const D3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const D3 bp = p - b;
    const double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
    const D3 cp = p - c;
    const double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    const double denom = 1.0 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

/// Triangles bucketed into a uniform grid of cells, for nearest-triangle queries. Holds
/// views of the points and triangles, which must outlive it.
class TriangleGrid {
public:
    TriangleGrid(std::span<const D3> points, std::span<const std::array<std::uint32_t, 3>> tris)
        : mPoints(points), mTris(tris) {
        for (const D3& p : points) {
            mMin = {std::min(mMin.x, p.x), std::min(mMin.y, p.y), std::min(mMin.z, p.z)};
            mMax = {std::max(mMax.x, p.x), std::max(mMax.y, p.y), std::max(mMax.z, p.z)};
        }
        const D3 ext = mMax - mMin;
        const double volume =
            std::max(ext.x, 1e-12) * std::max(ext.y, 1e-12) * std::max(ext.z, 1e-12);
        // About two triangles per cell for a surface: cells ~ T, side from the box's volume,
        // but never thinner than the box's largest side over 1024.
        const double cells = std::max<double>(1.0, static_cast<double>(tris.size()));
        mCell = std::max(std::cbrt(volume / cells), std::max({ext.x, ext.y, ext.z}) / 1024.0);
        if (mCell <= 0) mCell = 1.0;
        mDims = {dim(ext.x), dim(ext.y), dim(ext.z)};
        std::vector<std::uint32_t> count(cellCount() + 1, 0);
        forEachCell([&](std::size_t, std::size_t cell) { ++count[cell + 1]; });
        std::partial_sum(count.begin(), count.end(), count.begin());
        mStart = count;
        mItems.resize(count.back());
        forEachCell([&](std::size_t t, std::size_t cell) {
            mItems[count[cell]++] = static_cast<std::uint32_t>(t);
        });
    }

    /// Distance from p to the nearest triangle (infinity without triangles); that triangle's
    /// index into @p nearest when given (the first of equals in cell order).
    double distance(const D3& p, std::size_t* nearest = nullptr) const {
        if (mTris.empty()) return std::numeric_limits<double>::infinity();
        const std::array<long, 3> c = {clampCell(p.x, mMin.x, 0), clampCell(p.y, mMin.y, 1),
                                       clampCell(p.z, mMin.z, 2)};
        // Distance from p to the grid box, which bounds what cells far away can offer.
        const D3 outside = {std::max({mMin.x - p.x, 0.0, p.x - mMax.x}),
                            std::max({mMin.y - p.y, 0.0, p.y - mMax.y}),
                            std::max({mMin.z - p.z, 0.0, p.z - mMax.z})};
        const double toBox = length(outside);
        double best = std::numeric_limits<double>::infinity();
        const long maxRing = std::max({mDims[0], mDims[1], mDims[2]});
        for (long r = 0; r <= maxRing; ++r) {
            for (long x = c[0] - r; x <= c[0] + r; ++x) {
                for (long y = c[1] - r; y <= c[1] + r; ++y) {
                    for (long z = c[2] - r; z <= c[2] + r; ++z) {
                        if (std::max({std::labs(x - c[0]), std::labs(y - c[1]),
                                      std::labs(z - c[2])}) != r)
                            continue;
                        if (x < 0 || y < 0 || z < 0 || x >= mDims[0] || y >= mDims[1] ||
                            z >= mDims[2])
                            continue;
                        const std::size_t cell = index(x, y, z);
                        for (std::uint32_t k = mStart[cell]; k < mStart[cell + 1]; ++k) {
                            const auto& t = mTris[mItems[k]];
                            const D3 q =
                                closestOnTriangle(p, mPoints[t[0]], mPoints[t[1]], mPoints[t[2]]);
                            const double d = length(p - q);
                            if (d < best) {
                                best = d;
                                if (nearest) *nearest = mItems[k];
                            }
                        }
                    }
                }
            }
            // A cell beyond ring r is r cells or more from p's (clamped) cell along some axis,
            // beyond the box's side where p is outside it along that axis, and no nearer than
            // the box along the others: at least hypot(toBox, r cells) from p. (toBox + r
            // cells is no bound: off the box's corner, those two gaps lie across each other.)
            if (best <= std::hypot(toBox, static_cast<double>(r) * mCell)) break;
        }
        return best;
    }

private:
    long dim(double extent) const {
        return std::max<long>(1, static_cast<long>(std::ceil(extent / mCell)) + 1);
    }
    std::size_t cellCount() const {
        return static_cast<std::size_t>(mDims[0] * mDims[1] * mDims[2]);
    }
    std::size_t index(long x, long y, long z) const {
        return static_cast<std::size_t>((x * mDims[1] + y) * mDims[2] + z);
    }
    long clampCell(double v, double lo, int axis) const {
        return std::clamp(static_cast<long>(std::floor((v - lo) / mCell)), 0L, mDims[axis] - 1);
    }
    template <typename F>
    void forEachCell(F f) const {
        for (std::size_t t = 0; t < mTris.size(); ++t) {
            const D3 &a = mPoints[mTris[t][0]], &b = mPoints[mTris[t][1]],
                     &c = mPoints[mTris[t][2]];
            const long x0 = clampCell(std::min({a.x, b.x, c.x}), mMin.x, 0),
                       x1 = clampCell(std::max({a.x, b.x, c.x}), mMin.x, 0);
            const long y0 = clampCell(std::min({a.y, b.y, c.y}), mMin.y, 1),
                       y1 = clampCell(std::max({a.y, b.y, c.y}), mMin.y, 1);
            const long z0 = clampCell(std::min({a.z, b.z, c.z}), mMin.z, 2),
                       z1 = clampCell(std::max({a.z, b.z, c.z}), mMin.z, 2);
            for (long x = x0; x <= x1; ++x)
                for (long y = y0; y <= y1; ++y)
                    for (long z = z0; z <= z1; ++z) f(t, index(x, y, z));
        }
    }

    std::span<const D3> mPoints;
    std::span<const std::array<std::uint32_t, 3>> mTris;
    D3 mMin{1e300, 1e300, 1e300}, mMax{-1e300, -1e300, -1e300};
    double mCell = 1.0;
    std::array<long, 3> mDims{1, 1, 1};
    std::vector<std::uint32_t> mStart, mItems;
};

/// Triangles bucketed into the occupied cells of an unbounded uniform grid whose cells are
/// about twice the triangles' mean edge, for "is any triangle within r" queries with r of
/// about that size or less: a surface mesh in a large box has few triangles per cell, where a
/// dense grid of as many cells as triangles would hold hundreds. Holds views of the points and
/// triangles, which must outlive it.
class SparseTriangleGrid {
public:
    SparseTriangleGrid(std::span<const D3> points,
                       std::span<const std::array<std::uint32_t, 3>> tris)
        : mPoints(points), mTris(tris), mPlanes(tris.size()), mBoxes(tris.size()) {
        double edges = 0.0;
        for (std::size_t t = 0; t < tris.size(); ++t) {
            const D3 &a = points[tris[t][0]], &b = points[tris[t][1]], &c = points[tris[t][2]];
            const D3 n = cross(b - a, c - a);
            const double l = length(n);
            mPlanes[t] = l > 0.0 ? Plane{n * (1.0 / l), dot(n, a) / l} : Plane{{0, 0, 0}, 0.0};
            mBoxes[t] = {
                D3{std::min({a.x, b.x, c.x}), std::min({a.y, b.y, c.y}), std::min({a.z, b.z, c.z})},
                D3{std::max({a.x, b.x, c.x}), std::max({a.y, b.y, c.y}),
                   std::max({a.z, b.z, c.z})}};
            edges += length(b - a) + length(c - b) + length(a - c);
        }
        mCell = tris.empty() ? 1.0 : 2.0 * edges / (3.0 * static_cast<double>(tris.size()));
        if (!(mCell > 0.0)) mCell = 1.0;
        std::vector<std::pair<std::uint64_t, std::uint32_t>> pairs;
        pairs.reserve(4 * tris.size());
        for (std::size_t t = 0; t < tris.size(); ++t) {
            const auto& [lo, hi] = mBoxes[t];
            const long x0 = cellOf(lo.x), x1 = cellOf(hi.x), y0 = cellOf(lo.y), y1 = cellOf(hi.y),
                       z0 = cellOf(lo.z), z1 = cellOf(hi.z);
            for (long x = x0; x <= x1; ++x)
                for (long y = y0; y <= y1; ++y)
                    for (long z = z0; z <= z1; ++z)
                        pairs.push_back({key(x, y, z), static_cast<std::uint32_t>(t)});
        }
        std::sort(pairs.begin(), pairs.end());
        mItems.resize(pairs.size());
        std::size_t cells = 0;
        for (std::size_t i = 0; i < pairs.size(); ++i) {
            cells += i == 0 || pairs[i].first != pairs[i - 1].first;
            mItems[i] = pairs[i].second;
        }
        // Open addressing, at most half full: a cell's items in one probe or two.
        mMask = std::bit_ceil(2 * cells + 1) - 1;
        mSlots.assign(mMask + 1, Slot{kEmpty, 0, 0});
        for (std::size_t i = 0; i < pairs.size();) {
            std::size_t end = i + 1;
            while (end < pairs.size() && pairs[end].first == pairs[i].first) ++end;
            std::size_t h = hash(pairs[i].first) & mMask;
            while (mSlots[h].key != kEmpty) h = (h + 1) & mMask;
            mSlots[h] = {pairs[i].first, static_cast<std::uint32_t>(i),
                         static_cast<std::uint32_t>(end)};
            i = end;
        }
    }

    /// Whether triangle @p t lies within @p radius of p.
    bool near(const D3& p, double radius, std::size_t t) const {
        // The triangle's box and its plane are no farther than the triangle.
        const auto& [lo, hi] = mBoxes[t];
        if (p.x < lo.x - radius || p.x > hi.x + radius || p.y < lo.y - radius ||
            p.y > hi.y + radius || p.z < lo.z - radius || p.z > hi.z + radius)
            return false;
        const Plane& plane = mPlanes[t];
        if (std::abs(dot(plane.normal, p) - plane.offset) > radius) return false;
        const auto& c = mTris[t];
        return length(p - closestOnTriangle(p, mPoints[c[0]], mPoints[c[1]], mPoints[c[2]])) <=
               radius;
    }

    /// Distance from p to triangle @p t.
    double distanceTo(const D3& p, std::size_t t) const {
        const auto& c = mTris[t];
        return length(p - closestOnTriangle(p, mPoints[c[0]], mPoints[c[1]], mPoints[c[2]]));
    }

    /// Whether some triangle lies within @p radius of p; with @p found, the index of one that
    /// does goes there. The cells are visited in shells of growing distance from p's own, so
    /// that a large radius costs little where a triangle is near: the box of cells a radius of
    /// many cells covers is mostly empty.
    bool within(const D3& p, double radius, std::size_t* found = nullptr) const {
        const long x0 = cellOf(p.x - radius), x1 = cellOf(p.x + radius);
        const long y0 = cellOf(p.y - radius), y1 = cellOf(p.y + radius);
        const long z0 = cellOf(p.z - radius), z1 = cellOf(p.z + radius);
        const long cx = cellOf(p.x), cy = cellOf(p.y), cz = cellOf(p.z);
        const long shells = std::max({cx - x0, x1 - cx, cy - y0, y1 - cy, cz - z0, z1 - cz});
        auto cell = [&](long x, long y, long z) {
            const std::uint64_t k = key(x, y, z);
            std::size_t h = hash(k) & mMask;
            while (mSlots[h].key != kEmpty && mSlots[h].key != k) h = (h + 1) & mMask;
            if (mSlots[h].key != k) return false;
            for (std::uint32_t i = mSlots[h].begin; i < mSlots[h].end; ++i) {
                if (!near(p, radius, mItems[i])) continue;
                if (found) *found = mItems[i];
                return true;
            }
            return false;
        };
        for (long s = 0; s <= shells; ++s) {
            // The cells at Chebyshev distance s from p's, within the radius' box.
            for (long x = std::max(x0, cx - s); x <= std::min(x1, cx + s); ++x) {
                for (long y = std::max(y0, cy - s); y <= std::min(y1, cy + s); ++y) {
                    const bool side = x == cx - s || x == cx + s || y == cy - s || y == cy + s;
                    if (side) {
                        for (long z = std::max(z0, cz - s); z <= std::min(z1, cz + s); ++z) {
                            if (cell(x, y, z)) return true;
                        }
                    } else {
                        if (cz - s >= z0 && cell(x, y, cz - s)) return true;
                        if (s > 0 && cz + s <= z1 && cell(x, y, cz + s)) return true;
                    }
                }
            }
        }
        return false;
    }

private:
    struct Plane {
        D3 normal;  // unit, or zero for a degenerate triangle
        double offset;
    };
    long cellOf(double v) const { return static_cast<long>(std::floor(v / mCell)); }
    // 21 bits a coordinate, offset to be positive: 2 million cells a side.
    static std::uint64_t key(long x, long y, long z) {
        auto bits = [](long v) { return static_cast<std::uint64_t>(v + (1L << 20)) & 0x1fffff; };
        return bits(x) << 42 | bits(y) << 21 | bits(z);
    }

    std::span<const D3> mPoints;
    std::span<const std::array<std::uint32_t, 3>> mTris;
    std::vector<Plane> mPlanes;
    std::vector<std::pair<D3, D3>> mBoxes;  // each triangle's bounds
    double mCell = 1.0;
    struct Slot {
        std::uint64_t key;
        std::uint32_t begin, end;  // the cell's range of mItems
    };
    static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};  // no key is all ones
    static std::uint64_t hash(std::uint64_t k) {
        k ^= k >> 33;
        k *= 0xff51afd7ed558ccdULL;
        return k ^ (k >> 33);
    }
    std::vector<Slot> mSlots;
    std::size_t mMask = 0;
    std::vector<std::uint32_t> mItems;  // triangles, by cell
};

}  // namespace vdbrecon::detail
