#include "vdbrecon/engine/Normals.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <nanoflann.hpp>
#include <queue>
#include <vector>

#include "vdbrecon/volume/Error.h"

namespace vdbrecon {

namespace {

// nanoflann's dataset interface over the cloud's float positions.
struct CloudAdaptor {
    const PointCloud& cloud;
    std::size_t kdtree_get_point_count() const { return cloud.size(); }
    float kdtree_get_pt(std::size_t i, std::size_t dim) const { return cloud.positions[i][dim]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
        return false;
    }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor>,
                                                   CloudAdaptor, 3, std::uint32_t>;

}  // namespace

std::size_t estimateNormals(PointCloud& cloud, const NormalSettings& settings) {
    if (settings.neighbours < 3) throw InputError("normal estimation needs at least 3 neighbours");
    const std::size_t n = cloud.size();
    cloud.normals.assign(n, {0.0f, 0.0f, 0.0f});
    if (n == 0) return 0;
    const CloudAdaptor adaptor{cloud};
    // Leaves of 16 points: measured faster than the default 10 for k = 16 queries.
    const KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(settings.neighbours), n);

    std::vector<std::uint8_t> degenerate(n, 0);
    auto body = [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<std::uint32_t> idx(k);
        std::vector<float> dist(k);
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            const std::size_t found = tree.knnSearch(cloud.positions[i].data(), k, idx.data(), dist.data());
            if (found < 3) {
                degenerate[i] = 1;
                continue;
            }
            // Covariance about the neighbourhood's mean, relative to the query point for
            // precision.
            Eigen::Vector3d mean = Eigen::Vector3d::Zero();
            const Vec3f& q = cloud.positions[i];
            for (std::size_t j = 0; j < found; ++j) {
                const Vec3f& p = cloud.positions[idx[j]];
                mean += Eigen::Vector3d(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
            }
            mean /= static_cast<double>(found);
            Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
            for (std::size_t j = 0; j < found; ++j) {
                const Vec3f& p = cloud.positions[idx[j]];
                const Eigen::Vector3d d = Eigen::Vector3d(p[0] - q[0], p[1] - q[1], p[2] - q[2]) - mean;
                cov += d * d.transpose();
            }
            const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
            const Eigen::Vector3d values = eig.eigenvalues();  // ascending
            if (!(values[2] > 0) || values[1] < 1e-6 * values[2]) {
                degenerate[i] = 1;
                continue;
            }
            const Eigen::Vector3d normal = eig.eigenvectors().col(0).normalized();
            cloud.normals[i] = {static_cast<float>(normal.x()), static_cast<float>(normal.y()),
                                static_cast<float>(normal.z())};
        }
    };
    const tbb::blocked_range<std::size_t> all(0, n, 1024);
    if (settings.threaded) {
        tbb::parallel_for(all, body);
    } else {
        body(all);
    }
    return static_cast<std::size_t>(std::count(degenerate.begin(), degenerate.end(), 1));
}

std::size_t propagateOrientation(PointCloud& cloud, const NormalSettings& settings) {
    const std::size_t n = cloud.size();
    if (n == 0 || cloud.normals.size() != n) return 0;
    const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(std::max(settings.neighbours, 2)), n);
    const CloudAdaptor adaptor{cloud};
    const KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    // Neighbour lists, k per point (the point itself included, and skipped below).
    std::vector<std::uint32_t> neighbours(n * k);
    auto body = [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<float> dist(k);
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            const std::size_t found = tree.knnSearch(cloud.positions[i].data(), k, &neighbours[i * k], dist.data());
            for (std::size_t j = found; j < k; ++j) neighbours[i * k + j] = static_cast<std::uint32_t>(i);
        }
    };
    const tbb::blocked_range<std::size_t> all(0, n, 1024);
    if (settings.threaded) {
        tbb::parallel_for(all, body);
    } else {
        body(all);
    }
    // The k-nearest relation is not symmetric; add the reverse edges (count, scan, fill) so the
    // tree can reach every point that lists a reached one.
    std::vector<std::uint32_t> reverseStart(n + 1, 0);
    for (std::size_t e = 0; e < n * k; ++e) ++reverseStart[neighbours[e] + 1];
    for (std::size_t i = 0; i < n; ++i) reverseStart[i + 1] += reverseStart[i];
    std::vector<std::uint32_t> reverse(n * k);
    {
        std::vector<std::uint32_t> at(reverseStart.begin(), reverseStart.end() - 1);
        for (std::size_t e = 0; e < n * k; ++e) reverse[at[neighbours[e]]++] = static_cast<std::uint32_t>(e / k);
    }
    auto valid = [&](std::size_t i) {
        const Vec3f& v = cloud.normals[i];
        return v[0] != 0.0f || v[1] != 0.0f || v[2] != 0.0f;
    };
    // Seeds in decreasing height (ties by index): each new part starts at its highest point.
    std::vector<std::uint32_t> byHeight(n);
    for (std::size_t i = 0; i < n; ++i) byHeight[i] = static_cast<std::uint32_t>(i);
    std::sort(byHeight.begin(), byHeight.end(), [&](std::uint32_t a, std::uint32_t b) {
        const float za = cloud.positions[a][2], zb = cloud.positions[b][2];
        return za != zb ? za > zb : a < b;
    });
    std::vector<std::uint8_t> done(n, 0);
    std::size_t flipped = 0;
    auto flip = [&](std::size_t i) {
        Vec3f& v = cloud.normals[i];
        v = {-v[0], -v[1], -v[2]};
        ++flipped;
    };
    // Prim's algorithm with a lazy heap; (cost, point, parent) with ties broken by indices.
    struct Item {
        float cost;
        std::uint32_t point, parent;
        bool operator>(const Item& o) const {
            return cost != o.cost ? cost > o.cost : point != o.point ? point > o.point : parent > o.parent;
        }
    };
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
    auto push = [&](std::uint32_t from) {
        const Vec3f& a = cloud.normals[from];
        auto offer = [&](std::uint32_t to) {
            if (done[to] || !valid(to)) return;
            const Vec3f& b = cloud.normals[to];
            heap.push({1.0f - std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]), to, from});
        };
        for (std::size_t j = 0; j < k; ++j) offer(neighbours[from * k + j]);
        for (std::uint32_t j = reverseStart[from]; j < reverseStart[from + 1]; ++j) offer(reverse[j]);
    };
    for (std::uint32_t seed : byHeight) {
        if (done[seed] || !valid(seed)) continue;
        done[seed] = 1;
        if (cloud.normals[seed][2] < 0) flip(seed);
        push(seed);
        while (!heap.empty()) {
            const Item it = heap.top();
            heap.pop();
            if (done[it.point]) continue;
            done[it.point] = 1;
            const Vec3f& a = cloud.normals[it.parent];
            const Vec3f& b = cloud.normals[it.point];
            if (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] < 0) flip(it.point);
            push(it.point);
        }
    }
    return flipped;
}

}  // namespace vdbrecon
