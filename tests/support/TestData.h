#pragma once
// Test support: seeded generators and independent writers for every point format, so the
// readers are checked against files that the readers' own code did not produce.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "vdbrecon/base/Types.h"
#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon::test {

/// A folder under the system temp folder, removed with everything in it on destruction.
class TempDir {
public:
    TempDir();
    ~TempDir();
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    const std::filesystem::path& path() const { return mPath; }
    std::filesystem::path operator/(const std::string& name) const { return mPath / name; }
    /// Names of the entries in the folder, sorted (hidden temporary files included).
    std::vector<std::string> list() const;

private:
    std::filesystem::path mPath;
};

struct TestPoint {
    Vec3d position;
    Vec3f normal;
    Rgb8 color;
    std::uint16_t intensity;
    std::uint8_t classification;  // < 32, valid for every LAS point format
    std::int32_t label;
};

/// @p n points uniformly in a cube of side @p extent around @p center, unit normals,
/// every attribute random; the same seed gives the same points.
std::vector<TestPoint> randomPoints(std::size_t n, std::uint64_t seed,
                                    const Vec3d& center = {0, 0, 0}, double extent = 10.0);

/// A random indexed mesh (geometry arbitrary; for format round trips).
TriangleMesh randomMesh(std::size_t vertices, std::size_t triangles, std::uint64_t seed,
                        bool normals, bool segments);

/// The unit sphere as an icosahedron subdivided @p levels times (20 * 4^levels triangles),
/// welded, counter-clockwise seen from outside, with exact normals; closed, genus 0.
TriangleMesh icosphere(int levels);

// ---- PLY -------------------------------------------------------------------------------
struct PlyOptions {
    std::string encoding = "binary_little_endian";  // or "ascii", "binary_big_endian"
    bool doubleCoordinates = false;
    bool normals = true, colors = true, intensity = true, labels = true;
    bool scrambled = false;      // properties in a shuffled order, plus unknown and list ones
    bool extraElements = false;  // an element before "vertex" and a face element after it
};
void writePly(const std::filesystem::path& path, const std::vector<TestPoint>& points,
              const PlyOptions& options = {});

// ---- XYZ / PTS / CSV --------------------------------------------------------------------
struct TextOptions {
    char separator = ' ';
    bool headerLine = false;  // "x y z nx ny nz" names first
    bool countLine = false;   // a PTS count line first
    bool normals = false;
    bool intensityAndColor = false;  // PTS layout: x y z i r g b
};
void writeText(const std::filesystem::path& path, const std::vector<TestPoint>& points,
               const TextOptions& options = {});

// ---- LAS --------------------------------------------------------------------------------
struct LasOptions {
    int versionMinor = 2;
    int pointFormat = 3;
    Vec3d scale{0.001, 0.001, 0.001};
    Vec3d offset{0, 0, 0};
    std::uint16_t extraBytes = 0;
    bool withVlr = true;  // one VLR between header and points
};
void writeLas(const std::filesystem::path& path, const std::vector<TestPoint>& points,
              const LasOptions& options = {});

// ---- PCD --------------------------------------------------------------------------------
struct PcdOptions {
    std::string data = "binary";  // "ascii", "binary", "binary_compressed"
    bool normals = true;
    bool colors = true;
    std::size_t width = 0;     // organized when > 0: height = ceil(points with gaps / width)
    std::size_t nanEvery = 0;  // insert a NaN "no return" point after every k points
    Vec3d viewpoint{0, 0, 0};
};
void writePcd(const std::filesystem::path& path, const std::vector<TestPoint>& points,
              const PcdOptions& options = {});

/// LZF compression (liblzf's format), greedy over a 3-byte hash, for PCD test files.
std::vector<unsigned char> lzfCompress(const std::vector<unsigned char>& data);

// ---- files ------------------------------------------------------------------------------
std::string readBytes(const std::filesystem::path& path);
void writeBytes(const std::filesystem::path& path, const std::string& bytes);

}  // namespace vdbrecon::test
