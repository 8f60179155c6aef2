#include "AnalyticGrids.h"

#include <algorithm>
#include <cmath>

namespace vdbrecon::test {

openvdb::FloatGrid::Ptr sampleLevelSet(const std::function<double(const openvdb::Vec3d&)>& sdf,
                                       const openvdb::CoordBBox& box, double voxelSize,
                                       double halfWidth) {
    openvdb::initialize();
    const float background = static_cast<float>(halfWidth * voxelSize);
    auto grid = openvdb::FloatGrid::create(background);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(voxelSize));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    auto acc = grid->getAccessor();
    for (auto it = box.begin(); it; ++it) {
        const openvdb::Coord c = *it;
        const double d = sdf(grid->indexToWorld(c));
        if (std::abs(d) < halfWidth * voxelSize) {
            acc.setValueOn(c, static_cast<float>(d));
        } else if (d < 0) {
            acc.setValueOff(c, -background);
        }
    }
    grid->tree().prune();
    return grid;
}

openvdb::FloatGrid::Ptr torusLevelSet(double major, double minor, const openvdb::Vec3d& center,
                                      double voxelSize, double halfWidth) {
    const int r = static_cast<int>(std::ceil((major + minor) / voxelSize + halfWidth + 1));
    const int h = static_cast<int>(std::ceil(minor / voxelSize + halfWidth + 1));
    const openvdb::Coord c(static_cast<int>(std::round(center.x() / voxelSize)),
                           static_cast<int>(std::round(center.y() / voxelSize)),
                           static_cast<int>(std::round(center.z() / voxelSize)));
    return sampleLevelSet(
        [&](const openvdb::Vec3d& p) {
            const openvdb::Vec3d q = p - center;
            const double ring = std::hypot(q.x(), q.y()) - major;
            return std::hypot(ring, q.z()) - minor;
        },
        openvdb::CoordBBox(c - openvdb::Coord(r, r, h), c + openvdb::Coord(r, r, h)), voxelSize,
        halfWidth);
}

openvdb::FloatGrid::Ptr boxLevelSet(const openvdb::Vec3d& lo, const openvdb::Vec3d& hi,
                                    double voxelSize, double halfWidth) {
    const double pad = halfWidth + 1;
    const openvdb::Coord a(static_cast<int>(std::floor(lo.x() / voxelSize - pad)),
                           static_cast<int>(std::floor(lo.y() / voxelSize - pad)),
                           static_cast<int>(std::floor(lo.z() / voxelSize - pad)));
    const openvdb::Coord b(static_cast<int>(std::ceil(hi.x() / voxelSize + pad)),
                           static_cast<int>(std::ceil(hi.y() / voxelSize + pad)),
                           static_cast<int>(std::ceil(hi.z() / voxelSize + pad)));
    const openvdb::Vec3d center = (lo + hi) * 0.5, half = (hi - lo) * 0.5;
    return sampleLevelSet(
        [&](const openvdb::Vec3d& p) {
            const openvdb::Vec3d q(std::abs(p.x() - center.x()) - half.x(),
                                   std::abs(p.y() - center.y()) - half.y(),
                                   std::abs(p.z() - center.z()) - half.z());
            const openvdb::Vec3d outside(std::max(q.x(), 0.0), std::max(q.y(), 0.0),
                                         std::max(q.z(), 0.0));
            return outside.length() + std::min(std::max({q.x(), q.y(), q.z()}), 0.0);
        },
        openvdb::CoordBBox(a, b), voxelSize, halfWidth);
}

}  // namespace vdbrecon::test
