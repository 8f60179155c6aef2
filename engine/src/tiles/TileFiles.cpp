#include "tiles/TileFiles.h"

#include <cstdio>

#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/BinaryIo.h"

namespace vdbrecon::detail {

namespace {

constexpr char kResultMagic[8] = {'V', 'R', 'T', 'I', 'L', 'E', '1', '\0'};
constexpr std::size_t kResultCounts = 8;

template <typename T>
void read(std::istream& in, T* data, std::size_t n, const std::filesystem::path& path) {
    if (!readNative(in, data, n)) throw IoError(path, "truncated tile result");
}

std::vector<BorderVertex> readBorderVertices(std::istream& in, std::uint64_t n,
                                             const std::filesystem::path& path) {
    std::vector<BorderVertex> border(n);
    for (BorderVertex& b : border) {
        read(in, &b.vertex, 1, path);
        read(in, &b.lower, 1, path);
        read(in, &b.axis, 1, path);
    }
    return border;
}

// Files a run puts in its work folder (and so may remove).
bool isWorkFile(const std::string& name) {
    auto starts = [&](const char* p) { return name.rfind(p, 0) == 0; };
    auto ends = [&](const char* s) {
        const std::size_t n = std::strlen(s);
        return name.size() >= n && name.compare(name.size() - n, n, s) == 0;
    };
    return name == "plan.json" || (starts("points_") && ends(".bin")) ||
           (starts("border_") && ends(".bin")) || (starts("mesh_") && ends(".bin")) ||
           (starts("grid_") && ends(".vdb")) ||
           (starts(".") && name.find(".tmp-") != std::string::npos);
}

}  // namespace

void writeBytes(const std::filesystem::path& path, const std::vector<char>& data,
                const char* mode) {
    std::FILE* f = std::fopen(path.c_str(), mode);
    const bool ok = f && std::fwrite(data.data(), 1, data.size(), f) == data.size();
    if (f && std::fclose(f) != 0) throw IoError(path, "write failed (disk full?)");
    if (!ok) throw IoError(path, "cannot write a tile file (disk full?)");
}

void writeResult(const TileResult& r, const std::filesystem::path& path) {
    AtomicFile file(path);
    std::ostream& out = file.stream();
    writeNative(out, kResultMagic, sizeof kResultMagic);
    writeNative(out, &r.mesh.origin, 1);
    const std::uint64_t counts[kResultCounts] = {
        r.mesh.vertexCount(), r.mesh.triangleCount(), r.border.size(), r.ownPoints,
        r.haloPoints,         r.activeVoxels,         r.leaves,        r.peakRss};
    writeNative(out, counts, kResultCounts);
    writeNative(out, &r.seconds, 1);
    writeNative(out, r.mesh.positions.data(), r.mesh.vertexCount());
    writeNative(out, r.mesh.normals.data(), r.mesh.vertexCount());
    writeNative(out, r.mesh.triangles.data(), r.mesh.triangleCount());
    for (const BorderVertex& b : r.border) {
        writeNative(out, &b.vertex, 1);
        writeNative(out, &b.lower, 1);
        writeNative(out, &b.axis, 1);
    }
    const std::uint64_t warnings = r.warnings.size();
    writeNative(out, &warnings, 1);
    for (const std::string& w : r.warnings) {
        const std::uint64_t length = w.size();
        writeNative(out, &length, 1);
        writeNative(out, w.data(), w.size());
    }
    file.commit();
}

std::pair<std::uint64_t, std::vector<BorderVertex>> readBorder(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open a tile result");
    std::uint64_t counts[kResultCounts];
    in.seekg(sizeof kResultMagic + sizeof(Vec3d));
    read(in, counts, kResultCounts, path);
    in.seekg(static_cast<std::streamoff>(sizeof kResultMagic + sizeof(Vec3d) + sizeof counts +
                                         sizeof(double) + counts[0] * 2 * sizeof(Vec3f) +
                                         counts[1] * 3 * sizeof(std::uint32_t)));
    return {counts[0], readBorderVertices(in, counts[2], path)};
}

TileResult readResult(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open a tile result");
    char magic[sizeof kResultMagic];
    if (!readNative(in, magic, sizeof magic) || std::memcmp(magic, kResultMagic, sizeof magic) != 0)
        throw IoError(path, "not a tile result");
    TileResult r;
    read(in, &r.mesh.origin, 1, path);
    std::uint64_t counts[kResultCounts];
    read(in, counts, kResultCounts, path);
    read(in, &r.seconds, 1, path);
    r.ownPoints = counts[3];
    r.haloPoints = counts[4];
    r.activeVoxels = counts[5];
    r.leaves = counts[6];
    r.peakRss = counts[7];
    r.mesh.positions.resize(counts[0]);
    r.mesh.normals.resize(counts[0]);
    r.mesh.triangles.resize(counts[1]);
    read(in, r.mesh.positions.data(), counts[0], path);
    read(in, r.mesh.normals.data(), counts[0], path);
    read(in, r.mesh.triangles.data(), counts[1], path);
    r.border = readBorderVertices(in, counts[2], path);
    std::uint64_t warnings = 0;
    read(in, &warnings, 1, path);
    for (std::uint64_t w = 0; w < warnings; ++w) {
        std::uint64_t length = 0;
        read(in, &length, 1, path);
        std::string text(length, '\0');
        read(in, text.data(), length, path);
        r.warnings.push_back(std::move(text));
    }
    return r;
}

void clearWorkFolder(const std::filesystem::path& dir, bool removeFolder) {
    std::error_code ec;
    if (!std::filesystem::exists(dir, ec)) return;
    if (!std::filesystem::is_directory(dir, ec))
        throw IoError(dir, "the tile work folder is not a folder");
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
        if (!isWorkFile(entry.path().filename().string())) {
            throw IoError(dir, "the tile work folder holds files vdbrecon did not write ('" +
                                   entry.path().filename().string() +
                                   "'); pick another work folder");
        }
    }
    for (const auto& entry : std::filesystem::directory_iterator(dir))
        std::filesystem::remove(entry.path(), ec);
    if (removeFolder) std::filesystem::remove(dir, ec);
}

}  // namespace vdbrecon::detail
