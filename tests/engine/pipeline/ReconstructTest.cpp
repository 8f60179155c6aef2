// Oriented points to level set to mesh: accuracy, topology, sheets, offsets, an oracle,
// determinism.
#include "vdbrecon/engine/ReconstructVolume.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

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

#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/Normals.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/Splat.h"

using namespace vdbrecon;

namespace {

// Uniform samples on a sphere of radius r around the origin with exact outward normals and
// optional Gaussian noise along the normal.
PointCloud spherePoints(std::size_t n, double r, double noise, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> g(0.0, 1.0);
    PointCloud c;
    for (std::size_t i = 0; i < n; ++i) {
        const double z = 2 * u(rng) - 1, a = 2 * std::numbers::pi * u(rng);
        const double s = std::sqrt(1 - z * z);
        const Vec3d d{s * std::cos(a), s * std::sin(a), z};
        const double rr = r + noise * g(rng);
        c.positions.push_back({float(rr * d[0]), float(rr * d[1]), float(rr * d[2])});
        c.normals.push_back({float(d[0]), float(d[1]), float(d[2])});
    }
    return c;
}

// Samples on the six faces of an axis-aligned cube [lo, lo + side]^3, exact outward normals,
// Gaussian noise of the given deviation along them; `corner`: only the three faces that meet
// at (lo + side)^3.
PointCloud cubePoints(std::size_t perFace, double lo, double side, double noise, std::uint64_t seed,
                      bool corner = false) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> g(0.0, noise);
    PointCloud c;
    for (int face = corner ? 1 : 0; face < 6; face += corner ? 2 : 1) {
        const int axis = face / 2;
        for (std::size_t i = 0; i < perFace; ++i) {
            Vec3f p, n{0, 0, 0};
            p[axis] = float(lo + (face % 2) * side + (face % 2 ? 1 : -1) * g(rng));
            p[(axis + 1) % 3] = float(lo + side * u(rng));
            p[(axis + 2) % 3] = float(lo + side * u(rng));
            n[axis] = face % 2 ? 1.0f : -1.0f;
            c.positions.push_back(p);
            c.normals.push_back(n);
        }
    }
    return c;
}

// Distance from p to the surface of the axis-aligned box [lo, hi]^3.
double boxDistance(const Vec3d& p, double lo, double hi) {
    const double c = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
    double outside = 0, inside = -1e300;
    for (int a = 0; a < 3; ++a) {
        const double q = std::abs(p[a] - c) - half;
        outside += std::pow(std::max(q, 0.0), 2);
        inside = std::max(inside, q);
    }
    return std::abs(std::sqrt(outside) + std::min(inside, 0.0));
}

struct SphereError {
    double mean = 0, worst = 0;
};
SphereError sphereError(const TriangleMesh& m, double r, const Vec3d& center = {0, 0, 0}) {
    SphereError e;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        const double d =
            std::abs(std::hypot(w[0] - center[0], w[1] - center[1], w[2] - center[2]) - r);
        e.mean += d;
        e.worst = std::max(e.worst, d);
    }
    e.mean /= static_cast<double>(std::max<std::size_t>(1, m.vertexCount()));
    return e;
}

ReconstructSettings voxel(double v) {
    ReconstructSettings s;
    s.voxelSize = v;
    return s;
}

}  // namespace

namespace {

// Fraction of normals agreeing in sign with the reference normals.
double agreement(const PointCloud& c, const PointCloud& ref) {
    std::size_t same = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        const Vec3f &a = c.normals[i], &b = ref.normals[i];
        same += a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > 0;
    }
    return static_cast<double>(same) / static_cast<double>(c.size());
}

PointCloud torusPoints(std::size_t n, double major, double minor, std::uint64_t seed) {
    // Area-uniform: accept the tube angle with probability (R + r cos v) / (R + r).
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    PointCloud c;
    while (c.size() < n) {
        const double a = 2 * std::numbers::pi * u(rng), v = 2 * std::numbers::pi * u(rng);
        if (u(rng) * (major + minor) > major + minor * std::cos(v)) continue;
        const double ring = major + minor * std::cos(v);
        c.positions.push_back(
            {float(ring * std::cos(a)), float(ring * std::sin(a)), float(minor * std::sin(v))});
        c.normals.push_back({float(std::cos(v) * std::cos(a)), float(std::cos(v) * std::sin(a)),
                             float(std::sin(v))});
    }
    return c;
}

}  // namespace

