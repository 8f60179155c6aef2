// The splat against a brute-force oracle of its formula (Splat.h), and its invariances: SIMD
// width, far clusters, point order, taking the points; its refusals.
#include "vdbrecon/volume/Splat.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <random>
#include <string>
#include <utility>

#include "../engine/Clouds.h"
#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/Normals.h"
#include "vdbrecon/engine/PointCloudIo.h"

using namespace vdbrecon;
using namespace vdbrecon::test;

namespace {

// The splat's formula (Splat.h), evaluated directly in double precision: per leaf, the normal
// groups of the points within reach of it; per voxel, sums over every point.
class SplatOracle {
public:
    // @p shift: how far the points' origin lies from the lattice's anchor, in voxels
    // ((origin - latticeAnchor(origin, h)) / h).
    // @p C: the core radius (world units; 0 for none).
    // @p S: the largest stretch (SplatSettings::sparseStretch).
    SplatOracle(const PointCloud& c, double h, double radius, double W, const Vec3d& shift = {},
                double C = 0, double S = 1)
        : mCloud(c),
          mH(h),
          mR(radius),
          mW(W),
          mC(C < radius ? C : 0),
          mShift(shift),
          mHalfCurvature(c.size()),
          mShape(c.size(), Eigen::Matrix3d::Zero()),
          mKept(c.size()),
          mNoisy(c.size(), 1.0),
          mStretch(c.size(), 1.0),
          mByNoise(c.size(), false) {
        std::vector<double> spread(c.size(), 0.25);  // voxels
        if (S > 1) sparseStretches(S);
        // Each point's mean curvature from every other point (Splat.h): the weighted
        // least-squares fit of (n_j - n_i) = k (p_j - p_i) over the neighbours within its
        // radius R_i (R times its stretch) whose normals lie within 60 degrees, given a
        // neighbour's worth of weight.
        for (std::size_t i = 0; i < c.size(); ++i) {
            const double R = mR * mStretch[i];
            double num = 0, den = 0, sw = 0, height = 0, against = 0;
            // The shape operator's fit in a tangent basis (u, v) of this oracle's own making
            // (the splat's differs; the fit does not depend on it).
            const Eigen::Vector3d n(c.normals[i][0], c.normals[i][1], c.normals[i][2]);
            const Eigen::Vector3d axis =
                std::abs(n[0]) < 0.6 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
            const Eigen::Vector3d u = (axis - n * axis.dot(n)).normalized(), v = n.cross(u);
            double p11 = 0, p12 = 0, p22 = 0, q11 = 0, q12 = 0, q22 = 0, mm = 0;
            for (std::size_t j = 0; j < c.size(); ++j) {
                double d[3], dn[3], r2 = 0, cosine = 0, bend = 0, along = 0;
                for (int a = 0; a < 3; ++a) {
                    d[a] = double(c.positions[j][a]) - c.positions[i][a];
                    dn[a] = double(c.normals[j][a]) - c.normals[i][a];
                    r2 += d[a] * d[a];
                    cosine += double(c.normals[j][a]) * c.normals[i][a];
                    bend += dn[a] * d[a];
                    along += double(c.normals[j][a]) * d[a];
                }
                if (r2 >= R * R) continue;
                const double w = std::pow(1 - r2 / (R * R), 2);
                double ahead = 0;  // n_i . (p_j - p_i)
                for (int a = 0; a < 3; ++a) ahead += double(c.normals[i][a]) * d[a];
                if (cosine <= -0.5 && std::abs(ahead) < 0.75 * h) against += w;
                if (cosine < 0.5) continue;
                num += w * bend;
                den += w * r2;
                sw += w;
                height += w * along;
                const Eigen::Vector3d dv(d[0], d[1], d[2]), mv(dn[0], dn[1], dn[2]);
                const double d1 = u.dot(dv), d2 = v.dot(dv), m1 = u.dot(mv), m2 = v.dot(mv);
                p11 += w * d1 * d1;
                p12 += w * d1 * d2;
                p22 += w * d2 * d2;
                q11 += w * d1 * m1;
                q12 += w * (d2 * m1 + d1 * m2);
                q22 += w * d2 * m2;
                mm += w * (m1 * m1 + m2 * m2);
            }
            // Isolated (and dropped): less than a neighbour's worth of weight, outweighed by
            // samples facing the other way within 0.75 voxel along its normal (more than half
            // its same-side weight), or more than a voxel off the neighbours' tangent spheres
            // (of the point's own curvature).
            mKept[i] = sw >= 2 && against <= 0.5 * sw;
            if (!mKept[i] || den == 0) continue;
            mHalfCurvature[i] = 0.5 * std::clamp(num / den, -2 / R, 2 / R);
            // The anisotropy: the symmetric S = [s11 s12; s12 s22] of least squares for
            // m = S d, from its normal equations (Eigen), its traceless part, times its shares
            // (how well it fits, how wide the neighbours spread), within 2 / R - |k|; as the
            // 3 x 3 form A = a (u u^T - v v^T) + b (u v^T + v u^T), f gaining d^T A d / 2.
            if (mm > 0 && p11 + p22 > 0) {
                Eigen::Matrix3d m;
                m << p11, p12, 0, p12, p11 + p22, p12, 0, p12, p22;
                const Eigen::Vector3d rhs(q11, q12, q22);
                const Eigen::Vector3d sol = m.fullPivLu().solve(rhs);
                const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> tangentSpread(
                    (Eigen::Matrix2d() << p11, p12, p12, p22).finished());
                const double ratio =
                    tangentSpread.eigenvalues()[0] / tangentSpread.eigenvalues()[1];
                const double unexplained = (mm - sol.dot(rhs)) / mm;
                const double share = std::clamp((ratio - 0.1) / 0.1, 0.0, 1.0) *
                                     std::clamp((0.1 - unexplained) / 0.05, 0.0, 1.0);
                double a = 0.5 * (sol[0] - sol[2]), b = sol[1];
                const double room = 2 / R - std::abs(2 * mHalfCurvature[i]);
                const double size = std::hypot(a, b);
                const double scale =
                    room <= 0 || share == 0 ? 0.0 : share * std::min(1.0, room / size);
                a *= scale, b *= scale;
                mAnisotropic += scale > 0 && std::hypot(a, b) * h > 0.05;
                for (int r = 0; r < 3; ++r) {
                    for (int q = 0; q < 3; ++q) {
                        mShape[i](r, q) =
                            a * (u[r] * u[q] - v[r] * v[q]) + b * (u[r] * v[q] + v[r] * u[q]);
                    }
                }
            }
            mKept[i] = std::abs((mHalfCurvature[i] * den - height) / (sw - 1)) <= h;
            if (!mKept[i] || mC == 0) continue;
            // The RMS distance of the same-side neighbours within the core radius from the
            // point's tangent sphere (its own curvature), weighted (1 - r^2 / C^2)^2, itself
            // included (at 0); 0.25 voxel without a neighbour there.
            double wc = 0, we2 = 0;
            for (std::size_t j = 0; j < c.size(); ++j) {
                double d[3], r2 = 0, cosine = 0, along = 0;
                for (int a = 0; a < 3; ++a) {
                    d[a] = double(c.positions[i][a]) - c.positions[j][a];
                    r2 += d[a] * d[a];
                    cosine += double(c.normals[j][a]) * c.normals[i][a];
                    along += double(c.normals[j][a]) * d[a];
                }
                if (r2 >= mC * mC || cosine < 0.5) continue;
                const double w = std::pow(1 - r2 / (mC * mC), 2);
                const double e = along + mHalfCurvature[i] * r2;
                wc += w;
                we2 += w * e * e;
            }
            if (wc > 1) spread[i] = std::sqrt(we2 / (wc - 1)) / h;
        }
        // Each cell's (4^3 voxels) noise share: its kept points' mean spread from 0.2 voxel
        // (0) to 0.25 (1).
        std::map<std::array<int, 3>, std::pair<double, int>> cells;
        for (std::size_t i = 0; i < c.size(); ++i) {
            if (!mKept[i]) continue;
            auto& [sum, count] = cells[cellOf(i)];
            sum += spread[i];
            ++count;
        }
        for (std::size_t i = 0; i < c.size(); ++i) {
            auto it = cells.find(cellOf(i));
            if (mC > 0 && it != cells.end()) {
                const double mean = it->second.first / it->second.second;
                mNoisy[i] = std::clamp((mean - 0.2) / 0.05, 0.0, 1.0);
                mMixedPoints += mNoisy[i] > 0 && mNoisy[i] < 1;
            }
        }
        if (mC == 0 || S <= 1) return;
        // The noisy stretch: the mean spread of the kept points of the cells around a point's
        // cell (3 x 3 x 3), from 0.2 voxel (1) to 0.4 (S) in whole steps of 0.25, where it
        // exceeds the point's own; its curvature then within the stretched radius's limits.
        for (std::size_t i = 0; i < c.size(); ++i) {
            const double mean = regionMean(cells, cellOf(i));
            if (!(mean > 0.2)) continue;
            const double share = std::min(1.0, (mean - 0.2) / 0.2);
            const double stretch = std::min(S, 1 + 0.25 * std::floor(share * (S - 1) / 0.25));
            if (stretch <= mStretch[i]) continue;
            mStretch[i] = stretch;
            mByNoise[i] = true;
            const double most = 1 / (mR * stretch);
            mHalfCurvature[i] = std::clamp(mHalfCurvature[i], -most, most);
            // The anisotropy's form has the norm sqrt(2) |(a, b)|.
            const double size = mShape[i].norm() / std::sqrt(2.0);
            const double room = std::max(0.0, 2 * most - 2 * std::abs(mHalfCurvature[i]));
            if (size > room) mShape[i] *= room / size;
        }
    }

