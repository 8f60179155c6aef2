// Tiled reconstruction: how large the tiles are, and the run that makes and merges them (see
// Tiles.h for the method and TileRun.h for the steps).
#include "vdbrecon/engine/Tiles.h"

#include <algorithm>
#include <cmath>

#include "pipeline/Settings.h"
#include "tiles/TileFiles.h"
#include "tiles/TileRun.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/engine/PointReader.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon {

namespace {

// Peak memory per point of an untiled reconstruction, with some room for denser scenes
// (docs/benchmarks.md has the measurements).
constexpr double kBytesPerPoint = 160.0;

// The input's bounds: the header's (LAS), else a scan (stage "scan").
BBoxd inputBounds(PointReader& reader, Report& report) {
    if (reader.info().declaredBounds) return *reader.info().declaredBounds;
    ScopedStage stage(report, "scan");
    BBoxd box;
    PointBatch batch;
    while (reader.read(batch, detail::kBatchPoints) > 0) {
        for (const Vec3d& p : batch.positions) box.expand(p);
    }
    return box;
}

}  // namespace

TileGrid chooseTileGrid(const std::filesystem::path& input, const ReconstructSettings& settings,
                        const TileSettings& tiles, Report& report) {
    auto reader = openPointReader(input, settings.read);
    const PointFileInfo& info = reader->info();
    TileGrid grid;
    if (tiles.tileSize > 0) {
        grid.tileSize = tiles.tileSize;
        if (info.declaredBounds)
            grid.corner = {info.declaredBounds->min[0] - grid.tileSize / 16,
                           info.declaredBounds->min[1] - grid.tileSize / 16};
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
    const BBoxd box = inputBounds(*reader, report);
    // Tiles of half the limit, as squares over x, y from the bounds' corner.
    const double tilesNeeded =
        std::ceil(points * kBytesPerPoint / (0.5 * static_cast<double>(limit)));
    const double ex = box.max[0] - box.min[0], ey = box.max[1] - box.min[1];
    grid.tileSize = std::sqrt(ex * ey / tilesNeeded);
    // A strip (one extent near zero): tiles along it.
    if (!(grid.tileSize > 0.05 * std::min(ex, ey))) grid.tileSize = std::max(ex, ey) / tilesNeeded;
    if (!(grid.tileSize > 0)) {
        throw InputError::ofSetting(
            "tileSize", input,
            "cannot choose a tile size for an input without x, y extent; give one");
    }
    // A sixteenth of a tile below the bounds, so that the data's edge and the band around it
    // stay inside the first tiles rather than on a seam.
    grid.corner = {box.min[0] - grid.tileSize / 16, box.min[1] - grid.tileSize / 16};
    return grid;
}

bool reconstructTiles(const std::filesystem::path& input, const ReconstructSettings& settings,
                      const TileGrid& grid, const TileSettings& tiles,
                      const ReconstructOutputs& outputs, Report& report) {
    if (!(grid.tileSize > 0)) throw InputError::ofSetting("tileSize", "the tile size must be > 0");
    if (const auto refused = detail::wholeCloudSetting(settings)) {
        throw InputError::ofSetting(refused->field, input,
                                    std::string(refused->words) +
                                        " needs the whole cloud at once and does not run in "
                                        "tiles; drop it or the tiling");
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
