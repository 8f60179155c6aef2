// Benchmark input generator (not a test).
// Usage: vdbrecon_make_bench_data las N OUT.las   N random georeferenced points, LAS 1.2
//                                                 point format 3 (the test support's writer)
//        vdbrecon_make_bench_data city N OUT.ply  the demo city block with N points at the
//                                                 local origin, as float x y z nx ny nz: the
//                                                 PLY layout vdb_tool reads
//        vdbrecon_make_bench_data city-xyz N OUT.ply  the same without normals
//        vdbrecon_make_bench_data sphere N OUT.ply REF.ply  N uniform samples of the unit
//                                                 sphere with exact normals, and a fine
//                                                 tessellation of it as the reference mesh
//        vdbrecon_make_bench_data torus N OUT.ply REF.ply   the same for a torus of radii 1.2
//                                                 and 0.4 around the z axis
//        vdbrecon_make_bench_data outliers PERCENT IN.ply OUT.ply  IN's points (with normals)
//                                                 plus PERCENT % more, uniform in its bounding
//                                                 box, with random unit normals
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "TestData.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace {

int writeCity(std::size_t n, const char* path, bool withNormals) {
    vdbrecon::DemoSceneSettings s;
    s.pointCount = n;
    s.origin = {0, 0, 0};
    const vdbrecon::PointCloud cloud = vdbrecon::generateDemoScene(s);
    std::FILE* f = std::fopen(path, "wb");
    if (!f) {
        std::perror(path);
        return 1;
    }
    std::fprintf(f,
                 "ply\nformat binary_little_endian 1.0\nelement vertex %zu\nproperty float "
                 "x\nproperty float y\n%s",
                 cloud.size(),
                 withNormals ? "property float z\nproperty float nx\nproperty float ny\nproperty "
                               "float nz\nend_header\n"
                             : "property float z\nend_header\n");
    std::vector<float> row(withNormals ? 6 : 3);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        for (int a = 0; a < 3; ++a) {
            row[a] = cloud.positions[i][a];
            if (withNormals) row[3 + a] = cloud.normals[i][a];
        }
        std::fwrite(row.data(), sizeof(float), row.size(), f);
    }
    return std::fclose(f) == 0 ? 0 : 1;
}

// A closed surface given by its parametrization over [0, 1)^2: position and unit normal.
struct Shape {
    double area;
    void (*at)(double u, double v, vdbrecon::Vec3d& p, vdbrecon::Vec3d& n);
    // Area density over (u, v), at most 1, for rejection sampling.
    double (*density)(double u, double v);
};

constexpr double kPi = std::numbers::pi;
constexpr double kMajor = 1.2, kMinor = 0.4;

const Shape kSphere{4 * kPi,
                    [](double u, double v, vdbrecon::Vec3d& p, vdbrecon::Vec3d& n) {
                        // From the south pole up, so that the tessellation's triangles face out.
                        const double a = 2 * kPi * u, b = kPi * (1 - v);
                        n = {std::sin(b) * std::cos(a), std::sin(b) * std::sin(a), std::cos(b)};
                        p = n;
                    },
                    [](double, double v) { return std::sin(kPi * v); }};

const Shape kTorus{
    4 * kPi * kPi * kMajor * kMinor,
    [](double u, double v, vdbrecon::Vec3d& p, vdbrecon::Vec3d& n) {
        const double a = 2 * kPi * u, b = 2 * kPi * v;
        n = {std::cos(b) * std::cos(a), std::cos(b) * std::sin(a), std::sin(b)};
        const double ring = kMajor + kMinor * std::cos(b);
        p = {ring * std::cos(a), ring * std::sin(a), kMinor * std::sin(b)};
    },
    [](double, double v) { return (kMajor + kMinor * std::cos(2 * kPi * v)) / (kMajor + kMinor); }};