    struct Value {
        bool active = false, sure = false;  // sure: not within rounding of the band's rim
        double d = 0;
    };
    Value at(const openvdb::Coord& ijk) {
        const openvdb::Coord leaf(ijk.x() >> 3, ijk.y() >> 3, ijk.z() >> 3);
        auto it = mGroups.find(leaf);
        if (it == mGroups.end()) it = mGroups.emplace(leaf, groupsOf(leaf)).first;
        const Groups& g = it->second;
        const double x[3] = {(ijk.x() - mShift[0]) * mH, (ijk.y() - mShift[1]) * mH,
                             (ijk.z() - mShift[2]) * mH};
        std::vector<double> sw(g.count, 0.0), swd(g.count, 0.0), sc(g.count, 0.0),
            scd(g.count, 0.0), snw(g.count, 0.0);
        Value v;
        bool inside = false;
        double rim = 1e300;
        for (std::size_t i = 0; i < mCloud.size(); ++i) {
            if (!mKept[i]) continue;
            const Vec3f& p = mCloud.positions[i];
            const double d[3] = {x[0] - p[0], x[1] - p[1], x[2] - p[2]};
            const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            const double s = mStretch[i], R = mR * s;
            // Within the point's own band: r <= s min(R, W) (activity); how near it is to the
            // rim, for `sure`.
            const double limit = s * std::min(mR, mW);
            inside |= r2 <= limit * limit;
            rim = std::min(rim, std::abs(std::sqrt(r2) - limit));
            if (r2 >= R * R) continue;
            const double w = std::pow(1 - r2 / (R * R), 4);
            const int k = g.ofPoint.at(i);
            const Eigen::Vector3d dv(d[0], d[1], d[2]);
            const double f = mCloud.normals[i][0] * d[0] + mCloud.normals[i][1] * d[1] +
                             mCloud.normals[i][2] * d[2] + mHalfCurvature[i] * r2 +
                             0.5 * dv.dot(mShape[i] * dv);
            sw[k] += w;
            swd[k] += w * f;
            // With a core: (1 - r^2 / C^2)^4 + 0.02 w, and the noise shares' weight.
            const double wc = std::pow(std::max(0.0, 1 - r2 / (mC * mC)), 4) + 0.02 * w;
            sc[k] += wc;
            scd[k] += wc * f;
            snw[k] += w * mNoisy[i];
        }
        v.active = inside;
        v.sure = rim > 1e-6;
        if (!v.active) return v;
        const double wmax = *std::max_element(sw.begin(), sw.end());
        std::vector<double> D(g.count), S(g.count), M(g.count);
        for (int a = 0; a < g.count; ++a) {
            D[a] = sw[a] > 0 ? swd[a] / sw[a] : 0;
            // With a core: the core's average where the points are clean, the support's where
            // they are noisy, by the weighted mean of their noise shares.
            if (mC > 0 && sw[a] > 0) {
                const double narrow = scd[a] / sc[a];
                D[a] = narrow + snw[a] / sw[a] * (D[a] - narrow);
            }
            S[a] = std::min(1.0, 2 * sw[a] / wmax);
        }
        double U = -1e300;
        for (int a = 0; a < g.count; ++a) {
            if (sw[a] == 0) continue;
            M[a] = D[a];
            for (int b = 0; b < g.count; ++b) {
                if (b != a && sw[b] > 0 && g.convex[a][b])
                    M[a] = std::max(M[a], D[a] + S[b] * (D[b] - D[a]));
            }
            U = std::max(U, M[a]);
        }
        mCreaseVoxels += std::count_if(sw.begin(), sw.end(), [](double w) { return w > 0; }) > 1;
        v.d = U;
        for (int a = 0; a < g.count; ++a) {
            if (sw[a] > 0) v.d = std::min(v.d, M[a] + (1 - S[a]) * (U - M[a]));
        }
        v.d = std::clamp(v.d, -mW, mW);
        return v;
    }

