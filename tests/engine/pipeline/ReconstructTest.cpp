// Oriented points to level set to mesh: accuracy, topology, sheets, offsets, determinism.
#include "vdbrecon/engine/ReconstructVolume.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <random>
#include <string>
#include <utility>

#include "../Clouds.h"
#include "MeshCompare.h"
#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/Normals.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/Splat.h"

using namespace vdbrecon;
using namespace vdbrecon::test;

namespace {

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

struct SurfaceError {
    double mean = 0, worst = 0;
};
// The vertices' distances to a surface given by its exact distance function.
template <typename Distance>
SurfaceError surfaceError(const TriangleMesh& m, Distance distance) {
    SurfaceError e;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) {
        const double d = std::abs(distance(m.world(i)));
        e.mean += d;
        e.worst = std::max(e.worst, d);
    }
    e.mean /= static_cast<double>(std::max<std::size_t>(1, m.vertexCount()));
    return e;
}
SurfaceError sphereError(const TriangleMesh& m, double r, const Vec3d& center = {0, 0, 0}) {
    return surfaceError(m, [&](const Vec3d& w) {
        return std::hypot(w[0] - center[0], w[1] - center[1], w[2] - center[2]) - r;
    });
}
// A torus around the z axis through the origin.
SurfaceError torusError(const TriangleMesh& m, double major, double minor) {
    return surfaceError(m, [&](const Vec3d& w) {
        return std::hypot(std::hypot(w[0], w[1]) - major, w[2]) - minor;
    });
}

// The area-weighted mean distance of the triangles (ten barycentric points each) to a surface
// given by its exact distance function: the facets', not only the vertices'.
template <typename Distance>
double facetError(const TriangleMesh& m, Distance distance) {
    double sum = 0.0, area = 0.0;
    for (const auto& t : m.triangles) {
        const Vec3d a = m.world(t[0]), b = m.world(t[1]), c = m.world(t[2]);
        Vec3d u, v;
        for (int k = 0; k < 3; ++k) u[k] = b[k] - a[k], v[k] = c[k] - a[k];
        const double w = 0.5 * std::hypot(u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                                          u[0] * v[1] - u[1] * v[0]);
        double d = 0.0;
        for (int i = 0; i <= 3; ++i) {
            for (int j = 0; i + j <= 3; ++j) {
                Vec3d p;
                for (int k = 0; k < 3; ++k) p[k] = a[k] + u[k] * (i / 3.0) + v[k] * (j / 3.0);
                d += std::abs(distance(p));
            }
        }
        sum += w * d / 10.0;
        area += w;
    }
    return sum / area;
}

// One closed, manifold, oriented surface of Euler characteristic `euler`.
void expectOneClosedSurface(const TriangleMesh& m, int euler) {
    const MeshCheck k = checkMesh(m);
    EXPECT_TRUE(k.closed() && k.manifold() && k.oriented());
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, euler);
}

ReconstructSettings voxel(double v) {
    ReconstructSettings s;
    s.voxelSize = v;
    return s;
}

// @p all without its points of z > 0 within @p radius of the z axis.
PointCloud withoutPolarCap(const PointCloud& all, double radius) {
    PointCloud out;
    for (std::size_t i = 0; i < all.size(); ++i) {
        const Vec3f& p = all.positions[i];
        if (p[2] > 0 && std::hypot(p[0], p[1]) < radius) continue;
        out.positions.push_back(p);
        out.normals.push_back(all.normals[i]);
    }
    return out;
}

}  // namespace

