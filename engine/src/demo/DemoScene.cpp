#include "vdbrecon/engine/DemoScene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <vector>

#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon {

namespace {

// SplitMix64 (Steele, Lea and Flood 2014): tiny, fast, and gives the same sequence with every
// compiler and standard library, unlike std:: distributions.
class Random {
public:
    explicit Random(std::uint64_t seed) : mState(seed) {}
    std::uint64_t next() {
        std::uint64_t z = (mState += 0x9e3779b97f4a7c15ull);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
        return z ^ (z >> 31);
    }
    /// Uniform in [0, 1).
    double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
    /// Standard normal (Box–Muller).
    double gaussian() {
        const double u = 1.0 - uniform();
        const double v = uniform();
        return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * std::numbers::pi * v);
    }

private:
    std::uint64_t mState;
};

// A rectangle corner + s*u + t*v, s, t in [0, 1], with outward normal n.
struct Rect {
    Vec3d corner, u, v;
    Vec3f n;
    std::int32_t label;
    double area() const {
        const Vec3d c{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                      u[0] * v[1] - u[1] * v[0]};
        return std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    }
};

struct Building {
    double x0, y0, x1, y1, height;
};

constexpr double kGroundSize = 60.0;
constexpr Building kBuildings[] = {
    {6.0, 8.0, 20.0, 22.0, 12.0},
    {26.0, 6.0, 34.0, 30.0, 24.0},
    {40.0, 10.0, 54.0, 18.0, 6.0},
    {10.0, 34.0, 30.0, 50.0, 16.0},
};
constexpr Vec3d kSphereCenter{45.0, 42.0, 4.0};
constexpr double kSphereRadius = 4.0;
constexpr std::int32_t kSphereLabel = 5;

bool insideFootprint(double x, double y) {
    for (const Building& b : kBuildings) {
        if (x > b.x0 && x < b.x1 && y > b.y0 && y < b.y1) return true;
    }
    return false;
}

std::vector<Rect> sceneRects() {
    std::vector<Rect> rects;
    rects.push_back({{0, 0, 0}, {kGroundSize, 0, 0}, {0, kGroundSize, 0}, {0, 0, 1}, 0});
    std::int32_t label = 1;
    for (const Building& b : kBuildings) {
        const double w = b.x1 - b.x0, d = b.y1 - b.y0, h = b.height;
        rects.push_back({{b.x0, b.y0, h}, {w, 0, 0}, {0, d, 0}, {0, 0, 1}, label});
        rects.push_back({{b.x0, b.y0, 0}, {w, 0, 0}, {0, 0, h}, {0, -1, 0}, label});
        rects.push_back({{b.x0, b.y1, 0}, {w, 0, 0}, {0, 0, h}, {0, 1, 0}, label});
        rects.push_back({{b.x0, b.y0, 0}, {0, d, 0}, {0, 0, h}, {-1, 0, 0}, label});
        rects.push_back({{b.x1, b.y0, 0}, {0, d, 0}, {0, 0, h}, {1, 0, 0}, label});
        ++label;
    }
    return rects;
}

}  // namespace

