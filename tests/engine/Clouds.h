#pragma once
// Oriented point clouds of analytic shapes, with exact normals, for the engine's tests (and the
// splat's, which take their positions and normals).

#include <cstddef>
#include <cstdint>

#include "vdbrecon/engine/PointCloud.h"

namespace vdbrecon::test {

// Uniform samples on a sphere of radius r around the origin with exact outward normals and
// optional Gaussian noise along the normal.
PointCloud spherePoints(std::size_t n, double r, double noise, std::uint64_t seed);

// Samples on the six faces of an axis-aligned cube [lo, lo + side]^3, exact outward normals,
// Gaussian noise of the given deviation along them; `corner`: only the three faces that meet
// at (lo + side)^3.
PointCloud cubePoints(std::size_t perFace, double lo, double side, double noise, std::uint64_t seed,
                      bool corner = false);

// Area-uniform samples on a torus around the z axis (tube radius minor), exact normals.
PointCloud torusPoints(std::size_t n, double major, double minor, std::uint64_t seed);

// Fraction of normals agreeing in sign with the reference normals.
double agreement(const PointCloud& c, const PointCloud& ref);

}  // namespace vdbrecon::test
