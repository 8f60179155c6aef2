#include "vdbrecon/engine/Cleanup.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "io/KeepMarked.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/Normals.h"

namespace vdbrecon {

namespace {

// Keeps the points with keep[i] set, every attribute with them.
std::size_t keepOnly(PointCloud& cloud, const std::vector<std::uint8_t>& keep) {
    const std::size_t before = cloud.size();
    cloud.forEachArray([&](auto& values) { detail::keepMarked(values, keep); });
    return before - cloud.size();
}

double distance(const Vec3f& a, const Vec3f& b) {
    return std::sqrt(double(a[0] - b[0]) * (a[0] - b[0]) + double(a[1] - b[1]) * (a[1] - b[1]) +
                     double(a[2] - b[2]) * (a[2] - b[2]));
}

}  // namespace

std::size_t removeStatisticalOutliers(PointCloud& cloud, int k, double stdRatio) {
    if (k < 2) throw InputError("outlier removal needs at least 2 neighbours");
    if (!(stdRatio > 0)) throw InputError("outlier removal: the deviation ratio must be > 0");
    const std::size_t n = cloud.size();
    if (n < 3) return 0;
    // k neighbours besides the point itself.
    const NeighbourGraph g = findNeighbours(cloud, k + 1);
    std::vector<double> mean(n, 0.0);
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t i = r.begin(); i != r.end(); ++i) {
                double sum = 0;
                for (std::size_t j = 1; j < g.k; ++j)
                    sum += distance(cloud.positions[i], cloud.positions[g.index[i * g.k + j]]);
                mean[i] = sum / static_cast<double>(g.k - 1);
            }
        });
    double mu = 0, var = 0;
    for (double m : mean) mu += m;
    mu /= static_cast<double>(n);
    for (double m : mean) var += (m - mu) * (m - mu);
    const double limit = mu + stdRatio * std::sqrt(var / static_cast<double>(n));
    std::vector<std::uint8_t> keep(n);
    for (std::size_t i = 0; i < n; ++i) keep[i] = mean[i] <= limit;
    return keepOnly(cloud, keep);
}

std::size_t voxelDownsample(PointCloud& cloud, double voxel) {
    if (!(voxel > 0)) throw InputError("down-sampling: the voxel size must be > 0");
    const std::size_t n = cloud.size();
    if (n > 0xffffffffu) throw InputError("down-sampling: more than 2^32 points; tile the input");
    auto cellOf = [&](const Vec3f& p) {
        std::uint64_t key = 0;
        for (int a = 0; a < 3; ++a) {
            const auto c =
                static_cast<std::int64_t>(std::floor(p[a] / voxel)) + (std::int64_t(1) << 20);
            if (c < 0 || c >= (std::int64_t(1) << 21))
                throw InputError("down-sampling: the voxel is too small for the cloud's extent");
            key = key << 21 | static_cast<std::uint64_t>(c);
        }
        return key;
    };
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(n);
    for (std::size_t i = 0; i < n; ++i)
        keyed[i] = {cellOf(cloud.positions[i]), static_cast<std::uint32_t>(i)};
    tbb::parallel_sort(keyed.begin(), keyed.end());  // (cell, index): a total order
    std::vector<std::uint8_t> keep(n, 0);
    for (auto first = keyed.begin(); first != keyed.end();) {
        const auto last = std::find_if(first, keyed.end(),
                                       [&](const auto& e) { return e.first != first->first; });
        double c[3] = {0, 0, 0};
        for (auto e = first; e != last; ++e) {
            for (int a = 0; a < 3; ++a) c[a] += cloud.positions[e->second][a];
        }
        const auto count = static_cast<double>(last - first);
        const Vec3f centroid{float(c[0] / count), float(c[1] / count), float(c[2] / count)};
        const auto best = std::min_element(first, last, [&](const auto& a, const auto& b) {
            return distance(cloud.positions[a.second], centroid) <
                   distance(cloud.positions[b.second], centroid);
        });
        keep[best->second] = 1;
        first = last;
    }
    return keepOnly(cloud, keep);
}

}  // namespace vdbrecon
