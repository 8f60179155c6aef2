// A tiled run's plan (pass 1): every point into its tile's file, the voxel size, the tiles
// that the band reaches, the border files, plan.json. See Tiles.h for the method.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include <nlohmann/json.hpp>

#include "pipeline/Settings.h"
#include "pipeline/Spacing.h"
#include "tiles/TileFiles.h"
#include "tiles/TileRun.h"
#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/engine/PointReader.h"
#include "vdbrecon/volume/SplatSettings.h"

namespace vdbrecon::detail {

namespace {

// The work folder's layout (points, border, mesh and grid files) and the splat's rule (its
// crease groups, Splat.h, and how its kernel rounds at the rim of each point's reach), named
// in the plan's fingerprint: tiles made by another rule would not meet the new ones without
// steps at the seams.
constexpr const char* kWorkLayout = "layout 3, splat 4";

// Whether the tiles estimate or propagate normals (and so need their points' neighbours).
bool needsNeighbours(const ReconstructSettings& s, bool fileNormals) {
    return !fileNormals || s.orientation == Orientation::Propagate;
}

// The input and every setting that shapes the tiles: a resume must see the same.
std::string fingerprintOf(const std::filesystem::path& input, const ReconstructSettings& s,
                          const TileGrid& grid, const ReconstructOutputs& outputs) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(input, ec);
    const auto time = std::filesystem::last_write_time(input, ec).time_since_epoch().count();
    // The layout of the work folder comes first: a folder of another layout is not resumed.
    std::string f = std::string(kWorkLayout) + "|" + std::filesystem::absolute(input).string() +
                    "|" + std::to_string(size) + "|" + std::to_string(time) + "|" +
                    describeSettings(s);
    char buf[80];
    std::snprintf(buf, sizeof buf, "|%.17g", grid.tileSize);
    f += buf;
    if (grid.corner) {
        std::snprintf(buf, sizeof buf, "|%.17g|%.17g", (*grid.corner)[0], (*grid.corner)[1]);
        f += buf;
    }
    return f + (outputs.vdb.empty() ? "" : "|vdb");
}

}  // namespace

std::string tileName(const TileIndex& t) {
    return std::to_string(t[0]) + "_" + std::to_string(t[1]);
}

double secondsSince(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

double TilePlan::latticeShift(int a) const {
    return (origin[a] - latticeAnchor(origin, voxelSize)[a]) / voxelSize;
}

double TilePlan::toIndex(double x, int a) const {
    return x / voxelSize + latticeShift(a);
}

double TilePlan::toLocal(double i, int a) const {
    return (i - latticeShift(a)) * voxelSize;
}

std::int64_t TilePlan::tileEdge(std::int64_t t, int a) const {
    return 8 * static_cast<std::int64_t>(
                   std::floor(toIndex(corner[a] + static_cast<double>(t) * tileSize, a) / 8.0));
}

CubeColumns TilePlan::cubes(const TileIndex& t) const {
    constexpr std::int64_t kLimit = std::int64_t{1} << 30;
    CubeColumns c;
    for (int a = 0; a < 2; ++a) {
        const std::int64_t first = tileEdge(t[a], a);
        const std::int64_t last = tileEdge(t[a] + 1, a) - 1;
        if (first < -kLimit || last >= kLimit) {
            throw InputError::ofSetting("voxelSize",
                                        "the input spans more than 2^30 voxels; use a larger "
                                        "voxel size");
        }
        c.lo[a] = static_cast<std::int32_t>(first);
        c.hi[a] = static_cast<std::int32_t>(last);
    }
    return c;
}

const PlannedTile* TilePlan::find(const TileIndex& t) const {
    const auto at = std::lower_bound(
        tiles.begin(), tiles.end(), t,
        [](const PlannedTile& a, const TileIndex& index) { return a.index < index; });
    return at != tiles.end() && at->index == t ? &*at : nullptr;
}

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
        mReport.warn("cannot resume: no matching plan in " + mWork.string() + "; starting over");
    }
    clearWorkFolder(mWork, false);
    mPlan = TilePlan{};
    mPlan.fingerprint = fingerprint;
    mPlan.tileSize = mGrid.tileSize;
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
        sortIntoTiles();
        deriveVoxelSize();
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

double TileRun::pointMargin() const {
    // The leaves around the box whose values its cubes read (one leaf), the leaves whose
    // points reach those (the splat's reach, with the neighbours that give those points their
    // curvature), the neighbours that give those points their normals (kNormalReachVoxels),
    // and a voxel for rounding.
    const SplatReach reach = splatReach(splatSettingsOf(mSettings, mPlan.voxelSize));
    const int reachLeaves = static_cast<int>(std::ceil(reach.pointVoxels / 8.0));
    const double neighbours = needsNeighbours(mSettings, mPlan.normals) ? kNormalReachVoxels : 0.0;
    return mPlan.voxelSize * (8.0 * (1 + reachLeaves) + neighbours + 1.0);
}

void TileRun::checkHalo() const {
    const double need = pointMargin() + 8.0 * mPlan.voxelSize;
    if (need > mPlan.tileSize) {
        char msg[240];
        std::snprintf(msg, sizeof msg,
                      "the tile size %g is smaller than the halo of %g the settings need (voxel "
                      "%g); use a tile of at least %g",
                      mPlan.tileSize, need, mPlan.voxelSize, 2.0 * need);
        throw InputError::ofSetting("tileSize", mInput, msg);
    }
}

