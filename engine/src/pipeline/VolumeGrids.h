#pragma once
// Private: meshing grids already read, for callers that have looked at them first (render),
// and writing a reconstruction's grids (untiled and tiled runs).

#include <filesystem>

#include <openvdb/openvdb.h>

#include "vdbrecon/engine/Reconstruct.h"
#include "vdbrecon/engine/VolumeMeshing.h"

namespace vdbrecon {

/// As meshVolumeFile() on grids read from @p source (named in messages and the report),
/// without the "read_vdb" stage.
TriangleMesh meshVolumeGrids(const openvdb::GridPtrVec& grids, const std::filesystem::path& source,
                             const VolumeMeshSettings& settings, Report& report,
                             PlyMeshFile* file = nullptr);

/// Writes @p grids to @p path with the run's metadata ("creator", "source_file",
/// "voxel_size", "band_width_voxels"; "world_offset" with outputs.vdbLocal) and storage
/// (outputs.vdbCompression, vdbHalf).
void writeReconstructionVdb(const std::vector<openvdb::FloatGrid::Ptr>& grids,
                            const std::filesystem::path& input, double voxelSize,
                            const ReconstructSettings& settings, const ReconstructOutputs& outputs,
                            const std::filesystem::path& path);

/// The preview of a reconstruction whose mesh is not held (it went straight to its file):
/// @p grids ray-cast as writePreview() frames and colours a mesh (800 x 600, iso view,
/// segment colours for several grids, else normals), the camera fitted to the grids' active
/// voxels. Writes nothing for grids without active voxels.
void writeLevelSetPreview(const std::vector<openvdb::FloatGrid::Ptr>& grids,
                          const std::filesystem::path& output);

}  // namespace vdbrecon