    // How many points have a noise share strictly between 0 and 1.
    std::size_t mixedPoints() const { return mMixedPoints; }
    // How many points have an anisotropy above 0.05 per voxel.
    std::size_t anisotropicPoints() const { return mAnisotropic; }

    // How many points are isolated.
    std::size_t dropped() const { return std::count(mKept.begin(), mKept.end(), false); }

    // How many kept points are stretched, and how many of those by the noisy rule.
    std::size_t stretched() const {
        std::size_t n = 0;
        for (std::size_t i = 0; i < mStretch.size(); ++i) n += mKept[i] && mStretch[i] > 1;
        return n;
    }
    std::size_t noisyStretched() const {
        return static_cast<std::size_t>(std::count(mByNoise.begin(), mByNoise.end(), true));
    }

    // How many active voxels had more than one group present.
    std::size_t creaseVoxels() const { return mCreaseVoxels; }

private:
    struct Groups {
        int count = 1;
        std::map<std::size_t, int> ofPoint;
        std::vector<std::vector<bool>> convex;
    };

    static int bin(const Vec3f& n) {
        int axis = 0;
        for (int a = 1; a < 3; ++a) {
            if (std::abs(n[a]) > std::abs(n[axis])) axis = a;
        }
        auto third = [&](int k) {
            const double u = n[k] / std::abs(n[axis]);
            return u < -1.0 / 3 ? 0 : (u <= 1.0 / 3 ? 1 : 2);
        };
        return (2 * axis + (n[axis] < 0)) * 9 + third((axis + 1) % 3) * 3 + third((axis + 2) % 3);
    }