// N area-uniform samples with exact normals (seeded), and a 2048 x 1024 tessellation.
int writeShape(const Shape& shape, std::size_t n, const char* points, const char* reference) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    vdbrecon::PointCloud cloud;
    while (cloud.size() < n) {
        const double u = uniform(rng), v = uniform(rng);
        if (uniform(rng) > shape.density(u, v)) continue;
        vdbrecon::Vec3d p, nrm;
        shape.at(u, v, p, nrm);
        cloud.positions.push_back({float(p[0]), float(p[1]), float(p[2])});
        cloud.normals.push_back({float(nrm[0]), float(nrm[1]), float(nrm[2])});
    }
    vdbrecon::writePointCloudPly(cloud, points);
    constexpr int kU = 2048, kV = 1024;
    vdbrecon::TriangleMesh mesh;
    for (int j = 0; j <= kV; ++j)
        for (int i = 0; i < kU; ++i) {
            vdbrecon::Vec3d p, nrm;
            shape.at(double(i) / kU, double(j) / kV, p, nrm);
            mesh.positions.push_back({float(p[0]), float(p[1]), float(p[2])});
            mesh.normals.push_back({float(nrm[0]), float(nrm[1]), float(nrm[2])});
        }
    // The seam v = 1 is the row v = 0 again for the torus; the sphere's rows 0 and kV are its
    // poles, one vertex each (the first of the row), with one triangle per quad there.
    const bool wrap = shape.at == kTorus.at;
    auto index = [&](int i, int j) {
        if (wrap && j == kV) j = 0;
        if (!wrap && (j == 0 || j == kV)) i = 0;
        return static_cast<std::uint32_t>(j * kU + (i % kU));
    };
    for (int j = 0; j < kV; ++j)
        for (int i = 0; i < kU; ++i) {
            const std::uint32_t a = index(i, j), b = index(i + 1, j), c = index(i + 1, j + 1),
                                d = index(i, j + 1);
            if (a != b && b != c && a != c) mesh.triangles.push_back({a, b, c});
            if (a != c && c != d && a != d) mesh.triangles.push_back({a, c, d});
        }
    vdbrecon::writeMesh(mesh, reference);
    return 0;
}

// The points of @p in, plus @p percent % uniform in their bounding box with random normals.
int writeWithOutliers(double percent, const char* in, const char* out) {
    vdbrecon::Report report;
    vdbrecon::PointCloud cloud = vdbrecon::readPointCloud(in, {}, report);
    if (cloud.normals.size() != cloud.size()) {
        std::fprintf(stderr, "%s: no normals\n", in);
        return 1;
    }
    vdbrecon::Vec3f lo = cloud.positions.front(), hi = lo;
    for (const vdbrecon::Vec3f& p : cloud.positions) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
        }
    }
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
    std::normal_distribution<float> gauss(0.0f, 1.0f);
    const auto extra = static_cast<std::size_t>(cloud.size() * percent / 100.0);
    const std::size_t n = cloud.size();
    cloud.positions.resize(n + extra);
    cloud.normals.resize(n + extra);
    for (std::size_t i = n; i < n + extra; ++i) {
        vdbrecon::Vec3f nrm{gauss(rng), gauss(rng), gauss(rng)};
        const float len = std::sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
        for (int a = 0; a < 3; ++a) {
            cloud.positions[i][a] = lo[a] + (hi[a] - lo[a]) * uniform(rng);
            cloud.normals[i][a] = nrm[a] / len;
        }
    }
    vdbrecon::writePointCloudPly(cloud, out);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    const std::string mode = argc >= 4 ? argv[1] : "";
    if (mode == "outliers" && argc == 5)
        return writeWithOutliers(std::atof(argv[2]), argv[3], argv[4]);
    if ((mode == "sphere" || mode == "torus") && argc == 5) {
        return writeShape(mode == "sphere" ? kSphere : kTorus, std::strtoull(argv[2], nullptr, 10),
                          argv[3], argv[4]);
    }
    if (argc != 4 || (mode != "las" && mode != "city" && mode != "city-xyz")) {
        std::fprintf(stderr,
                     "usage: %s las|city|city-xyz N OUT, sphere|torus N OUT REF, or outliers "
                     "PERCENT IN OUT\n",
                     argv[0]);
        return 1;
    }
    const std::size_t n = std::strtoull(argv[2], nullptr, 10);
    if (mode != "las") return writeCity(n, argv[3], mode == "city");
    const auto pts = vdbrecon::test::randomPoints(n, 1, {637000, 849000, 450}, 1000.0);
    vdbrecon::test::LasOptions o;
    o.offset = {636000, 848000, 0};
    vdbrecon::test::writeLas(argv[3], pts, o);
    return 0;
}
