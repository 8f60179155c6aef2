#pragma once
/// @file Tiles.h
/// @brief Reconstruction of inputs larger than memory: the points are bucketed into tiles
/// on disk, each tile is reconstructed on its own, and the tiles' meshes are stitched.
///
/// Method. Tiles are square columns of side S over x and y (z is not cut). Pass 1 streams the
/// input once and appends each point (file rank, local float position, normal) to the file
/// of the tile holding it. Pass 2 reconstructs each
/// tile from its own points and those of its neighbours' files within a halo: normals,
/// orientation, splat, and marching cubes on the tile's own cubes only
/// (extractSurfaceInBox). Every tile uses the whole input's local frame, voxel lattice and
/// Morton order, and holds every point whose splat reaches the values its cubes read, so
/// those values are bit for bit the untiled run's: vertices that tiles share are equal, and
/// the stitched mesh (vertices joined by cube edge) has no crack and no repeated triangle.
/// With normals from the file, a sensor or upward orientation, the result is the untiled mesh
/// (the same triangles and vertices, in another order). Estimated normals are the same where
/// a point's neighbours lie within the halo; propagated signs are decided per tile (a part
/// that crosses tiles faces the same way in each where the tiles' votes agree, as they do
/// for terrain and the buildings on it).
///
/// The work folder holds the plan, the tile files and each finished tile's mesh (written
/// atomically), so an interrupted run continues with resume. Processes share it: with MPI
/// (built with VDBRECON_MPI), rank 0 plans and merges and the others take tiles one at a
/// time; the output is the single-process output.

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "vdbrecon/base/Memory.h"
#include "vdbrecon/engine/Reconstruct.h"

namespace vdbrecon {

/// Where the tiles lie: columns of side `tileSize` over x, y, one of them with its lower
/// corner at world `corner` (empty: at the input's local origin).
struct TileGrid {
    double tileSize = 0.0;
    std::optional<std::array<double, 2>> corner;
};

/// @brief The tiles a reconstruction of @p input needs: tiles.tileSize when set; else none
/// (tileSize 0) when the input's points (the header's count, or an estimate from the file size)
/// fit tiles.memoryLimit at the measured cost per point, else a side for tiles of half the
/// limit. The grid starts a sixteenth of a tile below the bounds' minimum when they are known
/// (the header's, or when it scans the file for them). Adds stage "scan" when it scans.
TileGrid chooseTileGrid(const std::filesystem::path& input, const ReconstructSettings& settings,
                        const TileSettings& tiles, Report& report);

/// @brief reconstructToFiles() in the tiles of @p grid (tileSize > 0). Outputs: the merged mesh
/// (written as the tiles are joined; memory independent of its size), or with splitTiles
/// the tile meshes and manifest; the .vdb (outputs.vdb) holds one merged grid "surface"
/// (which needs memory for the whole grid), or with splitTiles one file per tile beside the
/// meshes; the preview is not made (the mesh is not held). Settings that need the whole
/// cloud at once (segment, smooth, outliers, downsample, the spheres method) are refused.
/// Report: stages "bucket", "spacing", "tiles", "merge"; counts "tiles", "tiles_done" and
/// those of reconstructToFiles(); a section "tiles" with each tile's index, box, points
/// (own and with halo), vertices, triangles, active voxels, seconds and peak RSS.
/// @return false when it stopped at tiles.maxTiles before the end (the output is not written).
/// @throw InputError, IoError as reconstructToFiles(); InputError when the halo the settings
/// need is wider than the tile.
bool reconstructTiles(const std::filesystem::path& input, const ReconstructSettings& settings,
                      const TileGrid& grid, const TileSettings& tiles,
                      const ReconstructOutputs& outputs, Report& report);

/// @brief Whether this process was started by an MPI launcher with more than one rank and
/// the build has MPI (VDBRECON_MPI). Then reconstructTiles() runs on every rank, tiles
/// spread over them; call mpiInit() first.
bool mpiEnabled();
/// @brief This process's MPI rank: 0 without MPI or before mpiInit().
int mpiRank();
/// @brief Starts MPI when the process was launched by mpirun (no-op otherwise, or without
/// MPI in the build); mpiFinalize() ends it. Returns this process's rank (0 without MPI).
int mpiInit(int* argc, char*** argv);
void mpiFinalize();

}  // namespace vdbrecon
