// Tiled reconstruction (see Tiles.h for the method and TileRun.h for the steps).
#include "vdbrecon/engine/Tiles.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <unordered_map>
#include <unordered_set>

#include <tbb/parallel_for.h>

#include <openvdb/tools/SignedFloodFill.h>
#include <nlohmann/json.hpp>

#include "Spacing.h"
#include "Threads.h"
#include "TileRun.h"
#include "VolumeGrids.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/engine/PointReader.h"
#include "vdbrecon/mesh/MarchingCubes.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/AtomicFile.h"
#include "vdbrecon/volume/Error.h"
#include "vdbrecon/volume/Splat.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

namespace {

// Peak memory per point of an untiled reconstruction, measured at 10 M points: 150 bytes with
// the file's normals (bench.sh city, 1.40 GiB), 145 with estimated ones (bench.sh e2e); with
// some room for denser scenes.
constexpr double kBytesPerPoint = 160.0;
// Points per batch read from the input or a tile file.
constexpr std::size_t kBatchPoints = 1 << 16;
// Work files hold native-endian records for this run's machines only.
constexpr char kResultMagic[8] = {'V', 'R', 'T', 'I', 'L', 'E', '1', '\0'};

double secondsSince(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

std::string tileName(const detail::TileIndex& t) {
    return std::to_string(t[0]) + "_" + std::to_string(t[1]);
}

// The farthest a point's splat reaches, in voxels (the wide splat's when filling holes).
double reachVoxels(const ReconstructSettings& s) {
    const double W = s.bandVoxels, R = s.radiusVoxels > 0 ? s.radiusVoxels : W + 1.0;
    const double g = 0.5 * s.fillHolesVoxels;
    return std::max(R, W) + g;
}

// Whether the tiles estimate or propagate normals (and so need their points' neighbours).
bool needsNeighbours(const ReconstructSettings& s, bool fileNormals) {
    return !fileNormals || s.orientation == Orientation::Propagate;
}

// How far beyond its cubes' box a tile needs points, world units: the leaves around the box
// whose values its cubes read (one leaf), the leaves whose points reach those (reach), the
// neighbours that give those points their normals (8 voxels), and a voxel for rounding.
double pointMargin(const ReconstructSettings& s, double voxel, bool fileNormals) {
    const int reachLeaves = static_cast<int>(std::ceil(reachVoxels(s) / 8.0));
    const double neighbours = needsNeighbours(s, fileNormals) ? 8.0 : 0.0;
    return voxel * (8.0 * (1 + reachLeaves) + neighbours + 1.0);
}

// Index-space start of the leaf-aligned cubes of tile t along x or y: the tile's lower
// edge rounded down to whole leaves, so neighbouring tiles share each boundary exactly.
std::int64_t tileEdge(std::int64_t t, double corner, double tileSize, double voxel) {
    return 8 * static_cast<std::int64_t>(
                   std::floor((corner + static_cast<double>(t) * tileSize) / (8.0 * voxel)));
}

// The cubes tile t meshes: its column's leaves, over every z.
openvdb::CoordBBox cubeBox(const detail::TilePlan& plan, const detail::TileIndex& t) {
    constexpr std::int64_t kLimit = std::int64_t{1} << 30;
    std::int64_t lo[2], hi[2];
    for (int a = 0; a < 2; ++a) {
        lo[a] = tileEdge(t[a], plan.corner[a], plan.tileSize, plan.voxelSize);
        hi[a] = tileEdge(t[a] + 1, plan.corner[a], plan.tileSize, plan.voxelSize) - 1;
        if (lo[a] < -kLimit || hi[a] >= kLimit)
            throw InputError("the input spans more than 2^30 voxels; use a larger --voxel");
    }
    return {
        openvdb::Coord(static_cast<int>(lo[0]), static_cast<int>(lo[1]), static_cast<int>(-kLimit)),
        openvdb::Coord(static_cast<int>(hi[0]), static_cast<int>(hi[1]),
                       static_cast<int>(kLimit - 1))};
}

// One point of a tile file: its rank in the input, its local position and (when the input has
// them) its normal.
std::size_t recordBytes(bool normals) {
    return 8 + 12 + (normals ? 12 : 0);
}

void writeRaw(std::vector<char>& out, const void* data, std::size_t n) {
    const char* p = static_cast<const char*>(data);
    out.insert(out.end(), p, p + n);
}

template <typename T>
void writeValue(std::ostream& out, const T& v) {
    out.write(reinterpret_cast<const char*>(&v), sizeof v);
}

template <typename T>
void readValue(std::istream& in, T& v, const std::filesystem::path& path) {
    in.read(reinterpret_cast<char*>(&v), sizeof v);
    if (!in) throw IoError(path, "truncated tile result");
}

template <typename T>
void writeArray(std::ostream& out, const T* data, std::size_t n) {
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n * sizeof(T)));
}

template <typename T>
void readArray(std::istream& in, T* data, std::size_t n, const std::filesystem::path& path) {
    in.read(reinterpret_cast<char*>(data), static_cast<std::streamsize>(n * sizeof(T)));
    if (!in) throw IoError(path, "truncated tile result");
}

// Writes (mode "wb") or appends ("ab") @p data to a tile file.
void writeBytes(const std::filesystem::path& path, const std::vector<char>& data,
                const char* mode) {
    std::FILE* f = std::fopen(path.c_str(), mode);
    const bool ok = f && std::fwrite(data.data(), 1, data.size(), f) == data.size();
    if (f && std::fclose(f) != 0) throw IoError(path, "write failed (disk full?)");
    if (!ok) throw IoError(path, "cannot write a tile file (disk full?)");
}