TEST(Reconstruct, VoxelSizesAndThreadCountsOutOfRangeAreRefusedByName) {
    const PointCloud cloud = spherePoints(2'000, 1.0, 0.0, 1);
    auto settingRefused = [&](const ReconstructSettings& s) {
        Report report;
        try {
            reconstructCloud(cloud, s, report);
        } catch (const InputError& e) {
            return e.setting();
        }
        return std::string("(accepted)");
    };
    for (const double bad : {-1.0, std::numeric_limits<double>::quiet_NaN(),
                             std::numeric_limits<double>::infinity()}) {
        EXPECT_EQ(settingRefused(voxel(bad)), "voxelSize") << bad;
    }
    ReconstructSettings many = voxel(0.1);
    many.threads = 100'000;
    EXPECT_EQ(settingRefused(many), "threads");
    many.threads = -1;
    EXPECT_EQ(settingRefused(many), "threads");
}

TEST(Reconstruct, SphereSamplesGiveOneClosedAccurateSurface) {
    Report report;
    const Reconstruction r =
        reconstructCloud(spherePoints(200'000, 1.0, 0.0, 1), voxel(0.01), report);
    expectOneClosedSurface(r.mesh, 2);
    const SurfaceError e = sphereError(r.mesh, 1.0);
    EXPECT_LE(e.mean, 0.05 * 0.01);
    EXPECT_LE(e.worst, 0.3 * 0.01);
    EXPECT_EQ(r.grid->getGridClass(), openvdb::GRID_LEVEL_SET);
}

// Curved shapes about as fine as the voxel, sampled one voxel apart with exact normals: a
// sphere of radius 10 voxels and a torus whose tube is 4 voxels. Averaging tangent planes over
// the support (R = 4 voxels) would move these surfaces outward by about R^2 k / 6, a fifth of
// a voxel on the sphere and more on the tube; the splat's curvature term makes it exact on
// spheres and removes the leading term elsewhere (Splat.h).
TEST(Reconstruct, CurvedShapesAFewVoxelsAcrossAreWithinAFewHundredthsOfAVoxel) {
    const double h = 0.1;
    Report report;
    const TriangleMesh sphere =
        reconstructCloud(spherePoints(1257, 1.0, 0.0, 21), voxel(h), report).mesh;
    expectOneClosedSurface(sphere, 2);
    EXPECT_LE(sphereError(sphere, 1.0).mean, 0.05 * h);  // measured: 0.008 voxel

    const double major = 1.2, minor = 0.4;
    const TriangleMesh torus =
        reconstructCloud(torusPoints(1895, major, minor, 22), voxel(h), report).mesh;
    expectOneClosedSurface(torus, 0);
    EXPECT_LE(torusError(torus, major, minor).mean, 0.05 * h);  // measured: 0.026 voxel
}

// Fitted vertices (the default, VertexPlacement): on the same shapes the facets, not only the
// vertices, keep close to the surface. Linear vertices lie on the level set and their flat
// triangles inside it, by about a fiftieth of a voxel on the sphere.
TEST(Reconstruct, FittedVerticesBringTheFacetsOfCurvedShapesToTheSurface) {
    const double h = 0.1, major = 1.2, minor = 0.4;
    const PointCloud sphere = spherePoints(1257, 1.0, 0.0, 21);
    const PointCloud torus = torusPoints(1895, major, minor, 22);
    auto sphereDistance = [](const Vec3d& w) { return std::hypot(w[0], w[1], w[2]) - 1.0; };
    auto torusDistance = [&](const Vec3d& w) {
        return std::hypot(std::hypot(w[0], w[1]) - major, w[2]) - minor;
    };
    ReconstructSettings linear = voxel(h);
    linear.vertices = VertexPlacement::Linear;
    Report report;
    const TriangleMesh s0 = reconstructCloud(sphere, linear, report).mesh;
    const TriangleMesh s1 = reconstructCloud(sphere, voxel(h), report).mesh;
    const TriangleMesh t0 = reconstructCloud(torus, linear, report).mesh;
    const TriangleMesh t1 = reconstructCloud(torus, voxel(h), report).mesh;
    expectOneClosedSurface(s1, 2);
    expectOneClosedSurface(t1, 0);
    const double es0 = facetError(s0, sphereDistance), es1 = facetError(s1, sphereDistance);
    const double et0 = facetError(t0, torusDistance), et1 = facetError(t1, torusDistance);
    EXPECT_LE(es1, 0.012 * h);   // measured: 0.0084 voxel
    EXPECT_LE(es1, 0.55 * es0);  // measured: 0.0195 voxel with linear vertices
    EXPECT_LE(et1, 0.02 * h);    // measured: 0.0157 voxel
    EXPECT_LE(et1, 0.7 * et0);   // measured: 0.0254 voxel with linear vertices (0.0274
                                 // with tangent spheres alone)
    // The torus's linear vertices: the splat's own error, without the facets'. The curvatures
    // across and around its tube differ two- to threefold; with the points' anisotropy the
    // averages of its unevenly placed samples follow both (measured: 0.0111 voxel, against
    // 0.0145 with tangent spheres alone).
    double vertexError = 0.0;
    for (std::size_t v = 0; v < t0.vertexCount(); ++v)
        vertexError += std::abs(torusDistance(t0.world(v)));
    EXPECT_LE(vertexError / static_cast<double>(t0.vertexCount()), 0.013 * h);
}

// The core (Splat.h): on clean samples the surface follows those within 2 voxels instead of
// averaging over the support, which rounds off a thin tube (a torus whose tube is 2.5 voxels);
// on noisy ones it stays the support's average (the noisy cube's test below keeps its bound).
TEST(Reconstruct, CleanSamplesFollowTheCoreThinTubeCloserThanTheSupport) {
    const double h = 0.1, major = 1.2, minor = 0.25;
    const PointCloud c = torusPoints(1184, major, minor, 27);
    Report report;
    // Vertices on the level set (linear), so that their distance to the torus is the splat's.
    ReconstructSettings core = voxel(h);
    core.vertices = VertexPlacement::Linear;
    ReconstructSettings plain = core;
    plain.coreVoxels = 0;
    const TriangleMesh withCore = reconstructCloud(c, core, report).mesh;
    const TriangleMesh without = reconstructCloud(c, plain, report).mesh;
    expectOneClosedSurface(withCore, 0);
    const double a = torusError(withCore, major, minor).mean;
    const double b = torusError(without, major, minor).mean;
    EXPECT_LE(a, 0.03 * h);  // measured: 0.019 voxel
    EXPECT_LE(a, 0.5 * b);   // measured: 0.072 voxel without the core
}

// A closed shape sampled two voxels apart: a Fibonacci lattice on the unit sphere, exact
// normals. The support of 4.5 voxels and the band of 3 reach across the gaps, so the surface
// is closed and in one piece. (Random samples at the same mean spacing leave a few spots over
// 3 voxels from every sample, the band: there the surface tears unless the band is wider,
// `--band 4`, or holes are filled.)
TEST(Reconstruct, SamplesTwoVoxelsApartStillGiveOneClosedSurface) {
    const double h = 0.05;
    PointCloud c;
    const int n = 1257;  // 4 pi / n = 0.1^2: neighbours about 0.1, two voxels, apart
    const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < n; ++i) {
        const double z = 1.0 - (2.0 * i + 1.0) / n, r = std::sqrt(1.0 - z * z);
        const Vec3f p{float(r * std::cos(golden * i)), float(r * std::sin(golden * i)), float(z)};
        c.positions.push_back(p);
        c.normals.push_back(p);
    }
    Report report;
    const TriangleMesh m = reconstructCloud(c, voxel(h), report).mesh;
    expectOneClosedSurface(m, 2);
    EXPECT_LE(sphereError(m, 1.0).mean, 0.05 * h);
}

// A place sampled twice with opposite normals and nothing around it to tell which side is
// right, as the double-faced fins of scanned meshes are: a square fin of zero thickness, 8 x 8
// voxels, standing out of a sphere of 20 voxels, each sample repeated with the flipped
// normal. Kept, the two sides' average cancels and tears the sphere where the fin meets it
// (holes and islands); both sides dropped as outweighed (Splat.h), the sphere closes over.
TEST(Reconstruct, ZeroThicknessFinSampledOnBothSidesLeavesTheSphereClosed) {
    const double h = 0.05;
    PointCloud c = spherePoints(5000, 1.0, 0.0, 25);
    std::mt19937_64 rng(26);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < 64; ++i) {
        const Vec3f p{float(0.9 + 8 * h * u(rng)), 0.0f, float(8 * h * (u(rng) - 0.5))};
        for (const float side : {1.0f, -1.0f}) {
            c.positions.push_back(p);
            c.normals.push_back({0.0f, side, 0.0f});
        }
    }
    Report report;
    const TriangleMesh m = reconstructCloud(c, voxel(h), report).mesh;
    expectOneClosedSurface(m, 2);
    EXPECT_LE(sphereError(m, 1.0).mean, 0.05 * h);
}

// 1 % outliers, uniform in the bounding box with random normals: each lies alone, has a normal
// at odds with the surface it lies near, or lies off it, so the splat drops it as isolated
// (Splat.h) instead of making a disc of it. The sphere stays as accurate as without them, with
// no more area; an outlier that lies just off the surface with a normal near the surface's can
// still leave a speck.
TEST(Reconstruct, UniformOutliersLeaveTheSurfaceAsItWas) {
    const double h = 0.02;
    PointCloud c = spherePoints(40'000, 1.0, 0.0, 23);
    Report report;
    const TriangleMesh clean = reconstructCloud(c, voxel(h), report).mesh;
    std::mt19937_64 rng(24);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int i = 0; i < 400; ++i) {
        c.positions.push_back({float(u(rng)), float(u(rng)), float(u(rng))});
        Vec3d n{u(rng), u(rng), u(rng)};
        const double len = std::max(1e-9, std::hypot(n[0], n[1], n[2]));
        c.normals.push_back({float(n[0] / len), float(n[1] / len), float(n[2] / len)});
    }
    const TriangleMesh m = reconstructCloud(c, voxel(h), report).mesh;
    const MeshCheck k = checkMesh(m), without = checkMesh(clean);
    EXPECT_TRUE(k.manifold() && k.oriented());
    EXPECT_LE(k.components, 3u);  // measured: 2, the sphere and a speck (350 without the rule)
    EXPECT_NEAR(k.area, without.area, 0.002 * without.area);
    EXPECT_LE(sphereError(m, 1.0).mean, 1.25 * sphereError(clean, 1.0).mean);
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

// A 1 x 1 plane at z = 0 sampled on a grid `step` apart, each sample moved by up to
// `jitter` of the step in x and y and by Gaussian noise of `noise` in z (world units), with
// the exact normals, drawn with `seed`.
PointCloud planeSamples(double step, double jitter, double noise, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-jitter * step, jitter * step);
    std::normal_distribution<double> z(0.0, noise);
    PointCloud c;
    const int n = static_cast<int>(std::floor(1.0 / step + 1e-9));
    for (int i = 0; i <= n; ++i) {
        for (int j = 0; j <= n; ++j) {
            c.positions.push_back({float(i * step + u(rng)), float(j * step + u(rng)),
                                   float(noise > 0 ? z(rng) : 0.0)});
            c.normals.push_back({0, 0, 1});
        }
    }
    return c;
}

TEST(Reconstruct, SparseSamplesStretchTheSupportIntoOneSheet) {
    // Samples 3.5 voxels apart: too few within the support for a sheet of their own (without
    // the stretch they make dozens of islands); stretched, one disc on the plane, whose edge
    // runs on past the data by at most the stretched band (S W).
    const PointCloud c = planeSamples(0.035, 0.3, 0.0, 31);
    Report report;
    const TriangleMesh m = reconstructCloud(c, voxel(0.01), report).mesh;
    const MeshCheck k = checkMesh(m);
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 1);
    EXPECT_TRUE(k.manifold() && k.oriented());
    for (std::size_t i = 0; i < m.vertexCount(); ++i) ASSERT_NEAR(m.world(i)[2], 0.0, 1e-5);
    const double reach = 1.0 + 2 * ReconstructSettings{}.stretch * 0.03;
    EXPECT_GE(k.area, 0.98);
    EXPECT_LE(k.area, reach * reach);
    ReconstructSettings plain = voxel(0.01);
    plain.stretch = 1;
    EXPECT_GT(checkMesh(reconstructCloud(c, plain, report).mesh).components, 10u);
}