    static Groups oneGroup(const std::map<int, std::vector<std::size_t>>& bins) {
        Groups g;
        for (const auto& [b, points] : bins) {
            for (std::size_t i : points) g.ofPoint[i] = 0;
        }
        return g;
    }

    // Each point's own stretch (Splat.h): 1 where more than 6 same-side neighbours (normals
    // within 60 degrees, the point itself included) lie within 0.6 R and cover the disc around
    // it (their tangent second moments about it: the smaller eigenvalue at least 0.2 of the
    // larger); else the least of 1.25, 1.5, ..., S at which they do, or 1 where none does.
    // Then every point takes the mean over the points of the cells around its own (3 x 3 x
    // 3), snapped to 1 below 1.125.
    void sparseStretches(double S) {
        const PointCloud& c = mCloud;
        const double probe = 0.6 * mR;
        std::vector<double> steps;
        for (int j = 0; 1 + 0.25 * j < S; ++j) steps.push_back(1 + 0.25 * j);
        steps.push_back(S);
        std::vector<double> own(c.size(), 1.0);
        for (std::size_t i = 0; i < c.size(); ++i) {
            const Eigen::Vector3d n(c.normals[i][0], c.normals[i][1], c.normals[i][2]);
            std::vector<std::pair<double, Eigen::Vector3d>> near;
            for (std::size_t j = 0; j < c.size(); ++j) {
                const Eigen::Vector3d d(double(c.positions[j][0]) - c.positions[i][0],
                                        double(c.positions[j][1]) - c.positions[i][1],
                                        double(c.positions[j][2]) - c.positions[i][2]);
                const double cosine = double(c.normals[j][0]) * c.normals[i][0] +
                                      double(c.normals[j][1]) * c.normals[i][1] +
                                      double(c.normals[j][2]) * c.normals[i][2];
                if (cosine >= 0.5) near.emplace_back(d.norm(), d - n * n.dot(d));
            }
            for (double step : steps) {
                Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
                int count = 0;
                for (const auto& [r, t] : near) {
                    if (r >= probe * step) continue;
                    m += t * t.transpose();
                    ++count;
                }
                // The tangent moments' two eigenvalues: the largest two of m (its third,
                // along n, is 0).
                const Eigen::Vector3d e =
                    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m).eigenvalues();
                if (count > 6 && e[1] >= 0.2 * e[2]) {
                    own[i] = step;
                    break;
                }
            }
        }
        std::map<std::array<int, 3>, std::pair<double, int>> cells;
        for (std::size_t i = 0; i < c.size(); ++i) {
            auto& [sum, count] = cells[cellOf(i)];
            sum += own[i];
            ++count;
        }
        for (std::size_t i = 0; i < c.size(); ++i) {
            const double mean = regionMean(cells, cellOf(i));
            mStretch[i] = mean >= 1.125 ? mean : 1.0;
        }
    }

