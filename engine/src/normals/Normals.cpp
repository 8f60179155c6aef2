#include "vdbrecon/engine/Normals.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <bit>
#include <cmath>
#include <nanoflann.hpp>
#include <vector>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"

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

using KdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor>,
                                        CloudAdaptor, 3, std::uint32_t>;

// The squared distance as every user of the lists computes it: float, summed over x, y, z.
inline float distance2(const Vec3f& p, const Vec3f& q) {
    float d = 0.0f;
    for (int axis = 0; axis < 3; ++axis) {
        const float diff = p[axis] - q[axis];
        d += diff * diff;
    }
    return d;
}

// Every point's list by the k-d tree: the point itself, then the others by distance and
// index. nanoflann orders equal distances as its tree meets them, so a coincident point could
// come before the point itself, or push it off the list: its k + 1 nearest are taken and put
// in that order.
void treeNeighbours(const PointCloud& cloud, NeighbourGraph& g, bool threaded) {
    const std::size_t n = cloud.size(), k = g.k;
    const CloudAdaptor adaptor{cloud};
    // Leaves of 16 points suit k = 16 queries better than nanoflann's default of 10.
    const KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    // k + 1 found, so that k - 1 others remain even where equal points hide the point itself.
    const std::size_t want = std::min(n, k + 1);
    // Queries go in the tree's leaf order (its index permutation), so that consecutive queries
    // walk the same nodes and points from cache, whatever the file's order.
    detail::forRange(threaded, n, 1024, [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<std::uint32_t> found(want);
        std::vector<float> dist(want);
        std::vector<std::pair<float, std::uint32_t>> others;
        for (std::size_t t = r.begin(); t != r.end(); ++t) {
            const std::size_t i = tree.vAcc[t];
            const std::size_t got =
                tree.knnSearch(cloud.positions[i].data(), want, found.data(), dist.data());
            others.clear();
            for (std::size_t j = 0; j < got; ++j) {
                if (found[j] == i) continue;
                others.emplace_back(distance2(cloud.positions[i], cloud.positions[found[j]]),
                                    found[j]);
            }
            std::sort(others.begin(), others.end());
            std::uint32_t* row = &g.index[i * k];
            row[0] = static_cast<std::uint32_t>(i);
            std::size_t j = 1;
            for (; j < k && j - 1 < others.size(); ++j) row[j] = others[j - 1].second;
            for (; j < k; ++j) row[j] = static_cast<std::uint32_t>(i);
        }
    });
}

}  // namespace

NeighbourGraph findNeighbours(const PointCloud& cloud, int neighbours, bool threaded) {
    if (neighbours < 2) throw InputError("a neighbour graph needs at least 2 neighbours per point");
    NeighbourGraph g;
    const std::size_t n = cloud.size();
    if (n == 0) return g;
    g.k = std::min<std::size_t>(static_cast<std::size_t>(neighbours), n);
    if (n * g.k > 0xffffffffu)
        throw InputError("more than 2^32 neighbour entries (points x k); tile the input");
    g.index.resize(n * g.k);
    treeNeighbours(cloud, g, threaded);
    return g;
}

std::size_t estimateNormals(PointCloud& cloud, const NormalSettings& settings) {
    if (settings.neighbours < 3) throw InputError("normal estimation needs at least 3 neighbours");
    return estimateNormals(cloud, findNeighbours(cloud, settings.neighbours, settings.threaded),
                           settings);
}