// Calls @p f with each record of a tile file.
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

// What a finished tile leaves in the work folder: its mesh (in the input's frame), the
// vertices it shares with other tiles, and its figures for the report.
struct TileResult {
    TriangleMesh mesh;
    std::vector<BorderVertex> border;
    std::uint64_t ownPoints = 0, haloPoints = 0, activeVoxels = 0, leaves = 0, peakRss = 0;
    double seconds = 0.0;
    std::vector<std::string> warnings;  ///< the tile's report's
};

void writeResult(const TileResult& r, const std::filesystem::path& path) {
    AtomicFile file(path);
    std::ostream& out = file.stream();
    out.write(kResultMagic, sizeof kResultMagic);
    writeValue(out, r.mesh.origin);
    const std::uint64_t counts[] = {
        r.mesh.vertexCount(), r.mesh.triangleCount(), r.border.size(), r.ownPoints,
        r.haloPoints,         r.activeVoxels,         r.leaves,        r.peakRss};
    writeArray(out, counts, std::size(counts));
    writeValue(out, r.seconds);
    writeArray(out, r.mesh.positions.data(), r.mesh.vertexCount());
    writeArray(out, r.mesh.normals.data(), r.mesh.vertexCount());
    writeArray(out, r.mesh.triangles.data(), r.mesh.triangleCount());
    for (const BorderVertex& b : r.border) {
        writeValue(out, b.vertex);
        writeValue(out, b.lower);
        writeValue(out, b.axis);
    }
    writeValue(out, static_cast<std::uint64_t>(r.warnings.size()));
    for (const std::string& w : r.warnings) {
        writeValue(out, static_cast<std::uint64_t>(w.size()));
        out.write(w.data(), static_cast<std::streamsize>(w.size()));
    }
    file.commit();
}

std::vector<BorderVertex> readBorderVertices(std::istream& in, std::uint64_t n,
                                             const std::filesystem::path& path) {
    std::vector<BorderVertex> border(n);
    for (BorderVertex& b : border) {
        readValue(in, b.vertex, path);
        readValue(in, b.lower, path);
        readValue(in, b.axis, path);
    }
    return border;
}

// The vertex count and border vertices of a tile result, without its mesh.
std::pair<std::uint64_t, std::vector<BorderVertex>> readBorder(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open a tile result");
    std::uint64_t counts[8];
    in.seekg(sizeof kResultMagic + sizeof(Vec3d));
    readArray(in, counts, 8, path);
    in.seekg(static_cast<std::streamoff>(sizeof kResultMagic + sizeof(Vec3d) + sizeof counts +
                                         sizeof(double) + counts[0] * 2 * sizeof(Vec3f) +
                                         counts[1] * 3 * sizeof(std::uint32_t)));
    return {counts[0], readBorderVertices(in, counts[2], path)};
}

TileResult readResult(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open a tile result");
    char magic[sizeof kResultMagic];
    in.read(magic, sizeof magic);
    if (!in || std::memcmp(magic, kResultMagic, sizeof magic) != 0)
        throw IoError(path, "not a tile result");
    TileResult r;
    readValue(in, r.mesh.origin, path);
    std::uint64_t counts[8];
    readArray(in, counts, 8, path);
    readValue(in, r.seconds, path);
    r.ownPoints = counts[3];
    r.haloPoints = counts[4];
    r.activeVoxels = counts[5];
    r.leaves = counts[6];
    r.peakRss = counts[7];
    r.mesh.positions.resize(counts[0]);
    r.mesh.normals.resize(counts[0]);
    r.mesh.triangles.resize(counts[1]);
    readArray(in, r.mesh.positions.data(), counts[0], path);
    readArray(in, r.mesh.normals.data(), counts[0], path);
    readArray(in, r.mesh.triangles.data(), counts[1], path);
    r.border = readBorderVertices(in, counts[2], path);
    std::uint64_t warnings = 0;
    readValue(in, warnings, path);
    for (std::uint64_t w = 0; w < warnings; ++w) {
        std::uint64_t length = 0;
        readValue(in, length, path);
        std::string text(length, '\0');
        readArray(in, text.data(), length, path);
        r.warnings.push_back(std::move(text));
    }
    return r;
}

// A cube edge, by its lower end and direction: how tiles name the vertices they share.
struct EdgeKey {
    std::array<std::int32_t, 3> lower;
    std::uint8_t axis;
    bool operator==(const EdgeKey& o) const { return lower == o.lower && axis == o.axis; }
};

struct EdgeKeyHash {
    std::size_t operator()(const EdgeKey& k) const {
        std::uint64_t h = static_cast<std::uint32_t>(k.lower[0]);
        h = h * 0x9E3779B97F4A7C15ull + static_cast<std::uint32_t>(k.lower[1]);
        h = h * 0x9E3779B97F4A7C15ull + static_cast<std::uint32_t>(k.lower[2]);
        h = h * 0x9E3779B97F4A7C15ull + k.axis;
        return static_cast<std::size_t>(h ^ (h >> 29));
    }
};

std::string describeNumber(double v) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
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