    // The mean over the cells around `cell` (3 x 3 x 3) of their sums of a value and counts:
    // sum over sum; NaN where they hold none.
    static double regionMean(const std::map<std::array<int, 3>, std::pair<double, int>>& cells,
                             const std::array<int, 3>& cell) {
        double sum = 0, count = 0;
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dz = -1; dz <= 1; ++dz) {
                    auto it = cells.find({cell[0] + dx, cell[1] + dy, cell[2] + dz});
                    if (it == cells.end()) continue;
                    sum += it->second.first;
                    count += it->second.second;
                }
        return count > 0 ? sum / count : NAN;
    }

    // A point's cell of 4^3 voxels.
    std::array<int, 3> cellOf(std::size_t i) const {
        std::array<int, 3> cell;
        for (int a = 0; a < 3; ++a)
            cell[a] = int(std::floor((mCloud.positions[i][a] / mH + mShift[a]) / 4));
        return cell;
    }

    Groups groupsOf(const openvdb::Coord& leaf) const {
        std::map<int, std::vector<std::size_t>> bins;
        for (std::size_t i = 0; i < mCloud.size(); ++i) {
            const double reach = mStretch[i] * std::max(mR, mW) / mH;
            bool in = true;
            for (int a = 0; a < 3; ++a) {
                const double q = mCloud.positions[i][a] / mH + mShift[a] - 8 * leaf[a];
                in &= q >= -reach && q <= 7 + reach;
            }
            if (in && mKept[i]) bins[bin(mCloud.normals[i])].push_back(i);
        }
        auto meanNormal = [&](const std::vector<std::size_t>& points) {
            Vec3d m{0, 0, 0};
            for (std::size_t i : points) {
                for (int a = 0; a < 3; ++a) m[a] += mCloud.normals[i][a];
            }
            const double len = std::hypot(m[0], m[1], m[2]);
            return Vec3d{m[0] / len, m[1] / len, m[2] / len};
        };
        auto dot = [](const Vec3d& a, const Vec3d& b) {
            return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        };
        // Large bins, then their groups: connected components under "within 30 degrees".
        std::vector<int> large;
        std::map<int, Vec3d> mean;
        for (const auto& [b, points] : bins) {
            mean[b] = meanNormal(points);
            if (points.size() >= 8) large.push_back(b);
        }
        std::map<int, int> groupOfBin;
        int groups = 0;
        for (int b : large) {
            if (groupOfBin.count(b)) continue;
            std::vector<int> stack{b};
            groupOfBin[b] = groups;
            while (!stack.empty()) {
                const int c = stack.back();
                stack.pop_back();
                for (int o : large) {
                    if (!groupOfBin.count(o) &&
                        dot(mean[c], mean[o]) >= std::cos(std::numbers::pi / 6)) {
                        groupOfBin[o] = groups;
                        stack.push_back(o);
                    }
                }
            }
            ++groups;
        }
        if (groups < 2 || groups > 4) return oneGroup(bins);
        Groups g;
        for (const auto& [b, points] : bins) {
            if (groupOfBin.count(b)) continue;
            int best = large.front();
            for (int o : large) {
                if (dot(mean[b], mean[o]) > dot(mean[b], mean[best])) best = o;
            }
            groupOfBin[b] = groupOfBin[best];
        }
        std::vector<std::vector<std::size_t>> members(groups);
        for (const auto& [b, points] : bins) {
            for (std::size_t i : points) {
                g.ofPoint[i] = groupOfBin[b];
                members[groupOfBin[b]].push_back(i);
            }
        }
        // Each group must be a plane, and no two may face more than 135 degrees apart.
        std::vector<Vec3d> centroid(groups), normal(groups);
        for (int k = 0; k < groups; ++k) {
            normal[k] = meanNormal(members[k]);
            Vec3d sum{0, 0, 0};
            centroid[k] = {0, 0, 0};
            for (std::size_t i : members[k]) {
                for (int a = 0; a < 3; ++a) {
                    centroid[k][a] += mCloud.positions[i][a] / members[k].size();
                    sum[a] += mCloud.normals[i][a];
                }
            }
            double rms = 0;
            for (std::size_t i : members[k]) {
                const Vec3d off{mCloud.positions[i][0] - centroid[k][0],
                                mCloud.positions[i][1] - centroid[k][1],
                                mCloud.positions[i][2] - centroid[k][2]};
                rms += std::pow(dot(normal[k], off) / mH, 2) / members[k].size();
            }
            if (std::hypot(sum[0], sum[1], sum[2]) <
                    std::cos(std::numbers::pi / 12) * members[k].size() ||
                std::sqrt(rms) > 0.5) {
                return oneGroup(bins);
            }
            for (int o = 0; o < k; ++o) {
                if (dot(normal[k], normal[o]) < std::cos(0.75 * std::numbers::pi))
                    return oneGroup(bins);
            }
        }
        // Convex: no point of either group more than 1.5 voxels in front of the other's plane.
        std::vector<std::vector<double>> front(groups, std::vector<double>(groups, -1e300));
        for (int k = 0; k < groups; ++k) {
            for (std::size_t i : members[k]) {
                for (int a = 0; a < groups; ++a) {
                    const Vec3d off{mCloud.positions[i][0] - centroid[a][0],
                                    mCloud.positions[i][1] - centroid[a][1],
                                    mCloud.positions[i][2] - centroid[a][2]};
                    front[k][a] = std::max(front[k][a], dot(normal[a], off) / mH);
                }
            }
        }
        g.count = groups;
        g.convex.assign(groups, std::vector<bool>(groups, false));
        for (int a = 0; a < groups; ++a) {
            for (int b = 0; b < groups; ++b)
                g.convex[a][b] = a != b && front[a][b] <= 1.5 && front[b][a] <= 1.5;
        }
        return g;
    }

    const PointCloud& mCloud;
    double mH, mR, mW, mC;
    Vec3d mShift;
    std::vector<double> mHalfCurvature;   // per point, 1 / world units
    std::vector<Eigen::Matrix3d> mShape;  // per point: its anisotropy's form A (SplatOracle())
    std::vector<bool> mKept;              // per point: not isolated
    std::vector<double> mNoisy;           // per point: its cell's noise share (with a core)
    std::vector<double> mStretch;         // per point: its stretch
    std::vector<bool> mByNoise;           // per point: stretched by the noisy rule
    std::size_t mMixedPoints = 0;         // points of a noise share strictly between 0 and 1
    std::size_t mAnisotropic = 0;
    std::map<openvdb::Coord, Groups> mGroups;
    std::size_t mCreaseVoxels = 0;
};

}  // namespace

