#pragma once
/// @file PointCloud.h
/// @brief A point cloud in a local frame: double-precision origin, float offsets, optional
/// per-point attributes in separate arrays.

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "vdbrecon/base/Types.h"

namespace vdbrecon {

struct PointBatch;

/// @brief The float offset of world point @p w from @p origin, as every cloud stores it.
inline Vec3f toLocal(const Vec3d& w, const Vec3d& origin) {
    return {static_cast<float>(w[0] - origin[0]), static_cast<float>(w[1] - origin[1]),
            static_cast<float>(w[2] - origin[2])};
}

/// @brief Points stored as float offsets from a double origin, structure-of-arrays.
///
/// World position of point i is origin + positions[i]. Within kFloatSafeMagnitude (8,192
/// units) of the origin a float offset lies within 0.49 mm of the double position
/// (LocalFrame.h); readers warn when a cloud reaches farther. Tiles share the whole input's
/// frame, so the same range holds for a tiled run.
///
/// Memory per point: 12 bytes for the position, plus 12 (normals), 3 (colors), 2 (intensity),
/// 1 (classification), 4 (labels) for each attribute present: 12 to 34 bytes. At city scale,
/// 100 M points with normals take 2.4 GB.
///
/// Invariant (checked by consistent()): every attribute array is empty or has one entry per
/// point.
struct PointCloud {
    Vec3d origin{0.0, 0.0, 0.0};
    std::vector<Vec3f> positions;
    std::vector<Vec3f> normals;  ///< unit length where known
    std::vector<Rgb8> colors;
    std::vector<std::uint16_t> intensities;
    std::vector<std::uint8_t> classifications;  ///< ASPRS classes for LAS data
    std::vector<std::int32_t> labels;           ///< segment id per point, -1 for none
    std::optional<Vec3d> sensorOrigin;          ///< world coordinates of the scanner, when known

    std::size_t size() const { return positions.size(); }
    bool empty() const { return positions.empty(); }

    Vec3d world(std::size_t i) const {
        const Vec3f& p = positions[i];
        return {origin[0] + p[0], origin[1] + p[1], origin[2] + p[2]};
    }

    /// @brief Appends a batch of world-space points, converting them to this cloud's frame.
    /// The origin must be chosen before the first append. Attributes the batch lacks are
    /// left out for its points, so a cloud must be filled from batches of one kind.
    void append(const PointBatch& batch);

    /// @brief Makes room for @p n points in total, in the arrays of the attributes that
    /// @p like carries, so that appending batches of its kind copies nothing.
    void reserve(std::size_t n, const PointBatch& like);

    /// @brief Whether every attribute array is empty or sized like positions.
    bool consistent() const;

    /// @brief Bounds of the world positions (empty box for an empty cloud).
    BBoxd bounds() const;

    /// @brief Largest |offset| over all axes and points: must stay under kFloatSafeMagnitude
    /// for millimetre precision.
    double maxLocalMagnitude() const;

    /// @brief Bytes per point that this cloud's attributes occupy.
    std::size_t bytesPerPoint() const;

    /// @brief Calls @p f on every per-point array: positions, then each attribute (empty
    /// ones too). Whatever reorders or filters points goes through this, so that no attribute
    /// is left behind.
    template <typename F>
    void forEachArray(F&& f) {
        f(positions);
        f(normals);
        f(colors);
        f(intensities);
        f(classifications);
        f(labels);
    }
};

/// @brief Reorders the points (every attribute with them) along a Morton curve over their
/// bounds, 2^21 cells per axis, ties in the current order. Points near in space become near
/// in memory: neighbour searches, orientation and splatting then run from cache.
/// Deterministic; parallel.
/// @return the permutation applied: new point i was old point order[i].
std::vector<std::uint32_t> sortSpatially(PointCloud& cloud);

/// @brief The same along the curve over the local box [@p lo, @p hi] (which must hold every
/// point), ties broken by @p rank (distinct, one per point; empty: the current order). A
/// tile sorted over the whole input's box, ranked by file order, puts its points in the order
/// the whole sorted input has them.
std::vector<std::uint32_t> sortSpatially(PointCloud& cloud, const Vec3f& lo, const Vec3f& hi,
                                         std::span<const std::uint64_t> rank);

}  // namespace vdbrecon