// Empties (and with @p removeFolder removes) a work folder, refusing one that holds files
// the run did not write.
void clearWorkFolder(const std::filesystem::path& dir, bool removeFolder) {
    std::error_code ec;
    if (!std::filesystem::exists(dir, ec)) return;
    if (!std::filesystem::is_directory(dir, ec))
        throw IoError(dir, "the tile work folder is not a folder");
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
        if (!isWorkFile(entry.path().filename().string())) {
            throw IoError(dir, "the tile work folder holds files vdbrecon did not write ('" +
                                   entry.path().filename().string() +
                                   "'); pick another with --work-dir");
        }
    }
    for (const auto& entry : std::filesystem::directory_iterator(dir))
        std::filesystem::remove(entry.path(), ec);
    if (removeFolder) std::filesystem::remove(dir, ec);
}

}  // namespace

std::uint64_t parseByteSize(const std::string& text) {
    std::size_t used = 0;
    double v = 0.0;
    try {
        v = std::stod(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    double unit = 1.0;
    std::string rest = text.substr(used);
    if (!rest.empty() && (rest.back() == 'B' || rest.back() == 'b') && rest.size() <= 2)
        rest.pop_back();
    if (rest == "K" || rest == "k")
        unit = 1024.0;
    else if (rest == "M" || rest == "m")
        unit = 1024.0 * 1024.0;
    else if (rest == "G" || rest == "g")
        unit = 1024.0 * 1024.0 * 1024.0;
    else if (rest == "T" || rest == "t")
        unit = 1024.0 * 1024.0 * 1024.0 * 1024.0;
    else if (!rest.empty())
        used = 0;
    if (used == 0 || !(v > 0) || !std::isfinite(v * unit)) {
        throw InputError("expected a size such as 4G, 512M or 1000000 bytes, got '" + text + "'");
    }
    return static_cast<std::uint64_t>(v * unit);
}

std::uint64_t physicalMemoryBytes() {
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
    return pages > 0 && page > 0
               ? static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page)
               : 0;
}

TileGrid chooseTileGrid(const std::filesystem::path& input, const ReconstructSettings& settings,
                        const TileSettings& tiles, Report& report) {
    auto reader = openPointReader(input, settings.read);
    const PointFileInfo& info = reader->info();
    TileGrid grid;
    if (tiles.tileSize > 0) {
        grid.size = tiles.tileSize;
        if (info.declaredBounds)
            grid.corner = {info.declaredBounds->min[0] - grid.size / 16,
                           info.declaredBounds->min[1] - grid.size / 16};
        return grid;
    }
    const std::uint64_t limit =
        tiles.memoryLimit > 0 ? tiles.memoryLimit : physicalMemoryBytes() / 2;
    if (limit == 0) return grid;
    // Text files state no count: about 30 bytes per line.
    const double points = info.declaredPoints
                              ? static_cast<double>(*info.declaredPoints)
                              : static_cast<double>(std::filesystem::file_size(input)) / 30.0;
    if (points * kBytesPerPoint <= static_cast<double>(limit)) return grid;
    // Bounds: the header's (LAS), else a scan.
    BBoxd box;
    if (info.declaredBounds) {
        box = *info.declaredBounds;
    } else {
        ScopedStage stage(report, "scan");
        PointBatch batch;
        while (reader->read(batch, kBatchPoints) > 0) {
            for (const Vec3d& p : batch.positions) box.expand(p);
        }
    }
    // Tiles of half the limit, as squares over x, y from the bounds' corner.
    const double tilesNeeded =
        std::ceil(points * kBytesPerPoint / (0.5 * static_cast<double>(limit)));
    const double ex = box.max[0] - box.min[0], ey = box.max[1] - box.min[1];
    grid.size = std::sqrt(ex * ey / tilesNeeded);
    // A strip (one extent near zero): tiles along it.
    if (!(grid.size > 0.05 * std::min(ex, ey))) grid.size = std::max(ex, ey) / tilesNeeded;
    if (!(grid.size > 0))
        throw InputError(
            input, "cannot choose a tile size for an input without x, y extent; pass --tile-size");
    // A sixteenth of a tile below the bounds, so that the data's edge and the band around it
    // stay inside the first tiles rather than on a seam.
    grid.corner = {box.min[0] - grid.size / 16, box.min[1] - grid.size / 16};
    return grid;
}

namespace detail {

TileRun::TileRun(std::filesystem::path input, const ReconstructSettings& settings,
                 const TileGrid& grid, const TileSettings& tiles, const ReconstructOutputs& outputs,
                 Report& report)
    : mInput(std::move(input)),
      mSettings(settings),
      mGrid(grid),
      mTiles(tiles),
      mOutputs(outputs),
      mReport(report) {
    const std::filesystem::path main = !outputs.mesh.empty() ? outputs.mesh : outputs.vdb;
    mWork =
        !tiles.workDir.empty() ? tiles.workDir : std::filesystem::path(main.string() + ".tiles");
}

std::filesystem::path TileRun::pointsFile(const TileIndex& t) const {
    return mWork / ("points_" + tileName(t) + ".bin");
}
std::filesystem::path TileRun::borderFile(const TileIndex& t) const {
    return mWork / ("border_" + tileName(t) + ".bin");
}
std::filesystem::path TileRun::resultFile(const TileIndex& t) const {
    return mWork / ("mesh_" + tileName(t) + ".bin");
}
std::filesystem::path TileRun::gridFile(const TileIndex& t) const {
    return mWork / ("grid_" + tileName(t) + ".vdb");
}

void TileRun::progress(const std::string& stage, std::uint64_t done, std::uint64_t total,
                       std::uint64_t points) const {
    if (!mTiles.progress) return;
    TileProgress p;
    p.stage = stage;
    p.done = done;
    p.total = total;
    p.points = points;
    p.seconds = secondsSince(mStageStart);
    mTiles.progress(p);
}

namespace {

// The input and every setting that shapes the tiles: a resume must see the same.
// The work folder's layout (points, border, mesh and grid files) and the splat's rule (its
// crease groups, Splat.h, and how its kernel rounds at the rim of each point's reach), named
// in the plan's fingerprint: tiles made by another rule would not meet the new ones without
// steps at the seams.
constexpr const char* kWorkLayout = "layout 2, splat 4";

std::string fingerprintOf(const std::filesystem::path& input, const ReconstructSettings& s,
                          const TileGrid& grid, const ReconstructOutputs& outputs) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(input, ec);
    const auto time = std::filesystem::last_write_time(input, ec).time_since_epoch().count();
    // The layout of the work folder comes first: a folder of another layout is not resumed.
    std::string f = std::string(kWorkLayout) + "|" + std::filesystem::absolute(input).string() +
                    "|" + std::to_string(size) + "|" + std::to_string(time);
    for (double v : {s.voxelSize, s.bandVoxels, s.radiusVoxels, s.fillHolesVoxels, grid.size})
        f += "|" + describeNumber(v);
    if (grid.corner)
        f += "|" + describeNumber((*grid.corner)[0]) + "|" + describeNumber((*grid.corner)[1]);
    f += "|" + std::to_string(s.neighbours) + "|" + std::to_string(static_cast<int>(s.orientation));
    if (s.sensor) {
        for (double v : *s.sensor) f += "|" + describeNumber(v);
    }
    f += std::string("|") + (s.read.skipInvalid ? "skip" : "strict") +
         (outputs.vdb.empty() ? "" : "|vdb");
    return f;
}

}  // namespace

void TileRun::plan() {
    const std::string fingerprint = fingerprintOf(mInput, mSettings, mGrid, mOutputs);
    if (mTiles.resume) {
        TilePlan saved;
        if (readPlan(saved) && saved.fingerprint == fingerprint) {
            mPlan = std::move(saved);
            mReport.setText("resumed", mWork.string());
            checkHalo();
            return;
        }
        mReport.warn("--resume: no matching plan in " + mWork.string() + "; starting over");
    }
    clearWorkFolder(mWork, false);
    mPlan = TilePlan{};
    mPlan.fingerprint = fingerprint;
    mPlan.tileSize = mGrid.size;
    if (mSettings.voxelSize > 0) {
        // Known now: refuse before pass 1 (with the file's normals, the smaller halo).
        mPlan.voxelSize = mSettings.voxelSize;
        mPlan.normals = openPointReader(mInput, mSettings.read)->info().attributes.normals;
        checkHalo();
    }
    std::error_code ec;
    std::filesystem::create_directories(mWork, ec);
    if (ec) throw IoError(mWork, "cannot create the tile work folder: " + ec.message());
    try {
        bucket();
        measureSpacing();
        checkHalo();
        addReachedTiles();
        writeBorders();
        savePlan();
    } catch (...) {
        // Nothing to resume from a plan that failed.
        try {
            clearWorkFolder(mWork, true);
        } catch (const Error&) {
        }
        throw;
    }
}

void TileRun::checkHalo() const {
    const double need =
        pointMargin(mSettings, mPlan.voxelSize, mPlan.normals) + 8.0 * mPlan.voxelSize;
    if (need > mPlan.tileSize) {
        char msg[240];
        std::snprintf(msg, sizeof msg,
                      "--tile-size %g is smaller than the halo of %g the settings need (voxel %g); "
                      "use a tile of at "
                      "least %g",
                      mPlan.tileSize, need, mPlan.voxelSize, 2.0 * need);
        throw InputError(mInput, msg);
    }
}

void TileRun::bucket() {
    ScopedStage stage(mReport, "bucket");
    mStageStart = std::chrono::steady_clock::now();
    auto reader = openPointReader(mInput, mSettings.read);
    const PointFileInfo& info = reader->info();
    const std::uint64_t declared = info.declaredPoints.value_or(0);
    mPlan.format = pointFormatName(info.format);
    mPlan.sensor = info.sensorOrigin;
    struct Bucket {
        std::vector<char> data;
        std::uint64_t points = 0;
        std::array<float, 2> lo{INFINITY, INFINITY}, hi{-INFINITY, -INFINITY};
    };
    std::map<TileIndex, Bucket> buckets;
    auto flush = [&](const TileIndex& t, Bucket& b) {
        if (b.data.empty()) return;
        writeBytes(pointsFile(t), b.data, "ab");
        b.data.clear();
    };
    PointBatch batch;
    std::uint64_t rank = 0;
    bool first = true;
    Vec3f lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
    const double invTile = 1.0 / mPlan.tileSize;
    std::uint64_t nextProgress = 1 << 22;
    Bucket* current = nullptr;
    TileIndex currentIndex{};
    while (reader->read(batch, kBatchPoints) > 0) {
        if (first) {
            // The frame readPointCloud() gives the whole input.
            mPlan.origin = cloudOrigin(info, batch.positions.front());
            mPlan.normals = !batch.normals.empty();
            if (mGrid.corner) {
                for (int a = 0; a < 2; ++a) mPlan.corner[a] = (*mGrid.corner)[a] - mPlan.origin[a];
            }
            first = false;
        }
        // A bucket's buffer: 256 MiB over all of them, between 64 KiB and 4 MiB each.
        const std::size_t cap = std::clamp<std::size_t>(
            (std::size_t{256} << 20) / std::max<std::size_t>(1, buckets.size()),
            std::size_t{64} << 10, std::size_t{4} << 20);
        const bool withNormals = mPlan.normals && !batch.normals.empty();
        for (std::size_t i = 0; i < batch.size(); ++i, ++rank) {
            const Vec3d& w = batch.positions[i];
            const Vec3f p = toLocal(w, mPlan.origin);
            TileIndex t;
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], p[a]);
                hi[a] = std::max(hi[a], p[a]);
            }
            for (int a = 0; a < 2; ++a)
                t[a] = static_cast<std::int32_t>(
                    std::floor((double(p[a]) - mPlan.corner[a]) * invTile));
            // Neighbouring points mostly share a tile: look it up only when it changes.
            if (!current || t != currentIndex) {
                current = &buckets[t];
                currentIndex = t;
            }
            Bucket& b = *current;
            writeRaw(b.data, &rank, 8);
            writeRaw(b.data, p.data(), 12);
            if (withNormals) writeRaw(b.data, batch.normals[i].data(), 12);
            ++b.points;
            for (int a = 0; a < 2; ++a) {
                b.lo[a] = std::min(b.lo[a], p[a]);
                b.hi[a] = std::max(b.hi[a], p[a]);
            }
            if (b.data.size() >= cap) flush(t, b);
        }
        if (rank >= nextProgress) {
            progress("bucket", rank, declared, rank);
            nextProgress = rank + (1 << 22);
        }
    }
    if (rank == 0) throw InputError(mInput, "no points to reconstruct");
    for (auto& [t, b] : buckets) {
        flush(t, b);
        mPlan.tiles.push_back({t, b.points, b.lo, b.hi});
    }
    mPlan.lo = lo;
    mPlan.hi = hi;
    mPlan.points = rank;
    warnBeyondFloatRange(mReport, std::max({std::abs(double(lo[0])), std::abs(double(lo[1])),
                                            std::abs(double(lo[2])), std::abs(double(hi[0])),
                                            std::abs(double(hi[1])), std::abs(double(hi[2]))}));
    mPlan.skippedInvalid = reader->skippedInvalid();
    mPlan.skippedNoReturn = reader->skippedNoReturn();
    progress("bucket", rank, declared, rank);
}