namespace {

// A box's convex corner (three faces, so leaves there see creases), a small sphere (its leaves
// see normals turn by more than 30 degrees between bins) and a flat patch beside them (one
// group), for a voxel size of 0.01.
PointCloud oracleScene() {
    PointCloud cube = cubePoints(350, -0.18, 0.15, 0.0005, 6, true);
    const PointCloud sphere = spherePoints(300, 0.1, 0.002, 4);
    cube.positions.insert(cube.positions.end(), sphere.positions.begin(), sphere.positions.end());
    cube.normals.insert(cube.normals.end(), sphere.normals.begin(), sphere.normals.end());
    std::mt19937_64 rng(6);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < 400; ++i) {
        cube.positions.push_back({float(0.02 + 0.1 * u(rng)), float(-0.14 + 0.1 * u(rng)), -0.12f});
        cube.normals.push_back({0, 0, 1});
    }
    // A cylinder of radius 3 voxels along z: its two principal curvatures differ, so its
    // points get an anisotropy.
    for (int i = 0; i < 800; ++i) {
        const double angle = 2 * std::numbers::pi * u(rng), z = -0.05 + 0.1 * u(rng);
        const double nx = std::cos(angle), ny = std::sin(angle);
        cube.positions.push_back({float(-0.13 + 0.03 * nx), float(-0.13 + 0.03 * ny), float(z)});
        cube.normals.push_back({float(nx), float(ny), 0.0f});
    }
    // Isolated points, which the splat drops: three alone in space, and two in the patch whose
    // normals are at odds with all around them.
    for (int i = 0; i < 3; ++i) {
        cube.positions.push_back({0.08f + 0.04f * i, 0.12f, 0.1f});
        cube.normals.push_back({0, 1, 0});
    }
    cube.positions.push_back({0.05f, -0.1f, -0.12f});
    cube.normals.push_back({0, 0, -1});
    cube.positions.push_back({0.09f, -0.07f, -0.12f});
    cube.normals.push_back({1, 0, 0});
    // A sparse patch, a jittered grid three voxels apart: its points are stretched.
    for (int i = 0; i < 6; ++i) {
        for (int j = 0; j < 6; ++j) {
            cube.positions.push_back({float(-0.22 + 0.025 * i + 0.008 * (u(rng) - 0.5)),
                                      float(0.02 + 0.025 * j + 0.008 * (u(rng) - 0.5)), 0.13f});
            cube.normals.push_back({0, 0, 1});
        }
    }
    // And six flipped ones together in the patch: not alone, but outweighed by the patch's
    // samples facing the other way at the same place.
    for (int i = 0; i < 6; ++i) {
        cube.positions.push_back({0.07f + 0.002f * i, -0.09f, -0.12f});
        cube.normals.push_back({0, 0, -1});
    }
    return cube;
}

// The oracle scene and a larger noisy sphere (20,000 points, radius 0.3, noise 0.005) around
// it, drawn with `seed`: enough leaves to compare two splats of the same points on.
PointCloud oracleSceneAndSphere(std::uint64_t seed) {
    PointCloud c = oracleScene();
    const PointCloud sphere = spherePoints(20'000, 0.3, 0.005, seed);
    c.positions.insert(c.positions.end(), sphere.positions.begin(), sphere.positions.end());
    c.normals.insert(c.normals.end(), sphere.normals.begin(), sphere.normals.end());
    return c;
}

// Every active voxel of `a` is active in `b` with the same bits.
void expectSameVoxels(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b) {
    auto acc = b.getConstAccessor();
    for (auto it = a.cbeginValueOn(); it; ++it) {
        ASSERT_TRUE(acc.isValueOn(it.getCoord())) << it.getCoord();
        const float x = *it, y = acc.getValue(it.getCoord());
        ASSERT_EQ(std::memcmp(&x, &y, sizeof x), 0)
            << it.getCoord() << ": " << x << " against " << y;
    }
}

}  // namespace