TEST(Reconstruct, NoisySamplesStretchTheSupportOverTheirHoles) {
    // Samples a voxel apart with 0.4 voxel of noise across the plane: the support's average
    // over R leaves holes where the noise outweighs it; the noisy stretch averages over more.
    const PointCloud c = planeSamples(0.01, 0.4, 0.004, 32);
    Report report;
    const TriangleMesh m = reconstructCloud(c, voxel(0.01), report).mesh;
    const MeshCheck k = checkMesh(m);
    EXPECT_EQ(k.components, 1u);
    EXPECT_EQ(k.eulerCharacteristic, 1);
    double sum = 0;
    for (std::size_t i = 0; i < m.vertexCount(); ++i) sum += std::abs(m.world(i)[2]);
    EXPECT_LT(sum / m.vertexCount(), 0.001);  // a tenth of a voxel on average
    ReconstructSettings plain = voxel(0.01);
    plain.stretch = 1;
    EXPECT_LT(checkMesh(reconstructCloud(c, plain, report).mesh).eulerCharacteristic, 1);
    // Stretched, noisy and sparse points alike: the same grid for one thread and two.
    PointCloud both = c;
    const PointCloud sparse = planeSamples(0.035, 0.3, 0.0, 33);
    for (std::size_t i = 0; i < sparse.size(); ++i) {
        both.positions.push_back({sparse.positions[i][0] + 1.2f, sparse.positions[i][1], 0.0f});
        both.normals.push_back(sparse.normals[i]);
    }
    Reconstruction a, b;
    tbb::task_arena one(1), two(2);
    one.execute([&] { a = reconstructCloud(both, voxel(0.01), report); });
    two.execute([&] { b = reconstructCloud(both, voxel(0.01), report); });
    ASSERT_EQ(a.grid->activeVoxelCount(), b.grid->activeVoxelCount());
    auto acc = b.grid->getConstAccessor();
    for (auto it = a.grid->cbeginValueOn(); it; ++it) {
        ASSERT_TRUE(acc.isValueOn(it.getCoord()));
        ASSERT_EQ(acc.getValue(it.getCoord()), *it);
    }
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
    // 0.054 with them (noise 0.25 voxel). docs/splatting.md states the bound.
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
        EXPECT_LE(worst, 0.07 * h);
    }
}

