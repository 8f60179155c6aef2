#include "vdbrecon/engine/Normals.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <nanoflann.hpp>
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

}  // namespace vdbrecon