void TileRun::measureSpacing() {
    if (mSettings.voxelSize > 0) {
        mPlan.voxelSize = mSettings.voxelSize;
        return;
    }
    ScopedStage stage(mReport, "spacing");
    SpacingEstimator estimator(mPlan.lo, mPlan.hi);
    for (const PlannedTile& t : mPlan.tiles) {
        forEachRecord(pointsFile(t.index), recordBytes(mPlan.normals), [&](const char* r) {
            Vec3f p;
            std::memcpy(p.data(), r + 8, 12);
            estimator.add(p);
        });
    }
    mPlan.voxelSize = estimator.spacing();
    if (!(mPlan.voxelSize > 0))
        throw InputError(mInput, "cannot derive a voxel size (all points coincide); pass --voxel");
}

void TileRun::addReachedTiles() {
    // A cube's corners are all active only within the band (widened when filling holes) of a
    // point, so a column without points has surface to mesh when a neighbour's points come
    // that close to its cubes (which start at the leaf below its edge).
    const double reach =
        (mSettings.bandVoxels + 0.5 * mSettings.fillHolesVoxels + 1.0) * mPlan.voxelSize;
    std::vector<PlannedTile> reached;
    for (const PlannedTile& t : mPlan.tiles) {
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy) {
                const TileIndex n = {t.index[0] + dx, t.index[1] + dy};
                const int d[2] = {dx, dy};
                bool close = true;
                for (int a = 0; a < 2; ++a) {
                    if (d[a] > 0) {
                        const double start =
                            tileEdge(n[a], mPlan.corner[a], mPlan.tileSize, mPlan.voxelSize);
                        close &= t.hi[a] + reach >= start * mPlan.voxelSize;
                    } else if (d[a] < 0) {
                        const double end =
                            tileEdge(t.index[a], mPlan.corner[a], mPlan.tileSize, mPlan.voxelSize);
                        close &= t.lo[a] - reach < end * mPlan.voxelSize;
                    }
                }
                if (close) reached.push_back({n, 0, {}, {}});
            }
    }
    const auto byIndex = [](const PlannedTile& a, const PlannedTile& b) {
        return a.index < b.index;
    };
    std::sort(reached.begin(), reached.end(), byIndex);
    for (const PlannedTile& r : reached) {
        const auto at = std::lower_bound(mPlan.tiles.begin(), mPlan.tiles.end(), r, byIndex);
        if (at == mPlan.tiles.end() || at->index != r.index) mPlan.tiles.insert(at, r);
    }
}

