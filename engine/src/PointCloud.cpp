#include "vdbrecon/engine/PointCloud.h"

#include <algorithm>
#include <cmath>

#include "vdbrecon/engine/PointReader.h"

namespace vdbrecon {

void PointCloud::append(const PointBatch& batch) {
    positions.reserve(positions.size() + batch.size());
    for (const Vec3d& w : batch.positions) {
        positions.push_back({static_cast<float>(w[0] - origin[0]),
                             static_cast<float>(w[1] - origin[1]),
                             static_cast<float>(w[2] - origin[2])});
    }
    normals.insert(normals.end(), batch.normals.begin(), batch.normals.end());
    colors.insert(colors.end(), batch.colors.begin(), batch.colors.end());
    intensities.insert(intensities.end(), batch.intensities.begin(), batch.intensities.end());
    classifications.insert(classifications.end(), batch.classifications.begin(),
                           batch.classifications.end());
    labels.insert(labels.end(), batch.labels.begin(), batch.labels.end());
}

bool PointCloud::consistent() const {
    const std::size_t n = positions.size();
    auto ok = [n](std::size_t s) { return s == 0 || s == n; };
    return ok(normals.size()) && ok(colors.size()) && ok(intensities.size()) &&
           ok(classifications.size()) && ok(labels.size());
}

BBoxd PointCloud::bounds() const {
    BBoxd box;
    for (std::size_t i = 0; i < positions.size(); ++i) box.expand(world(i));
    return box;
}

double PointCloud::maxLocalMagnitude() const {
    double m = 0.0;
    for (const Vec3f& p : positions) {
        m = std::max({m, std::abs(double(p[0])), std::abs(double(p[1])), std::abs(double(p[2]))});
    }
    return m;
}

std::size_t PointCloud::bytesPerPoint() const {
    std::size_t b = sizeof(Vec3f);
    if (!normals.empty()) b += sizeof(Vec3f);
    if (!colors.empty()) b += sizeof(Rgb8);
    if (!intensities.empty()) b += sizeof(std::uint16_t);
    if (!classifications.empty()) b += sizeof(std::uint8_t);
    if (!labels.empty()) b += sizeof(std::int32_t);
    return b;
}

}  // namespace vdbrecon
