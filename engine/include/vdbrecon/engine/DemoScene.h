#pragma once
/// @file DemoScene.h
/// @brief The embedded default sample: a small georeferenced city block (ground, buildings of
/// several sizes and heights) and an object (a sphere), sampled with noise. It needs no
/// files, so `vdbrecon demo` and the tests run anywhere.

#include <cstdint>

#include <filesystem>
#include <functional>

#include "vdbrecon/engine/PointCloud.h"

namespace vdbrecon {

struct DemoSceneSettings {
    std::uint64_t pointCount = 200'000;  ///< points in total, distributed by surface area
    std::uint64_t seed = 1;              ///< same seed, same points (any platform)
    double noise = 0.01;                 ///< std. deviation along the normal, world units (m)
    /// World position of the block's south-west ground corner: a UTM-like coordinate, so
    /// the demo exercises the georeferenced path.
    Vec3d origin{632000.0, 4908000.0, 120.0};
};

/// @brief Samples the demo scene: a 60 m x 60 m ground, four box buildings (walls and roofs,
/// 6 m to 24 m tall), a sphere of radius 4 m resting on the ground. Points carry their exact
/// surface normal (outward, toward open air) and label 0 (ground), 1–4 (buildings), 5 (sphere).
/// The cloud's origin is settings.origin; points sit inside [0, 60] x [0, 60] x [0, 24] of it.
PointCloud generateDemoScene(const DemoSceneSettings& settings = {});

struct DemoCitySettings {
    std::uint64_t pointCount = 10'000'000;     ///< points in total
    std::uint64_t pointsPerBlock = 1'000'000;  ///< the most points generated at once
    std::uint64_t seed = 1;
    double noise = 0.01;
    Vec3d origin{632000.0, 4908000.0, 120.0};  ///< world position of the city's south-west corner
};

/// @brief Streams a synthetic city to a binary PLY (double world x y z, float normals, int
/// segment = the block's scene labels): ceil(N / pointsPerBlock) demo blocks on a square grid
/// of 60 m cells, grounds abutting, every other block mirrored in x and y for variety, each
/// block sampled with its own seed. Only one block is in memory at a time, so any N can be
/// written; the file appears only when complete. Deterministic for a given settings.
/// @param progress called after each block with (blocks done, blocks in all); may be empty
/// @return the number of blocks.
/// @throw InputError for pointCount or pointsPerBlock of 0; IoError when writing fails.
std::uint64_t writeDemoCity(const std::filesystem::path& path, const DemoCitySettings& settings,
                            const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});

}  // namespace vdbrecon