void TileRun::sortIntoTiles() {
    ScopedStage stage(mReport, "bucket");
    mStageStart = std::chrono::steady_clock::now();
    auto reader = openPointReader(mInput, mSettings.read);
    const PointFileInfo& info = reader->info();
    const std::uint64_t declared = info.declaredPoints.value_or(0);
    mPlan.format = pointFormatName(info.format);
    mPlan.sensor = info.sensorOrigin;
    // The records bound for one tile's points file, and that tile's figures.
    struct PendingRecords {
        std::vector<char> data;
        std::uint64_t points = 0;
        std::array<float, 2> lo{INFINITY, INFINITY}, hi{-INFINITY, -INFINITY};
    };
    std::map<TileIndex, PendingRecords> pending;
    auto flush = [&](const TileIndex& t, PendingRecords& b) {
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
    PendingRecords* current = nullptr;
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
        // A tile's buffer: 256 MiB over all of them, between 64 KiB and 4 MiB each.
        const std::size_t cap = std::clamp<std::size_t>(
            (std::size_t{256} << 20) / std::max<std::size_t>(1, pending.size()),
            std::size_t{64} << 10, std::size_t{4} << 20);
        const bool withNormals = mPlan.normals && !batch.normals.empty();
        for (std::size_t i = 0; i < batch.size(); ++i, ++rank) {
            const Vec3f p = toLocal(batch.positions[i], mPlan.origin);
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
                current = &pending[t];
                currentIndex = t;
            }
            PendingRecords& b = *current;
            appendBytes(b.data, &rank, 8);
            appendBytes(b.data, p.data(), 12);
            if (withNormals) appendBytes(b.data, batch.normals[i].data(), 12);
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
    for (auto& [t, b] : pending) {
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

void TileRun::deriveVoxelSize() {
    try {
        mPlan.voxelSize = detail::deriveVoxelSize(mSettings, [&] {
            // The whole cloud's estimateSpacing(), from its tiles' files.
            ScopedStage stage(mReport, "spacing");
            SpacingEstimator estimator(mPlan.lo, mPlan.hi);
            for (const PlannedTile& t : mPlan.tiles) {
                forEachRecord(pointsFile(t.index), recordBytes(mPlan.normals),
                              [&](const char* r) { estimator.add(recordPosition(r)); });
            }
            return estimator.spacing();
        });
    } catch (const InputError& e) {
        throw InputError(mInput, e);
    }
}

void TileRun::addReachedTiles() {
    // A cube's corners are all active only within the band (widened when filling holes) of a
    // point, so a column without points has surface to mesh when a neighbour's points come
    // that close to its cubes (which start at the leaf below its edge).
    const SplatReach splat = splatReach(splatSettingsOf(mSettings, mPlan.voxelSize));
    const double reach = (splat.activeVoxels + 1.0) * mPlan.voxelSize;
    std::vector<PlannedTile> reached;
    for (const PlannedTile& t : mPlan.tiles) {
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy) {
                const TileIndex n = {t.index[0] + dx, t.index[1] + dy};
                const int d[2] = {dx, dy};
                bool close = true;
                for (int a = 0; a < 2; ++a) {
                    if (d[a] > 0) {
                        const double start = mPlan.toLocal(double(mPlan.tileEdge(n[a], a)), a);
                        close &= t.hi[a] + reach >= start;
                    } else if (d[a] < 0) {
                        const double end = mPlan.toLocal(double(mPlan.tileEdge(t.index[a], a)), a);
                        close &= t.lo[a] - reach < end;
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

PointWindow TileRun::pointWindow(const TileIndex& index) const {
    const CubeColumns cubes = mPlan.cubes(index);
    const double margin = pointMargin();
    PointWindow w;
    for (int a = 0; a < 2; ++a) {
        w.lo[a] = mPlan.toLocal(cubes.lo[a], a) - margin;
        w.hi[a] = mPlan.toLocal(cubes.hi[a] + 1.0, a) + margin;
    }
    return w;
}

void TileRun::writeBorders() {
    ScopedStage stage(mReport, "borders");
    const std::size_t bytes = recordBytes(mPlan.normals);
    auto writeBorder = [&](const PlannedTile& tile) {
        if (tile.points == 0) return;
        // The neighbours' windows, tested exactly as readTilePoints() tests them.
        std::vector<PointWindow> windows;
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy) {
                if (dx != 0 || dy != 0)
                    windows.push_back(pointWindow({tile.index[0] + dx, tile.index[1] + dy}));
            }
        std::vector<char> out;
        forEachRecord(pointsFile(tile.index), bytes, [&](const char* r) {
            const Vec3f p = recordPosition(r);
            if (std::any_of(windows.begin(), windows.end(),
                            [&](const PointWindow& w) { return w.contains(p); }))
                appendBytes(out, r, bytes);
        });
        writeBytes(borderFile(tile.index), out, "wb");
    };
    runWithThreads(mSettings.threads, [&] {
        tbb::parallel_for(std::size_t(0), mPlan.tiles.size(),
                          [&](std::size_t t) { writeBorder(mPlan.tiles[t]); });
    });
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

}  // namespace vdbrecon::detail
