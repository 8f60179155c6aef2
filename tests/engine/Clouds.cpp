#include "Clouds.h"

#include <cmath>
#include <numbers>
#include <random>

namespace vdbrecon::test {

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
                      bool corner) {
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

// Fraction of normals agreeing in sign with the reference normals.
double agreement(const PointCloud& c, const PointCloud& ref) {
    std::size_t same = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
        const Vec3f &a = c.normals[i], &b = ref.normals[i];
        same += a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > 0;
    }
    return static_cast<double>(same) / static_cast<double>(c.size());
}

}  // namespace vdbrecon::test