PointCloud generateDemoScene(const DemoSceneSettings& settings) {
    const std::vector<Rect> rects = sceneRects();
    // Surface areas decide how many points each piece gets. Ground samples that fall inside
    // a footprint are rejected below, which leaves the ground its visible share.
    std::vector<double> cumulative;
    double total = 0.0;
    for (const Rect& r : rects) {
        total += r.area();
        cumulative.push_back(total);
    }
    const double sphereArea = 4.0 * std::numbers::pi * kSphereRadius * kSphereRadius;
    total += sphereArea;

    Random rng(settings.seed);
    PointCloud cloud;
    cloud.origin = settings.origin;
    const std::size_t n = static_cast<std::size_t>(settings.pointCount);
    cloud.positions.reserve(n);
    cloud.normals.reserve(n);
    cloud.labels.reserve(n);
    while (cloud.size() < n) {
        const double pick = rng.uniform() * total;
        Vec3d p;
        Vec3f normal;
        std::int32_t label;
        if (pick >= cumulative.back()) {
            // Uniform on the sphere: z uniform in [-1, 1], angle uniform.
            const double z = 2.0 * rng.uniform() - 1.0;
            const double a = 2.0 * std::numbers::pi * rng.uniform();
            const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
            normal = {static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)),
                      static_cast<float>(z)};
            for (int k = 0; k < 3; ++k) p[k] = kSphereCenter[k] + kSphereRadius * normal[k];
            label = kSphereLabel;
        } else {
            std::size_t i = 0;
            while (cumulative[i] <= pick) ++i;
            const Rect& rc = rects[i];
            const double s = rng.uniform(), t = rng.uniform();
            for (int k = 0; k < 3; ++k) p[k] = rc.corner[k] + s * rc.u[k] + t * rc.v[k];
            if (i == 0 && insideFootprint(p[0], p[1])) continue;
            normal = rc.n;
            label = rc.label;
        }
        const double e = settings.noise * rng.gaussian();
        for (int k = 0; k < 3; ++k) p[k] += e * normal[k];
        cloud.positions.push_back(
            {static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2])});
        cloud.normals.push_back(normal);
        cloud.labels.push_back(label);
    }
    return cloud;
}

std::uint64_t writeDemoCity(const std::filesystem::path& path, const DemoCitySettings& s,
                            const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
    if (s.pointCount == 0 || s.pointsPerBlock == 0)
        throw InputError(path, "a city needs points and blocks");
    const std::uint64_t blocks = (s.pointCount + s.pointsPerBlock - 1) / s.pointsPerBlock;
    const auto side = static_cast<std::uint64_t>(std::ceil(std::sqrt(static_cast<double>(blocks))));
    constexpr double kBlock = 60.0;  // the demo block's extent
    AtomicFile file(path);
    std::ostream& out = file.stream();
    // The bounds comment is written when the points are: room for it is kept here.
    const std::string boundsRoom(6 * 25, ' ');
    out << "ply\nformat binary_little_endian 1.0\ncomment vdbrecon " VDBRECON_VERSION
           " demo city\ncomment bounds ";
    const auto boundsAt = out.tellp();
    out << boundsRoom << "\nelement vertex " << s.pointCount
        << "\nproperty double x\nproperty double y\nproperty double z\nproperty float nx\nproperty "
           "float ny\n"
           "property float nz\nproperty int segment\nend_header\n";
    BBoxd bounds;
    auto values = std::make_unique<LittleWriter>(out);
    for (std::uint64_t b = 0; b < blocks; ++b) {
        DemoSceneSettings block;
        block.pointCount = s.pointCount / blocks + (b < s.pointCount % blocks ? 1 : 0);
        block.seed = s.seed * 1000003 + b;
        block.noise = s.noise;
        block.origin = {0, 0, 0};
        const PointCloud cloud = generateDemoScene(block);
        const double x0 = s.origin[0] + static_cast<double>(b % side) * kBlock;
        const double y0 = s.origin[1] + static_cast<double>(b / side) * kBlock;
        const bool mirror = ((b % side) + (b / side)) % 2 == 1;
        for (std::size_t i = 0; i < cloud.size(); ++i) {
            const Vec3f& p = cloud.positions[i];
            const Vec3f& n = cloud.normals[i];
            const double x = mirror ? kBlock - p[0] : p[0], y = mirror ? kBlock - p[1] : p[1];
            const Vec3d w{x0 + x, y0 + y, s.origin[2] + p[2]};
            bounds.expand(w);
            for (double c : w) values->put(c);
            values->put(mirror ? -n[0] : n[0]);
            values->put(mirror ? -n[1] : n[1]);
            values->put(n[2]);
            values->put(cloud.labels[i]);
        }
        if (progress) progress(b + 1, blocks);
    }
    char text[6 * 25 + 1];
    std::snprintf(text, sizeof text, "%.17g %.17g %.17g %.17g %.17g %.17g", bounds.min[0],
                  bounds.min[1], bounds.min[2], bounds.max[0], bounds.max[1], bounds.max[2]);
    values->flush();
    out.seekp(boundsAt);
    out << text;
    file.commit();
    return blocks;
}

}  // namespace vdbrecon
