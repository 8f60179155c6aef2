#pragma once
// Private: one tiled reconstruction (Tiles.h) as steps that a single process or MPI ranks
// call: plan (pass 1, rank 0: TilePlan.cpp), load the plan (other ranks), make tiles
// (TileMake.cpp), merge (rank 0: TileMerge.cpp). TileFiles.h has the work folder's files.

#include <array>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "vdbrecon/engine/Tiles.h"

namespace vdbrecon::detail {

/// A tile: a square column over x, y (all of z).
using TileIndex = std::array<std::int32_t, 2>;

struct PlannedTile {
    TileIndex index{};
    std::uint64_t points = 0;         ///< its own points (without the halo); 0 for a tile planned
                                      ///< only because its neighbours' band reaches into it
    std::array<float, 2> lo{}, hi{};  ///< x, y bounds of its own points (local)
};

/// The x, y window of the points a tile reads: its cubes widened by the halo (local units).
struct PointWindow {
    double lo[2], hi[2];
    bool contains(const Vec3f& p) const {
        return p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1];
    }
};

/// The cubes a tile meshes, index space: x and y from lo to hi (inclusive, whole leaves),
/// every z.
struct CubeColumns {
    std::array<std::int32_t, 2> lo{}, hi{};
};

/// What pass 1 found and every tile needs; saved as plan.json in the work folder.
struct TilePlan {
    std::string fingerprint;  ///< input file and settings; a resume needs the same
    Vec3d origin{};           ///< the whole input's local frame
    Vec3f lo{}, hi{};         ///< bounds of the local positions (the Morton order's box)
    std::optional<Vec3d> sensor;
    bool normals = false;  ///< whether the records carry the file's normals
    double tileSize = 0.0, voxelSize = 0.0;
    std::array<double, 2> corner{};  ///< local x, y of tile (0, 0)'s lower corner
    std::uint64_t points = 0, skippedInvalid = 0, skippedNoReturn = 0;
    std::string format;
    std::vector<PlannedTile> tiles;  ///< sorted by index

    /// The splat's index coordinate along axis @p a of local coordinate @p x, and back: the
    /// lattice is anchored to world coordinates (latticeAnchor), not to the origin.
    double toIndex(double x, int a) const;
    double toLocal(double i, int a) const;
    /// Where the local origin lies on the lattice along axis @p a, in voxels.
    double latticeShift(int a) const;
    /// Index-space start of the leaf-aligned cubes of column @p t along x or y (@p a): the
    /// column's lower edge rounded down to whole leaves, so neighbouring tiles share each
    /// boundary exactly.
    std::int64_t tileEdge(std::int64_t t, int a) const;
    /// The cubes tile @p t meshes: its column's leaves.
    /// @throw InputError (setting "voxelSize") beyond 2^30 voxels from the origin.
    CubeColumns cubes(const TileIndex& t) const;
    /// The planned tile @p t, or nullptr.
    const PlannedTile* find(const TileIndex& t) const;
};

/// "X_Y", as tile files and reports name tile @p t.
std::string tileName(const TileIndex& t);

double secondsSince(std::chrono::steady_clock::time_point t);

class TileRun {
public:
    TileRun(std::filesystem::path input, const ReconstructSettings& settings, const TileGrid& grid,
            const TileSettings& tiles, const ReconstructOutputs& outputs, Report& report);

    /// Pass 1 (or, with resume and an unchanged plan, reading it back). Rank 0 only.
    void plan();
    /// Reads the plan rank 0 wrote.
    void loadPlan();
    std::size_t tileCount() const { return mPlan.tiles.size(); }
    bool tileDone(std::size_t t) const;
    /// Makes tile @p t and writes its result atomically into the work folder.
    void makeTile(std::size_t t);
    /// Joins the tile results into the outputs and removes the work folder. Rank 0 only.
    void merge();

    const TileSettings& tileSettings() const { return mTiles; }
    Report& report() { return mReport; }
    std::uint64_t tilePoints(std::size_t t) const { return mPlan.tiles[t].points; }
    /// Starts the clock of a progress stage.
    void startStage() { mStageStart = std::chrono::steady_clock::now(); }
    void progress(const std::string& stage, std::uint64_t done, std::uint64_t total,
                  std::uint64_t points) const;

private:
    std::filesystem::path pointsFile(const TileIndex& t) const;
    /// A tile's points that lie within a neighbour's point window: all that neighbours read.
    std::filesystem::path borderFile(const TileIndex& t) const;
    std::filesystem::path resultFile(const TileIndex& t) const;
    std::filesystem::path gridFile(const TileIndex& t) const;
    /// Pass 1: every point into its tile's points file.
    void sortIntoTiles();
    void deriveVoxelSize();
    void savePlan() const;
    bool readPlan(TilePlan& plan) const;
    /// How far beyond its cubes a tile needs points, world units.
    double pointMargin() const;
    void checkHalo() const;
    void addReachedTiles();
    /// The window of the points tile @p index reads.
    PointWindow pointWindow(const TileIndex& index) const;
    /// After the plan is known: every tile's border file, from its points file, in parallel.
    void writeBorders();
    /// Tile @p t's own points and its neighbours' within its window, in file order, with
    /// their ranks in the input.
    PointCloud readTilePoints(std::size_t t, std::vector<std::uint64_t>& ranks) const;
    /// The merged mesh's vertex count, from the tiles' border vertices alone.
    std::uint64_t mergedVertexCount() const;
    /// The report's figures of a finished run.
    void reportMerged(std::uint64_t active, std::uint64_t leaves, std::uint64_t vertices,
                      std::uint64_t triangles);

    std::filesystem::path mInput;
    ReconstructSettings mSettings;
    TileGrid mGrid;
    TileSettings mTiles;
    ReconstructOutputs mOutputs;
    Report& mReport;
    std::filesystem::path mWork;
    TilePlan mPlan;
    std::chrono::steady_clock::time_point mStageStart = std::chrono::steady_clock::now();
};

/// With MPI: plans on rank 0, spreads the tiles over the ranks, merges on rank 0.
/// @return false when the run stopped at maxTiles.
bool runTilesMpi(TileRun& run);

}  // namespace vdbrecon::detail