void TileRun::savePlan() const {
    nlohmann::json j;
    j["fingerprint"] = mPlan.fingerprint;
    j["origin"] = mPlan.origin;
    j["lo"] = mPlan.lo;
    j["hi"] = mPlan.hi;
    if (mPlan.sensor) j["sensor"] = *mPlan.sensor;
    j["normals"] = mPlan.normals;
    j["tile_size"] = mPlan.tileSize;
    j["corner"] = mPlan.corner;
    j["voxel_size"] = mPlan.voxelSize;
    j["points"] = mPlan.points;
    j["skipped_invalid"] = mPlan.skippedInvalid;
    j["skipped_no_return"] = mPlan.skippedNoReturn;
    j["format"] = mPlan.format;
    nlohmann::json tiles = nlohmann::json::array();
    for (const PlannedTile& t : mPlan.tiles)
        tiles.push_back({{"index", t.index}, {"points", t.points}, {"lo", t.lo}, {"hi", t.hi}});
    j["tiles"] = tiles;
    AtomicFile file(mWork / "plan.json");
    file.stream() << j.dump(1) << "\n";
    file.commit();
}

bool TileRun::readPlan(TilePlan& plan) const {
    std::ifstream in(mWork / "plan.json");
    if (!in) return false;
    try {
        const nlohmann::json j = nlohmann::json::parse(in);
        plan.fingerprint = j.at("fingerprint").get<std::string>();
        plan.origin = j.at("origin").get<Vec3d>();
        plan.lo = j.at("lo").get<Vec3f>();
        plan.hi = j.at("hi").get<Vec3f>();
        if (j.contains("sensor")) plan.sensor = j.at("sensor").get<Vec3d>();
        plan.normals = j.at("normals").get<bool>();
        plan.tileSize = j.at("tile_size").get<double>();
        plan.corner = j.at("corner").get<std::array<double, 2>>();
        plan.voxelSize = j.at("voxel_size").get<double>();
        plan.points = j.at("points").get<std::uint64_t>();
        plan.skippedInvalid = j.at("skipped_invalid").get<std::uint64_t>();
        plan.skippedNoReturn = j.at("skipped_no_return").get<std::uint64_t>();
        plan.format = j.at("format").get<std::string>();
        for (const auto& t : j.at("tiles"))
            plan.tiles.push_back(
                {t.at("index").get<TileIndex>(), t.at("points").get<std::uint64_t>(),
                 t.at("lo").get<std::array<float, 2>>(), t.at("hi").get<std::array<float, 2>>()});
    } catch (const nlohmann::json::exception&) {
        return false;
    }
    return true;
}