std::size_t estimateNormals(PointCloud& cloud, const NeighbourGraph& graph,
                            const NormalSettings& settings) {
    const std::size_t n = cloud.size();
    if (graph.index.size() != n * graph.k)
        throw InputError("normal estimation: the neighbour graph is not this cloud's");
    cloud.normals.assign(n, {0.0f, 0.0f, 0.0f});
    if (n == 0) return 0;
    const std::size_t k = graph.k;
    std::vector<std::uint8_t> degenerate(n, 0);
    detail::forRange(settings.threaded, n, 1024, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            // Distinct neighbours: a short list is padded with the point itself.
            const std::uint32_t* row = &graph.index[i * k];
            std::size_t found = 1;
            while (found < k && row[found] != i) ++found;
            if (found < 3) {
                degenerate[i] = 1;
                continue;
            }
            // Covariance about the neighbourhood's mean, relative to the query point for
            // precision.
            Eigen::Vector3d mean = Eigen::Vector3d::Zero();
            const Vec3f& q = cloud.positions[i];
            for (std::size_t j = 0; j < found; ++j) {
                const Vec3f& p = cloud.positions[row[j]];
                mean += Eigen::Vector3d(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
            }
            mean /= static_cast<double>(found);
            Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
            for (std::size_t j = 0; j < found; ++j) {
                const Vec3f& p = cloud.positions[row[j]];
                const Eigen::Vector3d d =
                    Eigen::Vector3d(p[0] - q[0], p[1] - q[1], p[2] - q[2]) - mean;
                cov += d * d.transpose();
            }
            // The closed-form 3x3 solver: several times faster than the iterative one, and
            // accurate in double for the smallest eigenvector that a normal needs.
            Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
            eig.computeDirect(cov);
            const Eigen::Vector3d values = eig.eigenvalues();  // ascending
            if (!(values[2] > 0) || values[1] < 1e-6 * values[2]) {
                degenerate[i] = 1;
                continue;
            }
            const Eigen::Vector3d normal = eig.eigenvectors().col(0).normalized();
            cloud.normals[i] = {static_cast<float>(normal.x()), static_cast<float>(normal.y()),
                                static_cast<float>(normal.z())};
        }
    });
    return static_cast<std::size_t>(std::count(degenerate.begin(), degenerate.end(), 1));
}

std::size_t propagateOrientation(PointCloud& cloud, const NormalSettings& settings) {
    return propagateOrientation(
        cloud, findNeighbours(cloud, std::max(settings.neighbours, 2), settings.threaded),
        settings);
}

namespace {

// Edge costs are ordered through 2^16 buckets of sqrt(1 - |n_i . n_j|), which grows like the
// angle between the normals: a resolution of about 0.001 degree near agreement.
constexpr std::size_t kCostBuckets = 1 << 16;
std::uint32_t costBucket(const Vec3f& a, const Vec3f& b) {
    const float c = std::max(0.0f, 1.0f - std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]));
    return std::min<std::uint32_t>(kCostBuckets - 1,
                                   static_cast<std::uint32_t>(std::sqrt(c) * kCostBuckets));
}

// Union-find over points with, per point, the parity of its sign relative to its parent.
class SignForest {
public:
    explicit SignForest(std::size_t n) : mParent(n), mRank(n, 0), mParity(n, 0) {
        for (std::size_t i = 0; i < n; ++i) mParent[i] = static_cast<std::uint32_t>(i);
    }
    // The root of x and x's parity relative to it; compresses the path.
    std::pair<std::uint32_t, std::uint8_t> find(std::uint32_t x) {
        std::uint32_t root = x;
        std::uint8_t parity = 0;
        while (mParent[root] != root) {
            parity ^= mParity[root];
            root = mParent[root];
        }
        // Second walk: point every node on the path at the root with its full parity.
        std::uint8_t rest = parity;
        while (mParent[x] != root && x != root) {
            const std::uint32_t next = mParent[x];
            const std::uint8_t own = mParity[x];
            mParent[x] = root;
            mParity[x] = rest;
            rest ^= own;
            x = next;
        }
        return {root, parity};
    }
    // Joins the parts of i and j so that their parities differ by `odd`; false if joined.
    bool join(std::uint32_t i, std::uint32_t j, std::uint8_t odd) {
        auto [ri, pi] = find(i);
        auto [rj, pj] = find(j);
        if (ri == rj) return false;
        if (mRank[ri] < mRank[rj]) std::swap(ri, rj);
        mParent[rj] = ri;
        mParity[rj] = pi ^ pj ^ odd;
        if (mRank[ri] == mRank[rj]) ++mRank[ri];
        return true;
    }

private:
    std::vector<std::uint32_t> mParent;
    std::vector<std::uint8_t> mRank, mParity;
};

}  // namespace