TEST(Reconstruct, SphereSamplesGiveOneClosedAccurateSurface) {
    Report report;
    const Reconstruction r =
        reconstructCloud(spherePoints(200'000, 1.0, 0.0, 1), voxel(0.01), report);
    const MeshCheck c = checkMesh(r.mesh);
    EXPECT_TRUE(c.closed() && c.manifold() && c.oriented());
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.eulerCharacteristic, 2);
    const SphereError e = sphereError(r.mesh, 1.0);
    EXPECT_LE(e.mean, 0.05 * 0.01);
    EXPECT_LE(e.worst, 0.3 * 0.01);
    EXPECT_EQ(r.grid->getGridClass(), openvdb::GRID_LEVEL_SET);
}

TEST(Reconstruct, NoisySphereStaysWithinAThirdOfAVoxel) {
    Report report;
    const TriangleMesh m =
        reconstructCloud(spherePoints(200'000, 1.0, 0.005, 2), voxel(0.01), report).mesh;
    EXPECT_TRUE(checkMesh(m).closed());
    EXPECT_LE(sphereError(m, 1.0).mean, 0.3 * 0.01);
}

TEST(Reconstruct, OpenSheetIsOneSheetEndingAtTheDataEdge) {
    // A 1 x 1 plane patch: one sheet (Euler characteristic 1, a disc), no second wall, no
    // face farther than the band from the data.
    PointCloud c;
    for (int i = 0; i <= 200; ++i) {
        for (int j = 0; j <= 200; ++j) {
            c.positions.push_back({i * 0.005f, j * 0.005f, 0.0f});
            c.normals.push_back({0, 0, 1});
        }
    }
    Report report;
    const TriangleMesh m = reconstructCloud(c, voxel(0.01), report).mesh;
    const MeshCheck k = checkMesh(m);
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 1);
    EXPECT_TRUE(k.manifold() && k.oriented());
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        EXPECT_NEAR(w[2], 0.0, 1e-5);
        EXPECT_GE(w[0], -0.03 - 1e-6);
        EXPECT_LE(w[0], 1.03 + 1e-6);
    }
    // The sheet covers the data and runs on past its edge by less than the band.
    EXPECT_GE(k.area, 1.0);
    EXPECT_LE(k.area, (1.0 + 2 * 0.03) * (1.0 + 2 * 0.03));
}

TEST(Reconstruct, HalfSphereIsOneSheetEndingAtItsRim) {
    // The upper half of a unit sphere, exact outward normals: one open sheet (a disc, χ = 1),
    // no inner wall, and no face farther than the band from the data. The distance to the
    // data is the distance to the analytic half sphere (the samples are denser than a voxel).
    PointCloud c = spherePoints(120'000, 1.0, 0.0, 13);
    PointCloud upper;
    for (std::size_t i = 0; i < c.size(); ++i) {
        if (c.positions[i][2] < 0) continue;
        upper.positions.push_back(c.positions[i]);
        upper.normals.push_back(c.normals[i]);
    }
    const double h = 0.01, W = 3 * h;
    Report report;
    const TriangleMesh m = reconstructCloud(upper, voxel(h), report).mesh;
    const MeshCheck k = checkMesh(m);
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 1);
    EXPECT_TRUE(k.manifold() && k.oriented());
    EXPECT_GT(k.boundaryEdges, 0u);
    double worst = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d v = m.world(i);
        const double rho = std::hypot(v[0], v[1]);
        const double d =
            v[2] >= 0 ? std::abs(std::hypot(rho, v[2]) - 1.0) : std::hypot(rho - 1.0, v[2]);
        worst = std::max(worst, d);
        // Above the rim's band the sheet is the sphere itself: a second wall would sit about
        // a band inside it.
        if (v[2] > W + h) {
            ASSERT_NEAR(std::hypot(rho, v[2]), 1.0, 0.3 * h) << i;
        }
    }
    EXPECT_LE(worst, W + 0.5 * h);
    // The boundary follows the data's edge: every boundary vertex lies within a band of the rim.
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
    for (const auto& t : m.triangles) {
        for (int e = 0; e < 3; ++e) ++edges[std::minmax(t[e], t[(e + 1) % 3])];
    }
    for (const auto& [e, count] : edges) {
        if (count != 1) continue;
        const Vec3d v = m.world(e.first);
        EXPECT_LE(std::hypot(std::hypot(v[0], v[1]) - 1.0, v[2]), W + 0.5 * h);
    }
}