// Shapes whose surface passes through lattice points, sampled without noise: a sphere of ten
// voxels around a lattice point, where the splat's values are zero or nearly so at corners
// on the surface, and without marching cubes' corner gap (MarchingCubes.h) the vertices of
// several edges coincide there, with zero-area triangles between them (17 fitted, 32 linear,
// measured); and a cube whose faces lie on lattice planes, whose corners on the surface have
// one crossing each, so the rule must leave them where they are.
TEST(Reconstruct, SurfacesThroughLatticePointsGiveNoZeroAreaTrianglesOrCoincidentVertices) {
    const double h = 0.1;
    for (const VertexPlacement placement : {VertexPlacement::Fitted, VertexPlacement::Linear}) {
        SCOPED_TRACE(placement == VertexPlacement::Fitted ? "fitted" : "linear");
        ReconstructSettings s = voxel(h);
        s.vertices = placement;
        Report report;
        const TriangleMesh cube =
            reconstructCloud(cubePoints(2'500, -1.0, 2.0, 0.0, 3), s, report).mesh;
        const TriangleMesh sphere =
            reconstructCloud(spherePoints(1'257, 1.0, 0.0, 21), s, report).mesh;
        for (const TriangleMesh* m : {&cube, &sphere}) {
            const MeshCheck c = checkMesh(*m);
            EXPECT_TRUE(c.closed() && c.manifold() && c.oriented());
            EXPECT_EQ(c.degenerateTriangles, 0u);
            EXPECT_EQ(c.coincidentVertices, 0u);
        }
    }
}

TEST(Reconstruct, TorusIsOneClosedSurfaceOfGenusOne) {
    const double major = 1.0, minor = 0.35, h = 0.01;
    const PointCloud c = torusPoints(200'000, major, minor, 14);
    Report report;
    const TriangleMesh m = reconstructCloud(c, voxel(h), report).mesh;
    expectOneClosedSurface(m, 0);
    const SurfaceError e = torusError(m, major, minor);
    EXPECT_LE(e.mean, 0.05 * h);
    EXPECT_LE(e.worst, 0.3 * h);
}

TEST(Reconstruct, FillHolesClosesAPolarHoleOfTwelveVoxels) {
    // A unit sphere without its polar cap: a hole 12 voxels across.
    const double h = 0.01;
    const PointCloud all = spherePoints(150'000, 1.0, 0.0, 15);
    const PointCloud holed = withoutPolarCap(all, 6 * h);
    Report report;
    // The splat's hole filling alone: gap closing would close this hole too.
    ReconstructSettings plain = voxel(h);
    plain.closeGaps = false;
    const MeshCheck open = checkMesh(reconstructCloud(holed, plain, report).mesh);
    EXPECT_GT(open.boundaryEdges, 0u);
    ReconstructSettings fill = plain;
    fill.fillHolesVoxels = 12;
    const TriangleMesh m = reconstructCloud(holed, fill, report).mesh;
    expectOneClosedSurface(m, 2);
    // The patch follows the sphere; the rest is the fine splat's surface.
    const SurfaceError e = sphereError(m, 1.0);
    EXPECT_LE(e.worst, 0.5 * h);
    EXPECT_LE(e.mean, 0.05 * h);
    // A smaller setting leaves the hole open.
    fill.fillHolesVoxels = 6;
    EXPECT_GT(checkMesh(reconstructCloud(holed, fill, report).mesh).boundaryEdges, 0u);
}

TEST(Reconstruct, GapClosingClosesWhatTheSupportCouldBridgeAndNoMore) {
    // A unit sphere without a polar cap 10 voxels across: the band does not reach the hole's
    // middle, so marching cubes leaves a hole about 4 voxels across, well within 2 pi R.
    const double h = 0.01;
    const PointCloud all = spherePoints(150'000, 1.0, 0.0, 15);
    const PointCloud holed = withoutPolarCap(all, 5 * h);
    ReconstructSettings keep = voxel(h);
    keep.closeGaps = false;
    Report report;
    EXPECT_GT(checkMesh(reconstructCloud(holed, keep, report).mesh).boundaryEdges, 0u);
    const TriangleMesh m = reconstructCloud(holed, voxel(h), report).mesh;
    expectOneClosedSurface(m, 2);
    EXPECT_EQ(report.count("holes_filled"), 1);
    // The fan's centre is lifted from the rim's mean (0.05 voxel inside the sphere, the rim's
    // sagitta) onto the sphere by the rim normals' curvature; every other vertex is the splat's.
    EXPECT_LE(sphereError(m, 1.0).worst, 0.02 * h);
    // A hole of 40 voxels stays open: it is larger than the support reaches across.
    const PointCloud wide = withoutPolarCap(all, 20 * h);
    const MeshCheck open = checkMesh(reconstructCloud(wide, voxel(h), report).mesh);
    EXPECT_GT(open.boundaryEdges, 0u);
    EXPECT_EQ(report.count("holes_filled"), 0);
    EXPECT_EQ(open.components, 1u);
}

// The lattice is anchored to world coordinates (latticeAnchor), so the tree's nodes, and with
// them the order of the vertices, follow the world position, and the points' index
// coordinates differ from the local cloud's by rounding: the same surface to rounding, the
// same triangles but where a corner value sits within rounding of the isovalue. (This sphere
// of 25 voxels has lattice points on it, i^2 + j^2 + k^2 = 625, where the splat, exact on
// spheres, puts values of about zero: there a triangle may take another of the coincident
// vertices.)
TEST(Reconstruct, GeoreferencedOffsetGivesTheSameMesh) {
    PointCloud local = spherePoints(50'000, 0.5, 0.0, 3);
    PointCloud geo = local;
    geo.origin = {6.3e5, 4.9e6, 2.3e3};
    Report report;
    const TriangleMesh a = reconstructCloud(local, voxel(0.02), report).mesh;
    const TriangleMesh b = reconstructCloud(geo, voxel(0.02), report).mesh;
    ASSERT_GT(a.triangleCount(), 20'000u);
    // The offset is a whole number of voxels, so both lie on one lattice: every vertex of one
    // has a vertex of the other at its place, and the surfaces agree to rounding (the order
    // of the sums differs with the cells the points fall in). Which of two near-coincident
    // vertices a triangle takes at a corner valued at the isovalue may differ.
    const test::MeshMatch m = test::matchMeshes(a, b, geo.origin, 1e-3);
    EXPECT_EQ(m.unmatchedVertices, 0u);
    EXPECT_NEAR(double(a.vertexCount()), double(b.vertexCount()), a.vertexCount() / 1000.0);
    TriangleMesh moved = b;
    moved.origin = a.origin;
    // Fitted vertices (the default) keep to rounding too, but where a corner sits at the
    // isovalue its cube's case follows the rounding, and the case's triangles span the quad
    // around that corner by its other diagonal: with fitted vertices such quads bend by up to
    // 0.0044 voxel (measured), with linear ones by 0.0005. And the corner gap (MarchingCubes.h)
    // puts the vertices at such a corner on it in one mesh and kCornerGap (0.004 voxel) off it
    // in the other: linear vertices then differ by 0.0056 voxel (measured).
    EXPECT_LT(compareMeshes(moved, a).hausdorff, 0.01 * 0.02);
    ReconstructSettings linear = voxel(0.02);
    linear.vertices = VertexPlacement::Linear;
    const TriangleMesh la = reconstructCloud(local, linear, report).mesh;
    TriangleMesh lb = reconstructCloud(geo, linear, report).mesh;
    lb.origin = la.origin;
    EXPECT_LT(compareMeshes(lb, la).hausdorff, 0.0075 * 0.02);
}

// The default support (R = W + 1.5, where activity needs the nearest point) and R = W (where a
// weight alone tells it).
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