namespace {

// Whether point i has a normal to orient (zero normals: degenerate neighbourhoods).
bool hasNormal(const PointCloud& cloud, std::size_t i) {
    const Vec3f& v = cloud.normals[i];
    return v[0] != 0.0f || v[1] != 0.0f || v[2] != 0.0f;
}

// Whether the normals of i and j point apart: the parity of their edge.
bool opposed(const PointCloud& cloud, std::size_t i, std::size_t j) {
    const Vec3f &a = cloud.normals[i], &b = cloud.normals[j];
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] < 0;
}

// Whether the sorted edges carry their parity in their top bit: when the entry numbers leave
// it free. The tree's loop then reads neither normal, two cache misses per edge, since the
// edges of one cost bucket lie all over the cloud.
bool withSigns(std::size_t n, std::size_t k) {
    return n * k <= 0x7fffffffu;
}

// The graph's undirected edges between points with normals, as entry numbers (i * k + slot),
// sorted by cost bucket; with withSigns(), each with its parity (opposed()) in bit 31.
std::vector<std::uint32_t> sortedEdges(const PointCloud& cloud, const NeighbourGraph& graph,
                                       const NormalSettings& settings) {
    const std::size_t n = cloud.size();
    const std::size_t k = graph.k;
    auto valid = [&](std::size_t i) { return hasNormal(cloud, i); };
    // Whether j's list holds i. The lists are exact k-nearest (findNeighbours), so a point
    // nearer to j than j's last neighbour is on it and one farther is not; the distances are
    // distance2()'s, by which the lists were ordered, so the comparison is exact. Ties with the
    // last neighbour, and lists padded with the point itself, are searched.
    auto distanceOf = [&](std::size_t a, std::size_t b) {
        return distance2(cloud.positions[a], cloud.positions[b]);
    };
    std::vector<float> reach(n);
    detail::forRange(settings.threaded, n, 4096, [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t j = r.begin(); j != r.end(); ++j) {
            const std::uint32_t last = graph.index[j * k + k - 1];
            // A padded list ends with the point itself: no radius to compare with.
            reach[j] = last == j ? -1.0f : distanceOf(j, last);
        }
    });
    auto lists = [&](std::uint32_t j, std::size_t i) {
        const float d = distanceOf(j, i);
        if (reach[j] >= 0.0f && d != reach[j]) return d < reach[j];
        const std::uint32_t* back = &graph.index[static_cast<std::size_t>(j) * k];
        return std::find(back, back + k, static_cast<std::uint32_t>(i)) != back + k;
    };
    // Each undirected edge once: entry (i, slot) stands for {i, j} unless j is i, a normal is
    // missing, or j lists i too and j < i (then j's entry stands for it).
    auto kept = [&](std::size_t i, std::size_t slot) {
        const std::uint32_t j = graph.index[i * k + slot];
        if (j == i || !valid(i) || !valid(j)) return false;
        return j > i || !lists(j, i);
    };
    // Kruskal's algorithm on the cost-sorted edges. The sort is a counting sort over fixed
    // chunks of points (not threads), so the order, (cost bucket, entry), and with it the tree,
    // does not depend on the thread count. Only entry numbers are stored: 4 bytes per edge.
    constexpr std::size_t kChunks = 16;
    const std::size_t chunk = (n + kChunks - 1) / kChunks;
    std::vector<std::uint32_t> offsets(kChunks * kCostBuckets, 0);
    auto perChunk = [&](const auto& body) {
        detail::forRange(
            settings.threaded, kChunks, 1, [&](const tbb::blocked_range<std::size_t>& r) {
                for (std::size_t c = r.begin(); c != r.end(); ++c) {
                    std::uint32_t* at = &offsets[c * kCostBuckets];
                    for (std::size_t i = c * chunk; i < std::min(n, (c + 1) * chunk); ++i) {
                        for (std::size_t slot = 0; slot < k; ++slot) {
                            if (!kept(i, slot)) continue;
                            body(at, i, slot,
                                 costBucket(cloud.normals[i],
                                            cloud.normals[graph.index[i * k + slot]]));
                        }
                    }
                }
            });
    };
    perChunk([](std::uint32_t* at, std::size_t, std::size_t, std::uint32_t b) { ++at[b]; });
    const std::uint32_t total = detail::chunkOffsets(offsets.data(), kChunks, kCostBuckets);
    std::vector<std::uint32_t> edges(total);
    const bool withSign = withSigns(n, k);
    perChunk([&](std::uint32_t* at, std::size_t i, std::size_t slot, std::uint32_t b) {
        std::uint32_t entry = static_cast<std::uint32_t>(i * k + slot);
        if (withSign)
            entry |= static_cast<std::uint32_t>(opposed(cloud, i, graph.index[entry])) << 31;
        edges[at[b]++] = entry;
    });
    return edges;
}