TEST(Splat, EveryVoxelMatchesTheFormulaByBruteForce) {
    const PointCloud cube = oracleScene();
    const Vec3d origin{1.5, -2.0, 0.25};
    struct Case {
        double radiusVoxels, coreVoxels;
        int lanes;
    };
    for (const auto& [radiusVoxels, coreVoxels, lanes] : {Case{0.0, 0.0, 8},
                                                          {0.0, 0.0, 16},
                                                          {3.0, 0.0, 8},
                                                          {3.0, 0.0, 16},
                                                          {0.0, 2.0, 8},
                                                          {0.0, 2.0, 16}}) {
        SCOPED_TRACE(testing::Message() << "radius " << radiusVoxels << ", core " << coreVoxels
                                        << ", " << lanes << " lanes");
        SplatSettings s;
        s.voxelSize = 0.01;
        s.radiusVoxels = radiusVoxels;
        s.coreVoxels = coreVoxels;
        s.simdLanes = lanes;
        auto grid = splatPoints(cube.positions, cube.normals, origin, s);
        const double h = 0.01, W = 3 * h, R = (radiusVoxels > 0 ? radiusVoxels : 4.5) * h;
        // The origin is off the lattice's anchor (by 150, -200 and 25 voxels): voxel centres
        // lie at multiples of h in world coordinates, not at the origin.
        const Vec3d anchor = latticeAnchor(origin, h);
        const Vec3d shift{(origin[0] - anchor[0]) / h, (origin[1] - anchor[1]) / h,
                          (origin[2] - anchor[2]) / h};
        ASSERT_GT(std::abs(shift[0]), 100.0);
        SplatOracle oracle(cube, h, R, W, shift, coreVoxels * h, s.sparseStretch);
        // Every voxel of the points' bounds widened by the reach: active exactly when a point
        // lies within min(R, W) (up to rounding at the rim), with the formula's value.
        const openvdb::Coord moved(int(std::lround(shift[0])), int(std::lround(shift[1])),
                                   int(std::lround(shift[2])));
        const openvdb::CoordBBox box(openvdb::Coord(-23) + moved, openvdb::Coord(17) + moved);
        auto acc = grid->getConstAccessor();
        std::size_t checked = 0;
        for (auto ijk = box.begin(); ijk; ++ijk) {
            const SplatOracle::Value v = oracle.at(*ijk);
            if (v.sure) {
                ASSERT_EQ(acc.isValueOn(*ijk), v.active) << *ijk;
            }
            if (!acc.isValueOn(*ijk) || !v.active) continue;
            ASSERT_NEAR(acc.getValue(*ijk), v.d, 1e-6) << *ijk;
            ++checked;
        }
        EXPECT_GT(checked, 5000u);
        EXPECT_GE(oracle.dropped(), 11u);        // the eleven placed (and one of the others: 12)
        EXPECT_GT(oracle.creaseVoxels(), 100u);  // measured: 260 and 209
        EXPECT_GT(oracle.anisotropicPoints(), 400u);  // the cylinder's
        EXPECT_GE(oracle.stretched(), 36u);           // the sparse patch's, and more
        // With the core, the noise shares between 0 and 1 are exercised too (measured: 76),
        // and the noisy stretch (the small sphere's noise).
        if (coreVoxels > 0) {
            EXPECT_GT(oracle.mixedPoints(), 20u);
            EXPECT_GT(oracle.noisyStretched(), 20u);
        }
        // And the world transform puts index (0, 0, 0) at the lattice's anchor.
        EXPECT_EQ(grid->indexToWorld(openvdb::Coord(0)),
                  openvdb::Vec3d(anchor[0], anchor[1], anchor[2]));
    }
}

