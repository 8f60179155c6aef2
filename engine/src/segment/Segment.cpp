#include "vdbrecon/engine/Segment.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/engine/Reconstruct.h"

namespace vdbrecon {

namespace {

constexpr std::int32_t kFree = -1;

double dot(const Vec3f& a, const Eigen::Vector3d& b) {
    return a[0] * b.x() + a[1] * b.y() + a[2] * b.z();
}

// Unit directions binned on the six faces of a cube, B x B cells per face.
class CubeMap {
public:
    explicit CubeMap(int cellsPerFace) : mB(cellsPerFace) {}
    int size() const { return 6 * mB * mB; }
    // An upper bound on the angle from a cell's centre to its corners, radians (the cells at
    // the face centres are the largest: 2 / B wide).
    double reach() const { return 2.0 / mB; }
    int bin(const Vec3f& n) const {
        int axis = 0;
        for (int a = 1; a < 3; ++a) {
            if (std::abs(n[a]) > std::abs(n[axis])) axis = a;
        }
        const float m = std::abs(n[axis]);
        const int face = axis * 2 + (n[axis] < 0 ? 1 : 0);
        auto cell = [&](float c) {
            return std::clamp(static_cast<int>((c / m + 1.0f) * 0.5f * mB), 0, mB - 1);
        };
        return (face * mB + cell(n[(axis + 1) % 3])) * mB + cell(n[(axis + 2) % 3]);
    }
    Eigen::Vector3d centre(int b) const {
        const int v = b % mB, u = (b / mB) % mB, face = b / (mB * mB);
        const int axis = face / 2;
        Eigen::Vector3d d;
        d[axis] = face % 2 ? -1.0 : 1.0;
        d[(axis + 1) % 3] = (u + 0.5) / mB * 2.0 - 1.0;
        d[(axis + 2) % 3] = (v + 0.5) / mB * 2.0 - 1.0;
        return d.normalized();
    }

private:
    int mB;
};

// Cells of size `distance` over the cloud's local bounds, 21 bits per axis.
class CellGrid {
public:
    CellGrid(const PointCloud& cloud, double distance) : mInv(1.0 / distance) {
        for (int a = 0; a < 3; ++a) mLo[a] = INFINITY;
        double hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (const Vec3f& p : cloud.positions) {
            for (int a = 0; a < 3; ++a) {
                mLo[a] = std::min(mLo[a], double(p[a]));
                hi[a] = std::max(hi[a], double(p[a]));
            }
        }
        for (int a = 0; a < 3; ++a) {
            if ((hi[a] - mLo[a]) * mInv >= double(1 << 20)) {
                throw InputError::ofSetting("distance",
                                            "segment: the cloud spans more than 2^20 cells of the "
                                            "distance threshold; raise the distance");
            }
            mLo[a] -= distance;  // a margin of one cell, so neighbour keys stay non-negative
        }
    }
    std::uint64_t key(const Vec3f& p) const {
        std::uint64_t k = 0;
        for (int a = 0; a < 3; ++a)
            k = k << 21 | static_cast<std::uint64_t>((p[a] - mLo[a]) * mInv);
        return k;
    }
    // The key of the cell offset by (dx, dy, dz) from `key`.
    static std::uint64_t neighbour(std::uint64_t key, int dx, int dy, int dz) {
        const std::int64_t d =
            (static_cast<std::int64_t>(dx) << 42) + (static_cast<std::int64_t>(dy) << 21) + dz;
        return static_cast<std::uint64_t>(static_cast<std::int64_t>(key) + d);
    }

private:
    double mLo[3];
    double mInv;
};

struct Plane {
    Eigen::Vector3d normal{0, 0, 1};
    Eigen::Vector3d centroid{0, 0, 0};  // local frame
    double rms = 0.0;
    double tolerance = 0.0;  // the distance that counts as on the plane
    double distance(const Vec3f& p) const {
        return normal.dot(Eigen::Vector3d(p[0], p[1], p[2]) - centroid);
    }
};

// Least-squares plane of the points (centroid and smallest principal axis), its normal turned
// to the side the points' normals face.
Plane fitPlane(const PointCloud& cloud, const std::vector<std::uint32_t>& points) {
    Plane plane;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), facing = Eigen::Vector3d::Zero();
    for (std::uint32_t i : points) {
        const Vec3f& p = cloud.positions[i];
        sum += Eigen::Vector3d(p[0], p[1], p[2]);
        const Vec3f& n = cloud.normals[i];
        facing += Eigen::Vector3d(n[0], n[1], n[2]);
    }
    plane.centroid = sum / static_cast<double>(points.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (std::uint32_t i : points) {
        const Vec3f& p = cloud.positions[i];
        const Eigen::Vector3d d = Eigen::Vector3d(p[0], p[1], p[2]) - plane.centroid;
        cov += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect(cov);
    plane.normal = eig.eigenvectors().col(0).normalized();
    if (plane.normal.dot(facing) < 0) plane.normal = -plane.normal;
    double sq = 0;
    for (std::uint32_t i : points) sq += std::pow(plane.distance(cloud.positions[i]), 2);
    plane.rms = std::sqrt(sq / static_cast<double>(points.size()));
    return plane;
}

// How far the normals turn across the piece, radians: the linear change of their in-plane
// components with in-plane position (a least-squares shape operator S), largest over the
// piece's points. On a spherical cap of angular radius a this is about a (and as much on any
// part of it), on a plane about 0 whatever the noise. Infinity for a collinear piece.
double bend(const PointCloud& cloud, const std::vector<std::uint32_t>& points, const Plane& plane) {
    const Eigen::Vector3d e1 = plane.normal.unitOrthogonal(), e2 = plane.normal.cross(e1);
    Eigen::Matrix2d uu = Eigen::Matrix2d::Zero(), ua = Eigen::Matrix2d::Zero();
    auto inPlane = [&](std::uint32_t i) {
        const Vec3f& p = cloud.positions[i];
        const Eigen::Vector3d d = Eigen::Vector3d(p[0], p[1], p[2]) - plane.centroid;
        return Eigen::Vector2d(d.dot(e1), d.dot(e2));
    };
    for (std::uint32_t i : points) {
        const Eigen::Vector2d uv = inPlane(i);
        const Eigen::Vector2d a(dot(cloud.normals[i], e1), dot(cloud.normals[i], e2));
        uu += uv * uv.transpose();
        ua += uv * a.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(uu);
    if (!(eig.eigenvalues()[0] > 1e-6 * eig.eigenvalues()[1])) return INFINITY;
    const Eigen::Matrix2d shape = uu.inverse() * ua;  // a ~ shape^T uv
    double worst = 0;
    for (std::uint32_t i : points) worst = std::max(worst, (shape.transpose() * inPlane(i)).norm());
    return std::asin(std::min(1.0, worst));
}

struct Cluster {
    Plane plane;
    std::vector<std::uint32_t> points;
};

class Segmenter {
public:
    Segmenter(const PointCloud& cloud, const SegmentSettings& s, double distance, double tolerance)
        : mCloud(cloud),
          mS(s),
          mCells(cloud, distance),
          mTolerance(tolerance),
          mCosAngle(std::cos(s.angleDegrees * std::numbers::pi / 180.0)),
          mMap(std::max(
              1, static_cast<int>(std::ceil(4.0 / (s.angleDegrees * std::numbers::pi / 180.0))))),
          mLabels(cloud.size(), kFree) {}

    // One round of steps 1-3; returns the number of new clusters.
    std::size_t round() {
        const std::vector<std::vector<std::uint32_t>> groups = normalGroups();
        std::vector<std::vector<Cluster>> found(groups.size());
        detail::forRange(mS.threaded, groups.size(), 1,
                         [&](const tbb::blocked_range<std::size_t>& r) {
                             for (std::size_t g = r.begin(); g != r.end(); ++g)
                                 found[g] = planesOf(groups[g]);
                         });
        std::size_t added = 0;
        for (auto& list : found) {
            for (Cluster& c : list) {
                const auto id = static_cast<std::int32_t>(mClusters.size());
                for (std::uint32_t i : c.points) mLabels[i] = id;
                mClusters.push_back(std::move(c));
                ++added;
            }
        }
        if (added > 0) reassign();
        return added;
    }

    Segmentation finish(double spacing, double distance, int rounds) {
        // Final points per cluster, refitted; ids by size, then by first point.
        for (Cluster& c : mClusters) c.points.clear();
        for (std::uint32_t i = 0; i < mLabels.size(); ++i) {
            if (mLabels[i] != kFree)
                mClusters[static_cast<std::size_t>(mLabels[i])].points.push_back(i);
        }
        std::vector<std::size_t> order(mClusters.size());
        std::iota(order.begin(), order.end(), 0);
        std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
            const auto &pa = mClusters[a].points, &pb = mClusters[b].points;
            return pa.size() != pb.size() ? pa.size() > pb.size() : pa.front() < pb.front();
        });
        Segmentation out;
        out.labels.assign(mLabels.size(), kFree);
        out.clusters.resize(order.size());
        detail::forRange(
            mS.threaded, order.size(), 1, [&](const tbb::blocked_range<std::size_t>& r) {
                for (std::size_t k = r.begin(); k != r.end(); ++k) {
                    const Cluster& c = mClusters[order[k]];
                    const Plane p = fitPlane(mCloud, c.points);
                    PlaneCluster& pc = out.clusters[k];
                    pc.id = static_cast<std::int32_t>(k + 1);
                    pc.normal = {p.normal.x(), p.normal.y(), p.normal.z()};
                    pc.centroid = {mCloud.origin[0] + p.centroid.x(),
                                   mCloud.origin[1] + p.centroid.y(),
                                   mCloud.origin[2] + p.centroid.z()};
                    pc.offset = pc.normal[0] * pc.centroid[0] + pc.normal[1] * pc.centroid[1] +
                                pc.normal[2] * pc.centroid[2];
                    pc.points = c.points.size();
                    pc.rms = p.rms;
                    for (std::uint32_t i : c.points) out.labels[i] = pc.id;
                }
            });
        out.spacing = spacing;
        out.distance = distance;
        out.tolerance = mTolerance;
        out.rounds = rounds;
        out.unclustered =
            static_cast<std::size_t>(std::count(out.labels.begin(), out.labels.end(), kFree));
        return out;
    }

private:
    bool isFree(std::size_t i) const {
        const Vec3f& n = mCloud.normals[i];
        return mLabels[i] == kFree && (n[0] != 0.0f || n[1] != 0.0f || n[2] != 0.0f);
    }

    // Step 1: groups of free points with similar normals, seeded from the fullest bins.
    std::vector<std::vector<std::uint32_t>> normalGroups() const {
        const std::size_t n = mCloud.size();
        const int bins = mMap.size();
        std::vector<std::uint32_t> start(static_cast<std::size_t>(bins) + 1, 0);
        std::vector<int> binOf(n, -1);
        detail::forRange(mS.threaded, n, 4096, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t i = r.begin(); i != r.end(); ++i) {
                if (isFree(i)) binOf[i] = mMap.bin(mCloud.normals[i]);
            }
        });
        for (std::size_t i = 0; i < n; ++i) {
            if (binOf[i] >= 0) ++start[static_cast<std::size_t>(binOf[i]) + 1];
        }
        for (int b = 0; b < bins; ++b) start[b + 1] += start[b];
        std::vector<std::uint32_t> members(start.back());
        {
            std::vector<std::uint32_t> at(start.begin(), start.end() - 1);
            for (std::uint32_t i = 0; i < n; ++i) {
                if (binOf[i] >= 0) members[at[static_cast<std::size_t>(binOf[i])]++] = i;
            }
        }
        std::vector<Eigen::Vector3d> centres(static_cast<std::size_t>(bins));
        for (int b = 0; b < bins; ++b) centres[b] = mMap.centre(b);
        std::vector<int> seeds(static_cast<std::size_t>(bins));
        std::iota(seeds.begin(), seeds.end(), 0);
        std::sort(seeds.begin(), seeds.end(), [&](int a, int b) {
            const auto ca = start[a + 1] - start[a], cb = start[b + 1] - start[b];
            return ca != cb ? ca > cb : a < b;
        });
        // A bin can hold normals up to its reach from its centre.
        const double angle = std::acos(mCosAngle);
        const double cellReach = mMap.reach();
        std::vector<std::uint8_t> taken(n, 0);
        std::vector<std::vector<std::uint32_t>> groups;
        std::vector<int> near;
        for (const int seed : seeds) {
            if (start[seed + 1] - start[seed] == 0) break;
            Eigen::Vector3d m = Eigen::Vector3d::Zero();
            for (std::uint32_t e = start[seed]; e < start[seed + 1]; ++e) {
                if (!taken[members[e]]) m += toEigen(mCloud.normals[members[e]]);
            }
            if (m.squaredNorm() == 0) continue;
            std::vector<std::uint32_t> group;
            for (int pass = 0; pass < 3; ++pass) {
                m.normalize();
                near.clear();
                const double cosReach = std::cos(std::min(std::numbers::pi, angle + cellReach));
                for (int b = 0; b < bins; ++b) {
                    if (start[b + 1] > start[b] && centres[b].dot(m) >= cosReach) near.push_back(b);
                }
                group.clear();
                Eigen::Vector3d next = Eigen::Vector3d::Zero();
                for (const int b : near) {
                    for (std::uint32_t e = start[b]; e < start[b + 1]; ++e) {
                        const std::uint32_t i = members[e];
                        if (taken[i] || dot(mCloud.normals[i], m) < mCosAngle) continue;
                        group.push_back(i);
                        next += toEigen(mCloud.normals[i]);
                    }
                }
                if (pass < 2) {
                    if (next.squaredNorm() == 0) break;
                    m = next;
                }
            }
            if (group.size() < mS.minPoints) continue;
            std::sort(group.begin(), group.end());
            for (std::uint32_t i : group) taken[i] = 1;
            groups.push_back(std::move(group));
        }
        return groups;
    }

