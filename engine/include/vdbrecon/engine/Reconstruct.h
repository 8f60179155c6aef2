#pragma once
/// @file Reconstruct.h
/// @brief Points to surface: orient normals, splat a narrow-band level set, extract a mesh.
/// reconstructToFiles() is the one entry point for files (it tiles large inputs itself);
/// ReconstructVolume.h gives the level set of a cloud in memory to library users.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "vdbrecon/engine/PointCloud.h"
#include "vdbrecon/engine/PointReader.h"
#include "vdbrecon/engine/Report.h"
#include "vdbrecon/engine/Segment.h"
#include "vdbrecon/mesh/Simplify.h"
#include "vdbrecon/mesh/TriangleMesh.h"
#include "vdbrecon/mesh/VertexPlacement.h"
#include "vdbrecon/volume/VdbOptions.h"

namespace vdbrecon {

/// How normals are made to point out of the surface. Points without normals in the file get
/// PCA normals (estimateNormals) first.
enum class Orientation {
    Auto,    ///< the file's normals as they are; else estimated, toward the sensor when
             ///< one is known (a PCD VIEWPOINT), else by propagation
    Keep,    ///< the file's normals as they are (the file must have them)
    Sensor,  ///< flip each normal to face the sensor (ReconstructSettings::sensor, else the file's)
    Up,      ///< flip each normal to have a non-negative z (terrain, roofs seen from above)
    Propagate,  ///< consistent signs over the neighbour graph (propagateOrientation)
};

/// How points become a level set.
enum class SplatMethod {
    Oriented,  ///< weighted tangent planes of oriented points (splatPoints): one wall per sheet
    Spheres,   ///< union of spheres (OpenVDB's particlesToSdf): no normals, two walls per sheet
};

struct ReconstructSettings {
    double voxelSize = 0.0;        ///< world units; 0 derives it with estimateSpacing()
    double bandVoxels = 3.0;       ///< narrow-band half-width W, voxels
    double radiusVoxels = 0.0;     ///< splat support radius, voxels; 0: W + 1.5 (spheres: 1.5)
    double fillHolesVoxels = 0.0;  ///< close holes up to this size, voxels (SplatSettings)
    double coreVoxels = 2.0;       ///< splat core radius, voxels; 0: none (SplatSettings)
    /// How far the splat's support and band may stretch where samples are sparse or noisy, as
    /// a multiple (SplatSettings::sparseStretch; 1: not at all).
    double stretch = 2.25;
    int neighbours = 16;  ///< k for normal estimation, when the file has no normals
    /// Clean-up, off by default: statistical outlier removal (points whose mean distance to
    /// their `neighbours` nearest is over the cloud's mean by more than this many standard
    /// deviations; 0: off), then down-sampling to one point per cell of this size (world
    /// units; 0: off). Both run before orientation.
    double outlierStd = 0.0;
    double downsampleCellSize = 0.0;
    SplatMethod method = SplatMethod::Oriented;
    int smoothSteps = 0;  ///< mean-curvature smoothing steps on the level set
    /// Marching cubes' vertices: Fitted centres the facets on the curved surface the points
    /// sample (VertexPlacement); Linear is the classic interpolation.
    VertexPlacement vertices = VertexPlacement::Fitted;
    /// How marching cubes meshes ambiguous cubes (MeshTopology).
    MeshTopology topology = MeshTopology::Exact;
    /// Close the mesh's small gaps (closeGaps(), GapClosing.h): components of 16 triangles or
    /// fewer go, and holes whose rim is at most 2 pi R long (R: the splat's support radius)
    /// are filled. False: the mesh is marching cubes' as it is.
    bool closeGaps = true;
    /// Simplify the mesh after gap closing (Simplify.h), each segment's on its own; none by
    /// default. A merged tiled run holds the merged mesh to simplify it, to the untiled run's
    /// result; with TileSettings::splitTiles each tile's mesh is simplified on its own, its
    /// cut kept.
    SimplifyRequest simplify;
    Orientation orientation = Orientation::Auto;
    std::optional<Vec3d> sensor;  ///< world coordinates, for Orientation::Sensor
    int threads = 0;              ///< 0: every core; results are identical for any count
    ReadOptions read;
    /// Reconstruct each planar cluster (segmentPlanes) and the unclustered rest separately:
    /// one grid and one mesh part per cluster (oriented method only).
    bool segment = false;
    SegmentSettings segmentation;  ///< for segment and segmentToFiles()
};

/// @brief The clean-up of settings (outlierStd, downsampleCellSize) on @p cloud; adds stage
/// "cleanup" and counts "outliers_removed", "downsampled_away" when they run.
/// @throw InputError when every point is removed.
void cleanCloud(PointCloud& cloud, const ReconstructSettings& settings, Report& report);

/// @brief Gives @p cloud oriented unit normals per settings.orientation: PCA normals first
/// when it has none (Orientation::Keep then throws). Adds stages "normals", "propagate" and
/// counts "normals_degenerate", "normals_flipped" to @p report as they happen.
/// Estimated normals' wider neighbourhoods (NormalSettings::wideRadius) reach 8 voxels of
/// @p voxelSize (0: of the cloud's mean spacing).
/// @throw InputError when the normals cannot be had (keep without normals, sensor unknown).
void orientCloud(PointCloud& cloud, const ReconstructSettings& settings, Report& report,
                 double voxelSize = 0.0);

/// @brief Mean point spacing of a surface sample: sqrt(A / N), with the sampled area A
/// estimated by the cells of size diagonal / 256 that hold points. Deterministic.
/// @return 0 for fewer than two points or a zero-size cloud.
double estimateSpacing(const PointCloud& cloud);

/// Files that reconstructToFiles() writes; an empty path is not written.
struct ReconstructOutputs {
    std::filesystem::path mesh;  ///< .ply, .obj or .stl
    std::filesystem::path vdb;   ///< the level set, grid "surface" (or the segments' grids)
    /// .vdb storage: compression (Blosc by default) and half floats.
    VdbCompression vdbCompression = VdbCompression::Blosc;
    bool vdbHalf = false;
    /// Write the grids at the local origin, with the georeferenced offset as metadata
    /// "world_offset", instead of carrying it in the world transform.
    bool vdbLocal = false;
    std::filesystem::path preview;  ///< .png/.exr picture of the mesh (writePreview); empty: none
    /// Write the outputs even when the surface is empty (no triangles; with no mesh asked
    /// for, no active voxel). Otherwise an untiled run throws EmptyResultError and writes
    /// nothing.
    bool allowEmpty = false;
};

/// Where a tiled run stands, for progress displays.
struct TileProgress {
    std::string stage;                  ///< "scan", "bucket", "tiles", "merge"
    std::uint64_t done = 0, total = 0;  ///< bucket: points read and declared (0: unknown);
                                        ///< tiles, merge: tiles done and in all
    std::uint64_t points = 0;           ///< points processed so far in this stage
    double seconds = 0.0;               ///< since the stage began
};

/// How reconstructToFiles() cuts an input into tiles (Tiles.h) and runs them.
struct TileSettings {
    /// Tile side, world units. 0: none unless the input would need more than memoryLimit,
    /// then chosen so each tile needs about half of it.
    double tileSize = 0.0;
    /// Bytes the run may use; 0: half of the machine's physical memory.
    std::uint64_t memoryLimit = 0;
    /// Work folder; empty: "<mesh output>.tiles" (with MPI, on a file system every rank sees).
    std::filesystem::path workDir;
    /// Continue an interrupted run from its work folder: pass 1 and finished tiles are kept
    /// when the input and the settings are unchanged (otherwise the run starts over).
    bool resume = false;
    /// Write one mesh per tile into "<stem>_tiles/" beside the mesh output, with
    /// "manifest.json" (tile boxes, counts, files), instead of one merged mesh.
    bool splitTiles = false;
    /// Stop after this many tiles have been made in this run (0: no limit); the work folder
    /// is kept for resume. For batch systems with time limits.
    std::uint64_t maxTiles = 0;
    /// Called now and then (after every tile at least), by the process that reports; may be
    /// empty.
    std::function<void(const TileProgress&)> progress;
};

/// How a reconstructToFiles() run ended.
struct ReconstructRun {
    /// False when a tiled run stopped at TileSettings::maxTiles: the outputs are not written
    /// yet, and a run with TileSettings::resume finishes them.
    bool complete = true;
    double tileSize = 0.0;  ///< the tiles' side; 0 for an untiled run
    /// Whether this process reports the run: false on MPI ranks other than 0, whose report
    /// holds nothing to show (rank 0 writes the outputs and has the report).
    bool reports = true;
};

/// @brief Reads @p input, orients, splats and meshes it, and writes @p outputs (each file
/// atomically): the one entry point for files. It runs untiled, or in tiles
/// (reconstructTiles(), Tiles.h) when @p tiles asks for them or the input would need more
/// than their memory limit (chooseTileGrid()); under an MPI launcher the tiles spread over
/// the ranks. Tiled runs write no preview.
///
/// Grids get metadata "creator", "source_file", "voxel_size", "band_width_voxels" (and
/// "world_offset" with vdbLocal). Untiled, a .ply mesh (without segments) is written while it
/// is extracted, never held whole, and its preview is ray-cast from the level set
/// (renderLevelSets) instead of rasterized from the mesh; other formats are written from the
/// whole mesh. Adds stages "read", "orient", "splat", "extract", "preview" (for the
/// ray-cast preview), "write", the counts "points", "active_voxels", "leaf_nodes",
/// "vertices", "triangles" and the values "voxel_size", "band_voxels" to @p report (tiled
/// runs: see reconstructTiles()).
/// @throw InputError for unreadable or unusable input (no points, no normals, no sensor for
/// sensor orientation, a bad output extension, tile settings without tiles); IoError when a
/// file cannot be read or written.
ReconstructRun reconstructToFiles(const std::filesystem::path& input,
                                  const ReconstructSettings& settings,
                                  const ReconstructOutputs& outputs, Report& report,
                                  const TileSettings& tiles = {});

/// Files that segmentToFiles() writes.
struct SegmentOutputs {
    std::filesystem::path points;  ///< .ply: the points with their cluster id
    std::filesystem::path
        polygons;           ///< .ply/.obj/.stl: each cluster's planar polygons; empty: none
    double cellSize = 0.0;  ///< polygon raster cell, world units; 0: 2 x the point spacing
};

/// @brief Reads @p input, orients its normals (settings.orientation), segments it into planar
/// clusters (settings.segmentation), outlines each cluster (outlinePlanarPoints) and writes
/// the points, a binary PLY in file order with their normals and an int `segment` property
/// (cluster id, -1 for none), and optionally the clusters' polygons as one mesh with a segment
/// id per triangle. The report gets stages "read", "orient", "segment", "polygons", "write",
/// counts "clusters", "unclustered", values "spacing", "distance", "tolerance",
/// "angle_degrees", "polygon_cell" and a section "clusters": id, plane normal and offset,
/// centroid, points, RMS distance, polygon area (world units), and with a polygons file the
/// rings themselves (world coordinates).
/// @throw InputError, IoError as reconstructToFiles().
void segmentToFiles(const std::filesystem::path& input, const ReconstructSettings& settings,
                    const SegmentOutputs& outputs, Report& report);

/// Which hull hullToFiles() makes.
enum class HullKind {
    Convex,   ///< the 3D convex hull of the points (convexHull)
    Concave,  ///< the planar outline of each planar cluster (segmentPlanes, outlinePlanarPoints)
};

/// @brief Reads @p input and writes its hull to @p output (.ply/.obj/.stl). Convex: counts
/// "hull_vertices", "triangles", values "volume", "area". Concave: the segmentation's report
/// (as segmentToFiles) and the outlines as one mesh with a segment id per triangle; a planar
/// input is one cluster.
/// @throw InputError for flat input to the convex hull, no planar cluster for the concave one;
/// IoError as reconstructToFiles().
void hullToFiles(const std::filesystem::path& input, const ReconstructSettings& settings,
                 HullKind kind, const std::filesystem::path& output, double cellSize,
                 Report& report);

}  // namespace vdbrecon