TEST(Reconstruct, CubeEdgesAndCornersStaySharpFromOutsideAndInside) {
    // Averaging the tangent planes of two faces would round a convex edge outward, and the
    // room's concave one inward: 0.88 voxel at the corners without the splat's normal groups,
    // 0.05 with them (noise 0.25 voxel).
    const double h = 0.01;
    for (const bool room : {false, true}) {
        SCOPED_TRACE(room ? "room" : "cube");
        PointCloud c = cubePoints(16'000, -0.2, 0.4, 0.0025, 7);
        if (room) {
            for (Vec3f& n : c.normals) n = {-n[0], -n[1], -n[2]};
        }
        Report report;
        const TriangleMesh m = reconstructCloud(c, voxel(h), report).mesh;
        const MeshCheck check = checkMesh(m);
        EXPECT_TRUE(check.closed() && check.manifold() && check.oriented());
        EXPECT_EQ(check.components, 1u);
        double worst = 0;
        for (std::size_t i = 0; i < m.vertexCount(); ++i) {
            const Vec3d w = m.world(i);
            worst = std::max(worst, boxDistance(w, -0.2, 0.2));
        }
        EXPECT_LE(worst, 0.2 * h);
    }
}

TEST(Reconstruct, TorusIsOneClosedSurfaceOfGenusOne) {
    const double major = 1.0, minor = 0.35, h = 0.01;
    const PointCloud c = torusPoints(200'000, major, minor, 14);
    Report report;
    const TriangleMesh m = reconstructCloud(c, voxel(h), report).mesh;
    const MeshCheck k = checkMesh(m);
    EXPECT_TRUE(k.closed() && k.manifold() && k.oriented());
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 0);
    double mean = 0, worst = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d v = m.world(i);
        const double d = std::abs(std::hypot(std::hypot(v[0], v[1]) - major, v[2]) - minor);
        mean += d;
        worst = std::max(worst, d);
    }
    mean /= static_cast<double>(m.vertexCount());
    EXPECT_LE(mean, 0.05 * h);
    EXPECT_LE(worst, 0.3 * h);
}

TEST(Reconstruct, FillHolesClosesAPolarHoleOfTwelveVoxels) {
    // A unit sphere without its polar cap: a hole 12 voxels across.
    const double h = 0.01;
    const PointCloud all = spherePoints(150'000, 1.0, 0.0, 15);
    PointCloud holed;
    for (std::size_t i = 0; i < all.size(); ++i) {
        const Vec3f& p = all.positions[i];
        if (p[2] > 0 && std::hypot(p[0], p[1]) < 6 * h) continue;
        holed.positions.push_back(p);
        holed.normals.push_back(all.normals[i]);
    }
    Report report;
    const MeshCheck open = checkMesh(reconstructCloud(holed, voxel(h), report).mesh);
    EXPECT_GT(open.boundaryEdges, 0u);
    ReconstructSettings fill = voxel(h);
    fill.fillHolesVoxels = 12;
    const TriangleMesh m = reconstructCloud(holed, fill, report).mesh;
    const MeshCheck k = checkMesh(m);
    EXPECT_TRUE(k.closed() && k.manifold() && k.oriented());
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 2);
    // The patch follows the sphere; the rest is the fine splat's surface.
    const SphereError e = sphereError(m, 1.0);
    EXPECT_LE(e.worst, 0.5 * h);
    EXPECT_LE(e.mean, 0.05 * h);
    // A smaller setting leaves the hole open.
    fill.fillHolesVoxels = 6;
    EXPECT_GT(checkMesh(reconstructCloud(holed, fill, report).mesh).boundaryEdges, 0u);
}