TEST(Splat, EightAndSixteenLaneKernelsGiveTheSameGridBitForBit) {
    // Both widths run on any CPU (the 16-lane kernel has a generic build too), so this
    // compares the two kernels' code, not only this machine's pick; on a CPU with AVX-512, the
    // 8-lane run also takes the scalar builders of the kernel's point lists and of the
    // curvature fits' neighbours, and the 16-lane run the AVX-512 ones.
    const PointCloud c = oracleSceneAndSphere(8);
    for (const double radiusVoxels : {0.0, 3.0}) {
        SCOPED_TRACE(radiusVoxels);
        SplatSettings s;
        s.voxelSize = 0.01;
        s.radiusVoxels = radiusVoxels;
        s.simdLanes = 8;
        const auto eight = splatPoints(c.positions, c.normals, {0, 0, 0}, s);
        s.simdLanes = 16;
        const auto sixteen = splatPoints(c.positions, c.normals, {0, 0, 0}, s);
        ASSERT_GT(eight->activeVoxelCount(), 50'000u);  // measured: 95,755 for either radius
        ASSERT_EQ(eight->activeVoxelCount(), sixteen->activeVoxelCount());
        expectSameVoxels(*eight, *sixteen);
    }
    SplatSettings odd;
    odd.simdLanes = 4;
    EXPECT_THROW(splatPoints(c.positions, c.normals, {0, 0, 0}, odd), InputError);
}

TEST(Splat, AFarClusterLeavesTheOthersVoxelsBitForBit) {
    // The points are bucketed by a radix sort on their cells relative to the lowest: a second
    // sphere far away must not change either sphere's voxels, which see the same points in the
    // same order. 4,000 voxels away the 40,000 points' indices (16 bits) and cell keys (3 x 10
    // bits) share one word in the sort; 280,000 voxels away the keys take 3 x 17 bits, too many
    // for that, and each sphere alone still fits it: the two layouts of the sort must agree.
    const PointCloud near = spherePoints(20'000, 0.3, 0.002, 9);
    SplatSettings s;
    s.voxelSize = 0.01;
    const auto alone = splatPoints(near.positions, near.normals, {0, 0, 0}, s);
    ASSERT_GT(alone->activeVoxelCount(), 10'000u);
    for (const Vec3f offset : {Vec3f{40.0f, -30.0f, 20.0f}, Vec3f{2800.0f, -2800.0f, 2800.0f}}) {
        SCOPED_TRACE(testing::Message() << offset[0] << ", " << offset[1] << ", " << offset[2]);
        PointCloud far, both = near;
        for (std::size_t i = 0; i < near.size(); ++i) {
            const Vec3f& p = near.positions[i];
            far.positions.push_back({p[0] + offset[0], p[1] + offset[1], p[2] + offset[2]});
            far.normals.push_back(near.normals[i]);
        }
        both.positions.insert(both.positions.end(), far.positions.begin(), far.positions.end());
        both.normals.insert(both.normals.end(), far.normals.begin(), far.normals.end());
        const auto farAlone = splatPoints(far.positions, far.normals, {0, 0, 0}, s);
        const auto together = splatPoints(both.positions, both.normals, {0, 0, 0}, s);
        // The far copy differs from the near sphere by float rounding, so it has its own count.
        ASSERT_GT(farAlone->activeVoxelCount(), 10'000u);
        EXPECT_EQ(together->activeVoxelCount(),
                  alone->activeVoxelCount() + farAlone->activeVoxelCount());
        expectSameVoxels(*alone, *together);
        expectSameVoxels(*farAlone, *together);
    }
}

TEST(Splat, PointsTheKeysCannotHoldAreRefusedByIndex) {
    // 2^22 voxels from the origin (less the reach and a leaf) is as far as the cell keys go;
    // past it, and for a point that is not finite, the splat names the point, not garbage.
    const PointCloud c = spherePoints(1'000, 0.3, 0.0, 3);
    SplatSettings s;
    s.voxelSize = 0.01;
    for (const float bad : {42'000.0f, -42'000.0f, std::numeric_limits<float>::quiet_NaN(),
                            std::numeric_limits<float>::infinity()}) {
        SCOPED_TRACE(bad);
        for (int axis = 0; axis < 3; ++axis) {
            PointCloud d = c;
            d.positions[617][axis] = bad;
            try {
                splatPoints(d.positions, d.normals, {0, 0, 0}, s);
                ADD_FAILURE() << "no error, axis " << axis;
            } catch (const InputError& e) {
                EXPECT_NE(std::string(e.what()).find("point 617 "), std::string::npos) << e.what();
            }
        }
    }
    // Just inside the limit (41,900 m is 4,190,000 voxels): splatted.
    PointCloud inside = c;
    for (Vec3f& p : inside.positions) p[0] += 41'900.0f;
    EXPECT_GT(splatPoints(inside.positions, inside.normals, {0, 0, 0}, s)->activeVoxelCount(),
              1'000u);
    // A reach of thousands of voxels is refused too.
    SplatSettings wide = s;
    wide.fillHolesVoxels = 600;
    EXPECT_THROW(splatPoints(c.positions, c.normals, {0, 0, 0}, wide), InputError);
    wide.fillHolesVoxels = 0;
    wide.radiusVoxels = 300;
    EXPECT_THROW(splatPoints(c.positions, c.normals, {0, 0, 0}, wide), InputError);
}

TEST(Splat, ShuffledPointsGiveTheSameGridBitForBit) {
    // Each cell's points are summed in the order of their values, not of the input, so files
    // that list the same points differently give the same grid (and the untiled run need not
    // sort its points to meet the tiles, which see them in another order). Duplicates included.
    PointCloud c = oracleSceneAndSphere(10);
    for (std::size_t i = 0; i < 500; ++i) {
        c.positions.push_back(c.positions[i * 7]);
        c.normals.push_back(c.normals[i * 7]);
    }
    std::vector<std::size_t> order(c.size());
    std::iota(order.begin(), order.end(), std::size_t(0));
    std::shuffle(order.begin(), order.end(), std::mt19937_64(11));
    PointCloud shuffled;
    for (const std::size_t i : order) {
        shuffled.positions.push_back(c.positions[i]);
        shuffled.normals.push_back(c.normals[i]);
    }
    SplatSettings s;
    s.voxelSize = 0.01;
    const auto a = splatPoints(c.positions, c.normals, {0, 0, 0}, s);
    const auto b = splatPoints(shuffled.positions, shuffled.normals, {0, 0, 0}, s);
    ASSERT_GT(a->activeVoxelCount(), 50'000u);
    ASSERT_EQ(a->activeVoxelCount(), b->activeVoxelCount());
    expectSameVoxels(*a, *b);
}

TEST(Splat, TakingThePointsGivesTheSameGridBitForBit) {
    // The overload that takes the points frees them midway; it must splat the same way, with
    // and without the second, wider splat of hole filling, which reads the points again.
    const PointCloud c = oracleSceneAndSphere(12);
    for (const double holes : {0.0, 4.0}) {
        SCOPED_TRACE(holes);
        SplatSettings s;
        s.voxelSize = 0.01;
        s.fillHolesVoxels = holes;
        const auto kept = splatPoints(c.positions, c.normals, {0, 0, 0}, s);
        std::vector<Vec3f> positions = c.positions, normals = c.normals;
        const auto taken = splatPoints(std::move(positions), std::move(normals), {0, 0, 0}, s);
        EXPECT_TRUE(positions.empty() && normals.empty());
        ASSERT_GT(kept->activeVoxelCount(), 50'000u);
        ASSERT_EQ(kept->activeVoxelCount(), taken->activeVoxelCount());
        expectSameVoxels(*kept, *taken);
        EXPECT_EQ(kept->background(), taken->background());
    }
    std::vector<Vec3f> positions = c.positions, fewer(c.normals.begin(), c.normals.end() - 1);
    EXPECT_THROW(splatPoints(std::move(positions), std::move(fewer), {0, 0, 0}, SplatSettings{}),
                 InputError);
}