    static Eigen::Vector3d toEigen(const Vec3f& v) { return {v[0], v[1], v[2]}; }

    // Step 2: the group's spatially connected pieces, each tested for a plane.
    std::vector<Cluster> planesOf(const std::vector<std::uint32_t>& group) const {
        std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(group.size());
        for (std::size_t e = 0; e < group.size(); ++e)
            keyed[e] = {mCells.key(mCloud.positions[group[e]]), group[e]};
        std::sort(keyed.begin(), keyed.end());
        std::vector<std::uint64_t> cells;
        std::vector<std::uint32_t> cellStart;
        for (std::size_t e = 0; e < keyed.size(); ++e) {
            if (e == 0 || keyed[e].first != keyed[e - 1].first) {
                cells.push_back(keyed[e].first);
                cellStart.push_back(static_cast<std::uint32_t>(e));
            }
        }
        cellStart.push_back(static_cast<std::uint32_t>(keyed.size()));
        // Union-find over cells, joined with their 26 neighbours.
        std::vector<std::uint32_t> parent(cells.size());
        std::iota(parent.begin(), parent.end(), 0u);
        auto find = [&](std::uint32_t x) {
            while (parent[x] != x) x = parent[x] = parent[parent[x]];
            return x;
        };
        for (std::uint32_t c = 0; c < cells.size(); ++c) {
            for (int dx = -1; dx <= 1; ++dx)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dz = -1; dz <= 1; ++dz) {
                        const std::uint64_t k = CellGrid::neighbour(cells[c], dx, dy, dz);
                        if (k <= cells[c]) continue;  // each pair once, from its lower cell
                        const auto it = std::lower_bound(cells.begin(), cells.end(), k);
                        if (it == cells.end() || *it != k) continue;
                        const std::uint32_t a = find(c), b = find(static_cast<std::uint32_t>(
                                                             it - cells.begin()));
                        if (a != b) parent[std::max(a, b)] = std::min(a, b);
                    }
        }
        // Pieces in order of their lowest cell; points within a piece in index order.
        std::vector<std::vector<std::uint32_t>> pieces;
        std::vector<std::int32_t> pieceOf(cells.size(), -1);
        for (std::uint32_t c = 0; c < cells.size(); ++c) {
            const std::uint32_t root = find(c);
            if (pieceOf[root] < 0) {
                pieceOf[root] = static_cast<std::int32_t>(pieces.size());
                pieces.emplace_back();
            }
            auto& piece = pieces[static_cast<std::size_t>(pieceOf[root])];
            for (std::uint32_t e = cellStart[c]; e < cellStart[c + 1]; ++e)
                piece.push_back(keyed[e].second);
        }
        std::vector<Cluster> out;
        const double maxBend = 0.5 * std::acos(mCosAngle);
        for (auto& piece : pieces) {
            if (piece.size() < mS.minPoints) continue;
            std::sort(piece.begin(), piece.end());
            Cluster c;
            c.points = std::move(piece);
            for (int pass = 0; pass < 3 && c.points.size() >= mS.minPoints; ++pass) {
                c.plane = fitPlane(mCloud, c.points);
                if (pass == 2) break;
                const double tol = std::max(mTolerance, 3.0 * c.plane.rms);
                std::vector<std::uint32_t> inliers;
                for (std::uint32_t i : c.points) {
                    if (std::abs(c.plane.distance(mCloud.positions[i])) <= tol &&
                        dot(mCloud.normals[i], c.plane.normal) >= mCosAngle) {
                        inliers.push_back(i);
                    }
                }
                c.points = std::move(inliers);
            }
            if (c.points.size() < mS.minPoints || bend(mCloud, c.points, c.plane) > maxBend)
                continue;
            c.plane.tolerance = std::max(mTolerance, 3.0 * c.plane.rms);
            out.push_back(std::move(c));
        }
        return out;
    }

    // Step 3: free points next to a cluster, on its plane and agreeing with its normal, join
    // the nearest such plane.
    void reassign() {
        std::vector<std::pair<std::uint64_t, std::int32_t>> cellClusters;
        for (std::uint32_t i = 0; i < mLabels.size(); ++i) {
            if (mLabels[i] != kFree)
                cellClusters.emplace_back(mCells.key(mCloud.positions[i]), mLabels[i]);
        }
        if (mS.threaded) {
            tbb::parallel_sort(cellClusters.begin(), cellClusters.end());
        } else {
            std::sort(cellClusters.begin(), cellClusters.end());
        }
        cellClusters.erase(std::unique(cellClusters.begin(), cellClusters.end()),
                           cellClusters.end());
        std::vector<std::int32_t> joins(mLabels.size(), kFree);
        detail::forRange(
            mS.threaded, mLabels.size(), 4096, [&](const tbb::blocked_range<std::size_t>& r) {
                for (std::size_t i = r.begin(); i != r.end(); ++i) {
                    if (!isFree(i)) continue;
                    const Vec3f& p = mCloud.positions[i];
                    const std::uint64_t key = mCells.key(p);
                    double best = INFINITY;
                    std::int32_t pick = kFree;
                    for (int dx = -1; dx <= 1; ++dx)
                        for (int dy = -1; dy <= 1; ++dy)
                            for (int dz = -1; dz <= 1; ++dz) {
                                const std::uint64_t k = CellGrid::neighbour(key, dx, dy, dz);
                                auto it = std::lower_bound(
                                    cellClusters.begin(), cellClusters.end(),
                                    std::make_pair(k, std::numeric_limits<std::int32_t>::min()));
                                for (; it != cellClusters.end() && it->first == k; ++it) {
                                    const Plane& plane =
                                        mClusters[static_cast<std::size_t>(it->second)].plane;
                                    const double d = std::abs(plane.distance(p));
                                    if (d > plane.tolerance ||
                                        dot(mCloud.normals[i], plane.normal) < mCosAngle)
                                        continue;
                                    if (d < best || (d == best && it->second < pick)) {
                                        best = d;
                                        pick = it->second;
                                    }
                                }
                            }
                    joins[i] = pick;
                }
            });
        for (std::size_t i = 0; i < mLabels.size(); ++i) {
            if (joins[i] != kFree) mLabels[i] = joins[i];
        }
    }

    const PointCloud& mCloud;
    const SegmentSettings& mS;
    CellGrid mCells;
    double mTolerance;
    double mCosAngle;
    CubeMap mMap;
    std::vector<std::int32_t> mLabels;  // internal cluster index, or kFree
    std::vector<Cluster> mClusters;
};

}  // namespace