TEST(Reconstruct, GeoreferencedOffsetGivesTheSameMesh) {
    PointCloud local = spherePoints(50'000, 0.5, 0.0, 3);
    PointCloud geo = local;
    geo.origin = {6.3e5, 4.9e6, 2.3e3};
    Report report;
    const TriangleMesh a = reconstructCloud(local, voxel(0.02), report).mesh;
    const TriangleMesh b = reconstructCloud(geo, voxel(0.02), report).mesh;
    ASSERT_EQ(a.vertexCount(), b.vertexCount());
    ASSERT_EQ(a.triangles, b.triangles);
    double worst = 0;
    for (std::size_t i = 0; i < a.vertexCount(); ++i) {
        for (int k = 0; k < 3; ++k)
            worst = std::max(worst, std::abs(b.world(i)[k] - geo.origin[k] - a.world(i)[k]));
    }
    EXPECT_LT(worst, 1e-3);
}

// The default support (R = W + 1, where activity needs the nearest point) and R = W (where a
// weight alone tells it).
namespace {

// The splat's formula (Splat.h), evaluated directly in double precision: per leaf, the normal
// groups of the points within reach of it; per voxel, sums over every point.
class SplatOracle {
public:
    SplatOracle(const PointCloud& c, double h, double R, double W)
        : mCloud(c), mH(h), mR(R), mW(W) {}

    struct Value {
        bool active = false, sure = false;  // sure: not within rounding of the band's rim
        double d = 0;
    };
    Value at(const openvdb::Coord& ijk) {
        const openvdb::Coord leaf(ijk.x() >> 3, ijk.y() >> 3, ijk.z() >> 3);
        auto it = mGroups.find(leaf);
        if (it == mGroups.end()) it = mGroups.emplace(leaf, groupsOf(leaf)).first;
        const Groups& g = it->second;
        const double x[3] = {ijk.x() * mH, ijk.y() * mH, ijk.z() * mH};
        std::vector<double> sw(g.count, 0.0), swd(g.count, 0.0);
        double nearest = 1e300;
        for (std::size_t i = 0; i < mCloud.size(); ++i) {
            const Vec3f& p = mCloud.positions[i];
            const double d[3] = {x[0] - p[0], x[1] - p[1], x[2] - p[2]};
            const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            nearest = std::min(nearest, r2);
            if (r2 >= mR * mR) continue;
            const double w = std::pow(1 - r2 / (mR * mR), 2);
            const int k = g.ofPoint.at(i);
            sw[k] += w;
            swd[k] += w * (mCloud.normals[i][0] * d[0] + mCloud.normals[i][1] * d[1] +
                           mCloud.normals[i][2] * d[2]);
        }
        const double limit = std::min(mR, mW);
        Value v;
        v.active = nearest <= limit * limit;
        v.sure = std::abs(std::sqrt(nearest) - limit) > 1e-6;
        if (!v.active) return v;
        const double wmax = *std::max_element(sw.begin(), sw.end());
        std::vector<double> D(g.count), S(g.count), M(g.count);
        for (int a = 0; a < g.count; ++a) {
            D[a] = sw[a] > 0 ? swd[a] / sw[a] : 0;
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

    Groups groupsOf(const openvdb::Coord& leaf) const {
        const double reach = std::max(mR, mW) / mH;
        std::map<int, std::vector<std::size_t>> bins;
        for (std::size_t i = 0; i < mCloud.size(); ++i) {
            bool in = true;
            for (int a = 0; a < 3; ++a) {
                const double q = mCloud.positions[i][a] / mH - 8 * leaf[a];
                in &= q >= -reach && q <= 7 + reach;
            }
            if (in) bins[bin(mCloud.normals[i])].push_back(i);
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
    double mH, mR, mW;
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
    for (const auto& [radiusVoxels, lanes] : {std::pair{0.0, 8}, {0.0, 16}, {3.0, 8}, {3.0, 16}}) {
        SCOPED_TRACE(testing::Message() << "radius " << radiusVoxels << ", " << lanes << " lanes");
        SplatSettings s;
        s.voxelSize = 0.01;
        s.radiusVoxels = radiusVoxels;
        s.simdLanes = lanes;
        auto grid = splatPoints(cube.positions, cube.normals, origin, s);
        const double h = 0.01, W = 3 * h, R = (radiusVoxels > 0 ? radiusVoxels : 4.0) * h;
        SplatOracle oracle(cube, h, R, W);
        // Every voxel of the points' bounds widened by the reach: active exactly when a point
        // lies within min(R, W) (up to rounding at the rim), with the formula's value.
        const openvdb::CoordBBox box(openvdb::Coord(-22), openvdb::Coord(16));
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
        EXPECT_GT(oracle.creaseVoxels(), 100u);  // measured: 260 and 209
        // And the world transform puts index (0, 0, 0) at the origin given.
        EXPECT_EQ(grid->indexToWorld(openvdb::Coord(0)), openvdb::Vec3d(1.5, -2.0, 0.25));
    }
}

TEST(Splat, EightAndSixteenLaneKernelsGiveTheSameGridBitForBit) {
    // Both widths run on any CPU (the 16-lane kernel has a generic build too), so this
    // compares the two kernels' code, not only this machine's pick.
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

TEST(Reconstruct, OneAndTwoThreadsGiveIdenticalGridsAndMeshes) {
    const PointCloud c = spherePoints(60'000, 1.0, 0.003, 5);
    test::TempDir dir;
    Reconstruction a, b;
    Report report;
    tbb::task_arena one(1), two(2);
    one.execute([&] { a = reconstructCloud(c, voxel(0.02), report); });
    two.execute([&] { b = reconstructCloud(c, voxel(0.02), report); });
    writeMesh(a.mesh, dir / "a.ply");
    writeMesh(b.mesh, dir / "b.ply");
    EXPECT_EQ(test::readBytes(dir / "a.ply"), test::readBytes(dir / "b.ply"));
    ASSERT_EQ(a.grid->activeVoxelCount(), b.grid->activeVoxelCount());
    auto acc = b.grid->getConstAccessor();
    for (auto it = a.grid->cbeginValueOn(); it; ++it) {
        ASSERT_TRUE(acc.isValueOn(it.getCoord()));
        ASSERT_EQ(acc.getValue(it.getCoord()), *it);
    }
}

TEST(Reconstruct, ToFilesWritesThePlyMeshAsItIsMadeWithTheSameBytes) {
    test::TempDir dir;
    PointCloud c = spherePoints(60'000, 1.0, 0.003, 9);
    c.origin = {632000.0, 4908000.0, 120.0};
    writePointCloudPly(c, dir / "in.ply");
    Report held, streamed, obj;
    writeMesh(reconstructCloud(readPointCloud(dir / "in.ply", {}, held), voxel(0.02), held).mesh,
              dir / "held.ply");
    ReconstructOutputs out;
    out.mesh = dir / "streamed.ply";
    out.preview = dir / "preview.png";
    reconstructToFiles(dir / "in.ply", voxel(0.02), out, streamed);
    EXPECT_EQ(test::readBytes(dir / "streamed.ply"), test::readBytes(dir / "held.ply"));
    EXPECT_EQ(streamed.count("vertices"), held.count("vertices"));
    EXPECT_EQ(streamed.count("triangles"), held.count("triangles"));
    EXPECT_GT(held.count("triangles"), 10'000);
    EXPECT_GT(std::filesystem::file_size(dir / "preview.png"), 1000u)
        << "ray-cast from the level set";
    // Other formats hold the mesh and write it afterwards: the same mesh.
    ReconstructOutputs other;
    other.mesh = dir / "held.obj";
    reconstructToFiles(dir / "in.ply", voxel(0.02), other, obj);
    EXPECT_EQ(readMesh(dir / "held.obj").triangles, readMesh(dir / "held.ply").triangles);
}

TEST(Reconstruct, MissingNormalsToKeepAndEmptyCloudsAreInputErrors) {
    PointCloud c = spherePoints(100, 1.0, 0.0, 6);
    c.normals.clear();
    Report report;
    ReconstructSettings keep = voxel(0.1);
    keep.orientation = Orientation::Keep;
    EXPECT_THROW(reconstructCloud(c, keep, report).mesh, InputError);
    EXPECT_THROW(reconstructCloud(PointCloud{}, voxel(0.1), report).mesh, InputError);
    ReconstructSettings sensor = voxel(0.1);
    sensor.orientation = Orientation::Sensor;
    EXPECT_THROW(reconstructCloud(spherePoints(100, 1.0, 0.0, 6), sensor, report).mesh, InputError);
}

TEST(Reconstruct, SensorAndUpOrientationFlipNormals) {
    PointCloud c = spherePoints(20'000, 1.0, 0.0, 7);
    for (auto& n : c.normals) n = {-n[0], -n[1], -n[2]};  // all inward
    ReconstructSettings s = voxel(0.03);
    s.orientation = Orientation::Sensor;
    s.sensor = Vec3d{0, 0, 0};  // a sensor inside: normals must face the centre
    Report report;
    reconstructCloud(c, s, report).mesh;
    EXPECT_EQ(report.count("normals_flipped"), 0);
    s.sensor = Vec3d{0, 0, 100};
    reconstructCloud(c, s, report).mesh;
    EXPECT_GT(report.count("normals_flipped"), 8000);
}

TEST(Reconstruct, SpacingEstimateMatchesAGrid) {
    PointCloud c;
    for (int i = 0; i < 300; ++i) {
        for (int j = 0; j < 300; ++j) c.positions.push_back({i * 0.1f, j * 0.1f, 0.0f});
    }
    EXPECT_NEAR(estimateSpacing(c), 0.1, 0.01);
}

TEST(Normals, PcaNormalsOnASphereAreWithinTwoDegrees) {
    PointCloud c = spherePoints(200'000, 1.0, 0.0, 8);
    const PointCloud exact = c;
    EXPECT_EQ(estimateNormals(c), 0u);
    double sum = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        const Vec3f &a = c.normals[i], &b = exact.normals[i];
        const double d = std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);  // unoriented
        sum += std::acos(std::min(1.0, d)) * 180.0 / std::numbers::pi;
    }
    EXPECT_LE(sum / static_cast<double>(c.size()), 2.0);
}

TEST(Normals, CollinearNeighbourhoodsAreFlaggedNotGuessed) {
    PointCloud line;
    for (int i = 0; i < 100; ++i) line.positions.push_back({i * 0.1f, 0.0f, 0.0f});
    EXPECT_EQ(estimateNormals(line), 100u);
    for (const Vec3f& n : line.normals) EXPECT_EQ(n, (Vec3f{0, 0, 0}));
}

TEST(Reconstruct, FilesWithoutNormalsGetEstimatedOrientedNormals) {
    // Terrain-like: a gently sloped plane sampled on a grid; estimated normals, oriented up.
    PointCloud c;
    for (int i = 0; i < 150; ++i) {
        for (int j = 0; j < 150; ++j)
            c.positions.push_back({i * 0.02f, j * 0.02f, 0.1f * i * 0.02f});
    }
    Report report;
    const TriangleMesh m = reconstructCloud(c, voxel(0.02), report).mesh;
    EXPECT_EQ(report.count("normals_degenerate"), 0);
    const MeshCheck k = checkMesh(m);
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 1);
    // Normals up: the mesh's vertex normals have positive z.
    std::size_t up = 0;
    for (const Vec3f& n : m.normals) up += n[2] > 0;
    EXPECT_EQ(up, m.normals.size());
}

TEST(Normals, PropagationOrientsSphereAndTorusOutwardEverywhere) {
    for (int shape = 0; shape < 2; ++shape) {
        const PointCloud exact =
            shape == 0 ? spherePoints(100'000, 1.0, 0.0, 9) : torusPoints(100'000, 1.0, 0.35, 10);
        PointCloud c = exact;
        ASSERT_EQ(estimateNormals(c), 0u);
        propagateOrientation(c);
        EXPECT_EQ(agreement(c, exact), 1.0) << (shape == 0 ? "sphere" : "torus");
    }
}

TEST(Normals, PropagationOnACityBlockPointsToOpenAir) {
    DemoSceneSettings s;
    s.pointCount = 100'000;
    s.noise = 0.0;
    const PointCloud exact = generateDemoScene(s);
    PointCloud c = exact;
    estimateNormals(c);
    propagateOrientation(c);
    // Ground and buildings (labels 0-4). The scene's sphere (label 5) rests tangentially on
    // the ground, where no local rule tells one surface from the other; it is left out.
    std::size_t same = 0, counted = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        if (exact.labels[i] == 5) continue;
        const Vec3f &a = c.normals[i], &b = exact.normals[i];
        same += a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > 0;
        ++counted;
    }
    EXPECT_GE(static_cast<double>(same) / static_cast<double>(counted), 0.999);
}

TEST(Normals, PropagationTurnsGroundWithAWallUpEvenWhenTheWallIsHighest) {
    // The highest points are the wall's top edge, whose normals are horizontal: the part's
    // sign must come from the whole part, not from them.
    PointCloud c;
    for (int i = 0; i < 200; ++i) {
        for (int j = 0; j < 200; ++j) c.positions.push_back({i * 0.05f, j * 0.05f, 0.0f});
    }
    for (int i = 0; i < 200; ++i) {
        for (int k = 1; k <= 60; ++k) c.positions.push_back({i * 0.05f, 5.0f, k * 0.05f});
    }
    ASSERT_EQ(estimateNormals(c), 0u);
    for (int flipFirst = 0; flipFirst < 2; ++flipFirst) {
        // Either starting sign of the PCA normals ends up the same way.
        if (flipFirst) {
            for (Vec3f& n : c.normals) n = {-n[0], -n[1], -n[2]};
        }
        PointCloud o = c;
        propagateOrientation(o);
        std::size_t up = 0;
        for (int e = 0; e < 200 * 200; ++e) up += o.normals[e][2] > 0;
        EXPECT_GE(up, std::size_t(200 * 200 * 0.99)) << flipFirst;
    }
}

TEST(Normals, EstimationAndPropagationDoNotDependOnThreads) {
    DemoSceneSettings s;
    s.pointCount = 50'000;
    PointCloud one = generateDemoScene(s), two = one;
    NormalSettings serial;
    serial.threaded = false;
    estimateNormals(one, serial);
    const std::size_t flippedOne = propagateOrientation(one, serial);
    std::size_t flippedTwo = 0;
    tbb::task_arena(2).execute([&] {
        estimateNormals(two);
        flippedTwo = propagateOrientation(two);
    });
    EXPECT_EQ(flippedOne, flippedTwo);
    EXPECT_TRUE(one.normals == two.normals);
}

TEST(Normals, CloudsSmallerThanKStillGetNormals) {
    PointCloud square;
    square.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
    const NeighbourGraph g = findNeighbours(square, 16);
    EXPECT_EQ(g.k, 4u);
    EXPECT_EQ(estimateNormals(square, g), 0u);
    propagateOrientation(square, g);
    for (const Vec3f& n : square.normals) EXPECT_EQ(n, (Vec3f{0, 0, 1}));
}

TEST(Reconstruct, SmoothingReducesNoise) {
    const PointCloud c = spherePoints(100'000, 1.0, 0.01, 11);  // σ = one voxel
    Report report;
    const TriangleMesh rough = reconstructCloud(c, voxel(0.01), report).mesh;
    ReconstructSettings smooth = voxel(0.01);
    smooth.smoothSteps = 3;
    const TriangleMesh smoothed = reconstructCloud(c, smooth, report).mesh;
    EXPECT_TRUE(checkMesh(smoothed).closed());
    EXPECT_LT(sphereError(smoothed, 1.0).worst, sphereError(rough, 1.0).worst);
    const auto& stages = report.stages();
    EXPECT_TRUE(std::any_of(stages.begin(), stages.end(),
                            [](const Report::Stage& st) { return st.name == "smooth"; }));
}

TEST(Reconstruct, SphereUnionNeedsNoNormalsButGivesTwoWalls) {
    PointCloud c = spherePoints(100'000, 1.0, 0.0, 12);
    c.normals.clear();
    ReconstructSettings s = voxel(0.01);
    s.method = SplatMethod::Spheres;
    s.radiusVoxels = 3.0;
    Report report;
    const TriangleMesh m = reconstructCloud(c, s, report).mesh;
    EXPECT_TRUE(checkMesh(m).closed());
    // The shell of spheres has an outer wall about a radius outside the data and an inner
    // one about a radius inside: the double wall the oriented splat avoids.
    std::size_t outer = 0, inner = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const Vec3d w = m.world(i);
        const double r = std::hypot(w[0], w[1], w[2]);
        outer += r > 1.0 + 0.02;
        inner += r < 1.0 - 0.02;
    }
    EXPECT_GT(outer, m.vertexCount() / 3);
    EXPECT_GT(inner, m.vertexCount() / 3);
}