void TileRun::loadPlan() {
    if (!readPlan(mPlan)) throw IoError(mWork / "plan.json", "cannot read the tile plan");
}

bool TileRun::tileDone(std::size_t t) const {
    std::error_code ec;
    return std::filesystem::exists(resultFile(mPlan.tiles[t].index), ec);
}

PointWindow TileRun::pointWindow(const TileIndex& index) const {
    const double voxel = mPlan.voxelSize;
    const openvdb::CoordBBox box = cubeBox(mPlan, index);
    const double margin = pointMargin(mSettings, voxel, mPlan.normals);
    PointWindow w;
    for (int a = 0; a < 2; ++a) {
        w.lo[a] = box.min()[a] * voxel - margin;
        w.hi[a] = (box.max()[a] + 1) * voxel + margin;
    }
    return w;
}

void TileRun::writeBorders() {
    ScopedStage stage(mReport, "borders");
    const std::size_t bytes = recordBytes(mPlan.normals);
    auto writeBorder = [&](const PlannedTile& tile) {
        if (tile.points == 0) return;
        // The neighbours' windows, tested exactly as makeTile() tests them.
        std::vector<PointWindow> windows;
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy) {
                if (dx != 0 || dy != 0)
                    windows.push_back(pointWindow({tile.index[0] + dx, tile.index[1] + dy}));
            }
        std::vector<char> out;
        forEachRecord(pointsFile(tile.index), bytes, [&](const char* r) {
            Vec3f p;
            std::memcpy(p.data(), r + 8, 12);
            if (std::any_of(windows.begin(), windows.end(),
                            [&](const PointWindow& w) { return w.contains(p); }))
                writeRaw(out, r, bytes);
        });
        writeBytes(borderFile(tile.index), out, "wb");
    };
    detail::runWithThreads(mSettings.threads, [&] {
        tbb::parallel_for(std::size_t(0), mPlan.tiles.size(),
                          [&](std::size_t t) { writeBorder(mPlan.tiles[t]); });
    });
}

void TileRun::makeTile(std::size_t t) {
    const auto start = std::chrono::steady_clock::now();
    const TileIndex& index = mPlan.tiles[t].index;
    const double voxel = mPlan.voxelSize;
    const openvdb::CoordBBox box = cubeBox(mPlan, index);
    const PointWindow window = pointWindow(index);
    // The tile's points: its own and its neighbours' within the margin, in the order the
    // whole sorted input has them. A neighbour's points within the margin are all in its
    // border file (writeBorders), in its file's order, so only those are read.
    PointCloud cloud;
    cloud.origin = mPlan.origin;
    cloud.sensorOrigin = mPlan.sensor;
    std::vector<std::uint64_t> ranks;
    for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy) {
            const TileIndex n = {index[0] + dx, index[1] + dy};
            const auto at = std::lower_bound(
                mPlan.tiles.begin(), mPlan.tiles.end(), PlannedTile{n, 0, {}, {}},
                [](const PlannedTile& a, const PlannedTile& b) { return a.index < b.index; });
            if (at == mPlan.tiles.end() || at->index != n || at->points == 0) continue;
            const bool own = dx == 0 && dy == 0;
            const std::filesystem::path file = own ? pointsFile(n) : borderFile(n);
            forEachRecord(file, recordBytes(mPlan.normals), [&](const char* r) {
                Vec3f p;
                std::memcpy(p.data(), r + 8, 12);
                if (!window.contains(p)) return;
                std::uint64_t rank;
                std::memcpy(&rank, r, 8);
                ranks.push_back(rank);
                cloud.positions.push_back(p);
                if (mPlan.normals) {
                    Vec3f nrm;
                    std::memcpy(nrm.data(), r + 20, 12);
                    cloud.normals.push_back(nrm);
                }
            });
        }
    TileResult result;
    result.ownPoints = mPlan.tiles[t].points;
    result.haloPoints = cloud.size();
    Report tileReport;
    detail::runWithThreads(mSettings.threads, [&] {
        sortSpatially(cloud, mPlan.lo, mPlan.hi, ranks);
        ranks = {};
        orientCloud(cloud, mSettings, tileReport);
        SplatSettings splat;
        splat.voxelSize = voxel;
        splat.bandVoxels = mSettings.bandVoxels;
        splat.radiusVoxels = mSettings.radiusVoxels;
        splat.fillHolesVoxels = mSettings.fillHolesVoxels;
        openvdb::FloatGrid::Ptr grid =
            splatPoints(std::move(cloud.positions), std::move(cloud.normals), cloud.origin, splat);
        cloud = PointCloud{};
        MarchingCubesSettings mc;
        mc.origin = mPlan.origin;
        BoxMesh part = extractSurfaceInBox(*grid, box, mc);
        result.mesh = std::move(part.mesh);
        result.border = std::move(part.border);
        // The tile's own leaves: its share of the whole grid.
        auto own = openvdb::FloatGrid::create(grid->background());
        own->setTransform(grid->transform().copy());
        own->setGridClass(openvdb::GRID_LEVEL_SET);
        own->setName(grid->getName());
        for (auto it = grid->tree().cbeginLeaf(); it; ++it) {
            if (!box.isInside(it->origin())) continue;
            result.activeVoxels += it->onVoxelCount();
            ++result.leaves;
            if (!mOutputs.vdb.empty())
                own->tree().addLeaf(new openvdb::FloatTree::LeafNodeType(*it));
        }
        if (!mOutputs.vdb.empty())
            writeVdbFile({own}, gridFile(index), {VdbCompression::Blosc, false});
    });
    result.warnings = tileReport.warnings();
    result.seconds = secondsSince(start);
    result.peakRss = peakRssBytes();
    writeResult(result, resultFile(index));
}

