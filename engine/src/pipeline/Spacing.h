#pragma once
// Private: estimateSpacing() fed point by point, so that tiles on disk can be measured as the
// whole cloud would be.

#include <cmath>
#include <cstdint>
#include <unordered_set>

#include "vdbrecon/base/Types.h"

namespace vdbrecon::detail {

/// The cells of size diagonal / 256 over the local box [lo, hi] that hold points; spacing()
/// is sqrt(area / N) with the area those cells cover. Fed the points of a cloud whose bounds
/// are [lo, hi], in any order, it gives estimateSpacing() of that cloud.
class SpacingEstimator {
public:
    SpacingEstimator(const Vec3f& lo, const Vec3f& hi) : mLo(lo) {
        const double diag =
            std::hypot(double(hi[0] - lo[0]), double(hi[1] - lo[1]), double(hi[2] - lo[2]));
        mCell = diag / 256.0;
    }

    void add(const Vec3f& p) {
        ++mPoints;
        if (!(mCell > 0)) return;
        std::uint64_t key = 0;
        for (int a = 0; a < 3; ++a) {
            key = (key << 21) | static_cast<std::uint64_t>(std::floor((p[a] - mLo[a]) / mCell));
        }
        mOccupied.insert(key);
    }

    /// 0 for fewer than two points or a box of zero size.
    double spacing() const {
        if (mPoints < 2 || !(mCell > 0)) return 0.0;
        const double area = static_cast<double>(mOccupied.size()) * mCell * mCell;
        return std::sqrt(area / static_cast<double>(mPoints));
    }

private:
    Vec3f mLo;
    double mCell = 0.0;
    std::uint64_t mPoints = 0;
    std::unordered_set<std::uint64_t> mOccupied;
};

}  // namespace vdbrecon::detail
