// One tile of a tiled run: its points (own and halo) through the pipeline's core, meshed on
// its own cubes only. See Tiles.h for why the tiles then meet without cracks.
#include <algorithm>
#include <cstring>

#include <openvdb/openvdb.h>

#include "pipeline/Surface.h"
#include "tiles/TileFiles.h"
#include "tiles/TileRun.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon::detail {

namespace {

// The index-space box of a tile's cubes: its columns over every z.
openvdb::CoordBBox cubeBox(const CubeColumns& c) {
    constexpr int kLimit = 1 << 30;
    return {openvdb::Coord(c.lo[0], c.lo[1], -kLimit),
            openvdb::Coord(c.hi[0], c.hi[1], kLimit - 1)};
}

}  // namespace

bool TileRun::tileDone(std::size_t t) const {
    std::error_code ec;
    return std::filesystem::exists(resultFile(mPlan.tiles[t].index), ec);
}

PointCloud TileRun::readTilePoints(std::size_t t, std::vector<std::uint64_t>& ranks) const {
    const TileIndex& index = mPlan.tiles[t].index;
    const PointWindow window = pointWindow(index);
    // A neighbour's points within the window are all in its border file (writeBorders), in
    // its file's order, so only those are read.
    PointCloud cloud;
    cloud.origin = mPlan.origin;
    cloud.sensorOrigin = mPlan.sensor;
    for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy) {
            const TileIndex n = {index[0] + dx, index[1] + dy};
            const PlannedTile* planned = mPlan.find(n);
            if (!planned || planned->points == 0) continue;
            const bool own = dx == 0 && dy == 0;
            forEachRecord(own ? pointsFile(n) : borderFile(n), recordBytes(mPlan.normals),
                          [&](const char* r) {
                              const Vec3f p = recordPosition(r);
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
    return cloud;
}

void TileRun::makeTile(std::size_t t) {
    const auto start = std::chrono::steady_clock::now();
    const TileIndex& index = mPlan.tiles[t].index;
    const openvdb::CoordBBox box = cubeBox(mPlan.cubes(index));
    std::vector<std::uint64_t> ranks;
    PointCloud cloud = readTilePoints(t, ranks);
    TileResult result;
    result.ownPoints = mPlan.tiles[t].points;
    result.haloPoints = cloud.size();
    Report tileReport;
    runWithThreads(mSettings.threads, [&] {
        // In the order the whole sorted input has them, ties broken by their ranks in it.
        sortSpatially(cloud, mPlan.lo, mPlan.hi, ranks);
        ranks = {};
        SurfaceTarget target;
        target.cubes = &box;
        Surface surface =
            reconstructSurface(std::move(cloud), mSettings, mPlan.voxelSize, target, tileReport);
        result.mesh = std::move(surface.mesh);
        result.border = std::move(surface.border);
        // The tile's own leaves: its share of the whole grid.
        const openvdb::FloatGrid& grid = *surface.grid;
        auto own = openvdb::FloatGrid::create(grid.background());
        own->setTransform(grid.transform().copy());
        own->setGridClass(openvdb::GRID_LEVEL_SET);
        own->setName(grid.getName());
        for (auto it = grid.tree().cbeginLeaf(); it; ++it) {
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

}  // namespace vdbrecon::detail