void TileRun::merge() {
    ScopedStage stage(mReport, "merge");
    mStageStart = std::chrono::steady_clock::now();
    const bool split = mTiles.splitTiles;
    std::optional<MeshStreamWriter> writer;
    std::filesystem::path splitDir;
    std::string ext = mOutputs.mesh.extension().string();
    if (split) {
        const std::filesystem::path main = !mOutputs.mesh.empty() ? mOutputs.mesh : mOutputs.vdb;
        splitDir = main.parent_path() / (main.stem().string() + "_tiles");
        std::error_code ec;
        std::filesystem::create_directories(splitDir, ec);
        if (ec) throw IoError(splitDir, "cannot create the tiles' folder: " + ec.message());
    } else if (!mOutputs.mesh.empty()) {
        // The merged mesh's vertex count, from the tiles' borders alone: the PLY writer then
        // puts every face in place.
        std::uint64_t vertices = 0;
        std::unordered_set<EdgeKey, EdgeKeyHash> seen;
        for (const PlannedTile& t : mPlan.tiles) {
            auto [count, border] = readBorder(resultFile(t.index));
            vertices += count;
            for (const BorderVertex& b : border)
                vertices -= !seen.insert(EdgeKey{b.lower, b.axis}).second;
        }
        writer.emplace(mOutputs.mesh, mPlan.origin, true, vertices);
    }
    openvdb::FloatGrid::Ptr merged;
    std::unordered_map<EdgeKey, std::uint64_t, EdgeKeyHash> shared;
    nlohmann::json tiles = nlohmann::json::array();
    std::uint64_t vertices = 0, triangles = 0, active = 0, leaves = 0;
    std::vector<std::uint64_t> index;
    for (std::size_t t = 0; t < mPlan.tiles.size(); ++t) {
        const TileIndex& ti = mPlan.tiles[t].index;
        TileResult r = readResult(resultFile(ti));
        active += r.activeVoxels;
        leaves += r.leaves;
        for (const std::string& w : r.warnings) mReport.warn("tile " + tileName(ti) + ": " + w);
        const openvdb::CoordBBox box = cubeBox(mPlan, ti);
        nlohmann::json entry = {{"index", ti},
                                {"points", r.ownPoints},
                                {"points_with_halo", r.haloPoints},
                                {"vertices", r.mesh.vertexCount()},
                                {"triangles", r.mesh.triangleCount()},
                                {"active_voxels", r.activeVoxels},
                                {"seconds", r.seconds},
                                {"peak_rss_bytes", r.peakRss}};
        // The column's x, y; z: the data's, widened by the band.
        Vec3d bmin, bmax;
        for (int a = 0; a < 2; ++a) {
            bmin[a] = mPlan.origin[a] + box.min()[a] * mPlan.voxelSize;
            bmax[a] = mPlan.origin[a] + (box.max()[a] + 1) * mPlan.voxelSize;
        }
        const double band = (mSettings.bandVoxels + 1.0) * mPlan.voxelSize;
        bmin[2] = mPlan.origin[2] + mPlan.lo[2] - band;
        bmax[2] = mPlan.origin[2] + mPlan.hi[2] + band;
        entry["bounds"] = {{"min", bmin}, {"max", bmax}};
        if (split) {
            if (!mOutputs.mesh.empty()) {
                const std::string name = "tile_" + tileName(ti) + ext;
                writeMesh(r.mesh, splitDir / name);
                entry["mesh"] = name;
            }
            vertices += r.mesh.vertexCount();
            triangles += r.mesh.triangleCount();
        } else if (writer) {
            // Shared vertices by their edge: the first tile to write one numbers it.
            index.resize(r.mesh.vertexCount());
            std::uint64_t next = writer->vertexCount();
            std::size_t b = 0;
            for (std::size_t v = 0; v < index.size(); ++v) {
                if (b < r.border.size() && r.border[b].vertex == v) {
                    const auto [it, fresh] =
                        shared.try_emplace(EdgeKey{r.border[b].lower, r.border[b].axis}, next);
                    index[v] = it->second;
                    if (fresh) ++next;
                    ++b;
                } else {
                    index[v] = next++;
                }
            }
            writer->append(r.mesh, index);
        }
        if (!mOutputs.vdb.empty()) {
            const openvdb::GridPtrVec g = readVdbFile(gridFile(ti));
            auto grid = openvdb::GridBase::grid<openvdb::FloatGrid>(g.front());
            if (split) {
                const std::string name = "tile_" + tileName(ti) + ".vdb";
                openvdb::tools::signedFloodFill(grid->tree());
                writeReconstructionVdb({grid}, mInput, mPlan.voxelSize, mSettings, mOutputs,
                                       splitDir / name);
                entry["vdb"] = name;
            } else if (!merged) {
                merged = grid;
            } else {
                // The tiles' leaves are disjoint: move them over.
                std::vector<openvdb::FloatTree::LeafNodeType*> moved;
                grid->tree().stealNodes(moved);
                for (auto* leaf : moved) merged->tree().addLeaf(leaf);
            }
        }
        tiles.push_back(entry);
        progress("merge", t + 1, mPlan.tiles.size(), 0);
    }
    if (writer) {
        writer->commit();
        vertices = writer->vertexCount();
        triangles = writer->triangleCount();
    }
    if (merged) {
        openvdb::tools::signedFloodFill(merged->tree());
        writeReconstructionVdb({merged}, mInput, mPlan.voxelSize, mSettings, mOutputs,
                               mOutputs.vdb);
    }
    if (split) {
        nlohmann::json manifest = {{"creator", "vdbrecon " VDBRECON_VERSION},
                                   {"input", mInput.filename().string()},
                                   {"origin", mPlan.origin},
                                   {"voxel_size", mPlan.voxelSize},
                                   {"tile_size", mPlan.tileSize},
                                   {"points", mPlan.points},
                                   {"tiles", tiles}};
        AtomicFile file(splitDir / "manifest.json");
        file.stream() << manifest.dump(1) << "\n";
        file.commit();
    }
    mReport.setText("input", mInput.string());
    mReport.setText("input_format", mPlan.format);
    mReport.setCount("points_read", static_cast<std::int64_t>(mPlan.points));
    mReport.setCount("points", static_cast<std::int64_t>(mPlan.points));
    mReport.setCount("points_skipped_invalid", static_cast<std::int64_t>(mPlan.skippedInvalid));
    mReport.setCount("points_skipped_no_return", static_cast<std::int64_t>(mPlan.skippedNoReturn));
    mReport.setValue("voxel_size", mPlan.voxelSize);
    mReport.setValue("band_voxels", mSettings.bandVoxels);
    mReport.setValue("tile_size", mPlan.tileSize);
    mReport.setCount("tiles", static_cast<std::int64_t>(mPlan.tiles.size()));
    mReport.setCount("active_voxels", static_cast<std::int64_t>(active));
    mReport.setCount("leaf_nodes", static_cast<std::int64_t>(leaves));
    mReport.setCount("vertices", static_cast<std::int64_t>(vertices));
    mReport.setCount("triangles", static_cast<std::int64_t>(triangles));
    if (split) mReport.setText("tiles_folder", splitDir.string());
    mReport.setSection("tiles", tiles.dump());
    clearWorkFolder(mWork, true);
}

}  // namespace detail

