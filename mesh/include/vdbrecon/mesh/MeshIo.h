#pragma once
/// @file MeshIo.h
/// @brief Reading and writing triangle meshes: PLY (binary), OBJ and STL (binary).
///
/// Writers never leave a partial file: they write a temporary file beside the target and
/// rename it when complete. Precision: PLY and OBJ keep world coordinates exactly (PLY uses
/// double vertices whenever the mesh has a non-zero origin); STL can only hold float32 world
/// coordinates, which is ~0.5 m at 5e6: use PLY or OBJ for georeferenced output.

#include <filesystem>

#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

enum class MeshFormat { Ply, Obj, Stl };

/// @brief Format named by the extension of @p path (.ply, .obj, .stl; any case).
/// @throw InputError for any other extension.
MeshFormat meshFormatFromPath(const std::filesystem::path& path);

/// @brief Writes @p mesh to @p path in the format its extension names.
///
/// PLY: binary little-endian, float or double `x y z`, `nx ny nz` when the mesh has normals,
/// faces as `vertex_indices` and, when the mesh has segments, an int `segment` per face.
/// OBJ: `v`, `vn`, `f v//vn`, a `g segment_NNNN` (or `g residual` for -1) group per segment.
/// STL: binary, facet normals from the vertex order.
/// @throw InputError for an unknown extension or an inconsistent mesh.
/// @throw IoError when the file cannot be written.
void writeMesh(const TriangleMesh& mesh, const std::filesystem::path& path);

/// @brief Reads a PLY (any encoding), OBJ or STL (binary or ASCII) mesh. Polygons are
/// fan-triangulated; STL's unshared corners are welded where positions are bit-identical.
/// The mesh's origin follows chooseOrigin() on its first vertex.
/// @throw InputError for malformed content (naming the line or byte offset).
/// @throw IoError when the file cannot be opened.
TriangleMesh readMesh(const std::filesystem::path& path);

}  // namespace vdbrecon