// Each part's sign, by its points' vote; flips the normals the forest's parities and
// the parts' signs say. Returns how many flipped.
std::size_t signParts(PointCloud& cloud, SignForest& forest) {
    const std::size_t n = cloud.size();
    auto valid = [&](std::size_t i) { return hasNormal(cloud, i); };
    // Its points vote with their normals' z, weighted by 1 + their height within the part (0
    // at its lowest point, 1 at its highest); the part flips when the vote is negative. A scene
    // faces up on balance (ground, roofs), so it turns toward open air. On a closed surface sum n_z
    // is 0 and sum n_z z is its volume (divergence theorem), so outward normals win.
    std::vector<std::pair<std::uint32_t, std::uint8_t>> rootOf(n);
    std::vector<std::uint32_t> partOf(n, 0xffffffffu);
    std::vector<float> zLo, zHi;
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!valid(i)) continue;
        rootOf[i] = forest.find(i);
        std::uint32_t& part = partOf[rootOf[i].first];
        const float z = cloud.positions[i][2];
        if (part == 0xffffffffu) {
            part = static_cast<std::uint32_t>(zLo.size());
            zLo.push_back(z);
            zHi.push_back(z);
        }
        zLo[part] = std::min(zLo[part], z);
        zHi[part] = std::max(zHi[part], z);
    }
    std::vector<double> vote(zLo.size(), 0.0);
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!valid(i)) continue;
        const std::uint32_t part = partOf[rootOf[i].first];
        const double span = zHi[part] > zLo[part] ? double(zHi[part]) - zLo[part] : 1.0;
        const double nz = rootOf[i].second ? -cloud.normals[i][2] : cloud.normals[i][2];
        vote[part] += nz * (1.0 + (double(cloud.positions[i][2]) - zLo[part]) / span);
    }
    std::vector<std::uint8_t> partFlip(n, 0);
    for (std::uint32_t r = 0; r < n; ++r) {
        if (partOf[r] != 0xffffffffu) partFlip[r] = vote[partOf[r]] < 0 ? 1 : 0;
    }
    std::size_t flipped = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!valid(i) || !(rootOf[i].second ^ partFlip[rootOf[i].first])) continue;
        Vec3f& v = cloud.normals[i];
        v = {-v[0], -v[1], -v[2]};
        ++flipped;
    }
    return flipped;
}

}  // namespace

std::size_t propagateOrientation(PointCloud& cloud, const NeighbourGraph& graph,
                                 const NormalSettings& settings) {
    const std::size_t n = cloud.size();
    if (n == 0 || cloud.normals.size() != n) return 0;
    if (graph.index.size() != n * graph.k)
        throw InputError("orientation: the neighbour graph is not this cloud's");
    const std::size_t k = graph.k;
    std::vector<std::uint32_t> edges = sortedEdges(cloud, graph, settings);
    SignForest forest(n);
    const auto k32 = static_cast<std::uint32_t>(k);
    // k is usually a power of two (16 by default): a shift instead of a division per edge.
    const int shift = std::has_single_bit(k32) ? std::countr_zero(k32) : -1;
    auto pointOf = [&](std::uint32_t entry) { return shift >= 0 ? entry >> shift : entry / k32; };
    if (withSigns(n, k)) {
        for (const std::uint32_t e : edges) {
            const std::uint32_t entry = e & 0x7fffffffu;
            forest.join(pointOf(entry), graph.index[entry], static_cast<std::uint8_t>(e >> 31));
        }
    } else {
        for (const std::uint32_t e : edges) {
            const std::uint32_t i = pointOf(e), j = graph.index[e];
            forest.join(i, j, opposed(cloud, i, j));
        }
    }
    edges = {};
    return signParts(cloud, forest);
}

}  // namespace vdbrecon
