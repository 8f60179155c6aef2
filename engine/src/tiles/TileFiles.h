#pragma once
// Private: the files of a tiled run's work folder. Points files hold records (rank in the
// input, local position, normal when the input has them); a finished tile leaves a result
// (its mesh, the vertices it shares with other tiles, its figures). Native byte order: the
// files serve the machines of one run only.

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon::detail {

/// Points per batch read from the input or a tile file.
inline constexpr std::size_t kBatchPoints = 1 << 16;

/// Bytes of one point record: rank (8), local position (12), normal (12, when present).
inline std::size_t recordBytes(bool normals) {
    return 8 + 12 + (normals ? 12 : 0);
}

/// Appends @p n bytes at @p data to @p out.
inline void appendBytes(std::vector<char>& out, const void* data, std::size_t n) {
    const char* p = static_cast<const char*>(data);
    out.insert(out.end(), p, p + n);
}

/// Writes (mode "wb") or appends ("ab") @p data to a tile file.
/// @throw IoError when the write fails.
void writeBytes(const std::filesystem::path& path, const std::vector<char>& data, const char* mode);

/// Calls @p f with each record of @p bytes bytes in a tile file, in file order.
template <typename F>
void forEachRecord(const std::filesystem::path& path, std::size_t bytes, const F& f) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot read a tile file");
    std::vector<char> buffer(bytes * kBatchPoints);
    while (in) {
        in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
        const std::size_t n = static_cast<std::size_t>(in.gcount()) / bytes;
        for (std::size_t i = 0; i < n; ++i) f(buffer.data() + i * bytes);
    }
}

/// The local position of a record.
inline Vec3f recordPosition(const char* record) {
    Vec3f p;
    std::memcpy(p.data(), record + 8, 12);
    return p;
}

/// What a finished tile leaves in the work folder: its mesh (in the input's frame), the
/// vertices it shares with other tiles, and its figures for the report.
struct TileResult {
    TriangleMesh mesh;
    std::vector<BorderVertex> border;
    std::uint64_t ownPoints = 0, haloPoints = 0, activeVoxels = 0, leaves = 0, peakRss = 0;
    double seconds = 0.0;
    std::vector<std::string> warnings;  ///< the tile's report's
};

/// Writes @p r atomically.
void writeResult(const TileResult& r, const std::filesystem::path& path);
/// @throw IoError for a missing, foreign or truncated result.
TileResult readResult(const std::filesystem::path& path);
/// The vertex count and border vertices of a result, without its mesh.
std::pair<std::uint64_t, std::vector<BorderVertex>> readBorder(const std::filesystem::path& path);

/// @brief Empties (and with @p removeFolder removes) a work folder.
/// @throw IoError when it holds files the run did not write.
void clearWorkFolder(const std::filesystem::path& dir, bool removeFolder);

}  // namespace vdbrecon::detail
