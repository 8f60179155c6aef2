#pragma once
// Private: meshing grids already read, for callers that have looked at them first (render).

#include <filesystem>

#include <openvdb/openvdb.h>

#include "vdbrecon/engine/VolumeMeshing.h"

namespace vdbrecon {

/// As meshVolumeFile() on grids read from @p source (named in messages and the report),
/// without the "read_vdb" stage.
TriangleMesh meshVolumeGrids(const openvdb::GridPtrVec& grids, const std::filesystem::path& source,
                             const VolumeMeshSettings& settings, Report& report);

}  // namespace vdbrecon