bool reconstructTiledToFiles(const std::filesystem::path& input,
                             const ReconstructSettings& settings, const TileGrid& grid,
                             const TileSettings& tiles, const ReconstructOutputs& outputs,
                             Report& report) {
    if (!(grid.size > 0)) throw InputError("--tile-size must be > 0");
    const char* refused = settings.segment                          ? "--segment"
                          : settings.smoothSteps > 0                ? "--smooth"
                          : settings.outlierStd > 0                 ? "--outliers"
                          : settings.downsampleVoxel > 0            ? "--downsample"
                          : settings.method == SplatMethod::Spheres ? "--method spheres"
                                                                    : nullptr;
    if (refused) {
        throw InputError(input,
                         std::string(refused) +
                             " needs the whole cloud at once and does not run in tiles; drop it or "
                             "the tiling (--tile-size, --memory-limit)");
    }
    if (!outputs.mesh.empty()) meshFormatFromPath(outputs.mesh);
    detail::TileRun run(input, settings, grid, tiles, outputs, report);
    if (mpiEnabled()) return detail::runTilesMpi(run);
    run.plan();
    std::uint64_t made = 0, done = 0, points = 0;
    {
        ScopedStage stage(report, "tiles");
        run.startStage();
        for (std::size_t t = 0; t < run.tileCount(); ++t) {
            if (run.tileDone(t)) {
                ++done;
                continue;
            }
            if (tiles.maxTiles > 0 && made == tiles.maxTiles) break;
            run.makeTile(t);
            ++made;
            ++done;
            points += run.tilePoints(t);
            run.progress("tiles", done, run.tileCount(), points);
        }
    }
    report.setCount("tiles", static_cast<std::int64_t>(run.tileCount()));
    report.setCount("tiles_done", static_cast<std::int64_t>(done));
    if (done < run.tileCount()) return false;
    run.merge();
    return true;
}

}  // namespace vdbrecon
