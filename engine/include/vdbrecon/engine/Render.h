#pragma once
/// @file Render.h
/// @brief Preview pictures: meshes rasterized and level sets ray-cast (OpenVDB's level-set
/// ray intersector) through the same perspective camera and shading, so that both views of
/// one surface agree (written by writeImage, Image.h).

#include <cstdint>
#include <filesystem>
#include <vector>

#include <openvdb/openvdb.h>

#include "vdbrecon/base/Image.h"
#include "vdbrecon/engine/RenderOptions.h"
#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

/// A pinhole camera in world coordinates (double: georeferenced scenes sit near 1e6).
struct Camera {
    Vec3d eye{0, 0, 5}, target{0, 0, 0}, up{0, 1, 0};
    double fovYDegrees = 40.0;  ///< vertical field of view
    int width = 800, height = 600;
};

/// @brief A camera that frames @p bounds from @p view (iso: from the south-east, above;
/// top: straight down with north up; front: from the south; side: from the east) at the
/// given size, the whole box in view.
Camera fitCamera(const BBoxd& bounds, View view, int width, int height);

/// @brief Rasterizes @p mesh (z-buffered, vertex normals interpolated where present, else
/// face normals), shaded with a key light from over the camera's left shoulder plus
/// ambient. Pixel centres are sampled; parallel over triangles' rows, deterministic.
Image renderMesh(const TriangleMesh& mesh, const Camera& camera, ColorMode color,
                 const BBoxd& colorBounds);

/// @brief Ray-casts the zero crossings of level-set grids (each grid's index is its segment
/// id for ColorMode::Segment, or its "segment_id" metadata when it has one): one ray per
/// pixel centre, nearest hit over the grids. Parallel over rows.
/// @throw InputError for a grid that is not a uniform-voxel level set.
Image renderLevelSets(const std::vector<openvdb::FloatGrid::ConstPtr>& grids, const Camera& camera,
                      ColorMode color, const BBoxd& colorBounds);

}  // namespace vdbrecon