Segmentation segmentPlanes(const PointCloud& cloud, const SegmentSettings& s) {
    if (cloud.normals.size() != cloud.size()) throw InputError("segment: the points need normals");
    if (!(s.angleDegrees > 0 && s.angleDegrees < 90))
        throw InputError("segment: the angle must be in (0, 90) degrees");
    if (!(s.distance >= 0) || !(s.tolerance >= 0))
        throw InputError("segment: distances must be >= 0");
    if (s.minPoints < 3) throw InputError("segment: a cluster needs at least 3 points");
    if (cloud.size() > 0x7fffffffu)
        throw InputError("segment: more than 2^31 points; tile the input");
    const double spacing = estimateSpacing(cloud);
    Segmentation none;
    none.labels.assign(cloud.size(), kFree);
    none.unclustered = cloud.size();
    if (cloud.empty() || !(spacing > 0)) return none;
    const double distance = s.distance > 0 ? s.distance : 3.0 * spacing;
    const double tolerance = s.tolerance > 0 ? s.tolerance : spacing;
    Segmenter segmenter(cloud, s, distance, tolerance);
    int rounds = 0;
    while (rounds < s.maxRounds) {
        ++rounds;
        if (segmenter.round() == 0) break;
    }
    return segmenter.finish(spacing, distance, rounds);
}

std::vector<std::vector<std::uint32_t>> pointsByCluster(const Segmentation& seg) {
    std::vector<std::vector<std::uint32_t>> out(seg.clusters.size() + 1);
    for (std::uint32_t i = 0; i < seg.labels.size(); ++i) {
        const std::int32_t id = seg.labels[i];
        out[id > 0 ? static_cast<std::size_t>(id - 1) : seg.clusters.size()].push_back(i);
    }
    return out;
}

}  // namespace vdbrecon
