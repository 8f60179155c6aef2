#pragma once
/// @file VolumeMeshing.h
/// @brief `vdbrecon mesh`: meshes the scalar grids of a `.vdb` file made by any tool.

#include <filesystem>
#include <string>

#include "vdbrecon/engine/Report.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/mesh/Simplify.h"
#include "vdbrecon/mesh/TriangleMesh.h"
#include "vdbrecon/mesh/VertexPlacement.h"

namespace vdbrecon {

struct VolumeMeshSettings {
    /// Grid to mesh. Empty: the file's only scalar grid, else the one named "surface", else
    /// the first float or double grid.
    std::string gridName;
    /// Mesh every float and double grid; triangles carry the grid's position in the file
    /// (counting scalar grids only) as their segment id.
    bool allGrids = false;
    /// Surface value; 0 for level sets, e.g. 0.5 for fog volumes.
    double isovalue = 0.0;
    /// Linear, as marching cubes is usually run; Fitted (level sets only) follows a curved
    /// distance more closely, see VertexPlacement.
    VertexPlacement vertices = VertexPlacement::Linear;
    /// How ambiguous cubes are meshed: as the samples' trilinear interpolant (Exact) or by
    /// the labels alone (Fast), see MeshTopology.
    MeshTopology topology = MeshTopology::Exact;
    /// Worker threads; 0 uses every core. The mesh is identical for any count.
    int threads = 0;
    /// Simplify the mesh (Simplify.h), each grid's part on its own; an error in voxels needs
    /// the grids to share one voxel size.
    SimplifyRequest simplify;
};

/// @brief Reads @p path and extracts the chosen grids' isosurfaces.
///
/// With @p file (one grid: not allGrids), the mesh goes to the file while marching cubes
/// makes it, and the returned mesh is empty: the mesh is never held, and the file's bytes are
/// those writeMesh() gives. The caller commits the file.
/// Adds stages "read_vdb", "extract" and (with settings.simplify) "simplify", counts "grids",
/// "active_voxels", "leaf_nodes", "vertices", "triangles", the value "active_voxels_per_second" and
/// the text "grids" (names, comma separated) to @p report; with settings.simplify, the count
/// "triangles_before_simplify" and the value "simplify_error" (world units) too.
/// @throw IoError when the file cannot be opened; InputError when it is not a VDB file, the
/// named grid is missing (the message lists the grids there are), or no scalar grid exists.
TriangleMesh meshVolumeFile(const std::filesystem::path& path, const VolumeMeshSettings& settings,
                            Report& report, PlyMeshFile* file = nullptr);

}  // namespace vdbrecon
