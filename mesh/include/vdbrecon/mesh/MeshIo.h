#pragma once
/// @file MeshIo.h
/// @brief Reading and writing triangle meshes: PLY (binary), OBJ and STL (binary).
///
/// Writers never leave a partial file: they write a temporary file beside the target and
/// rename it when complete. Precision: PLY and OBJ keep world coordinates exactly (PLY uses
/// double vertices whenever the mesh has a non-zero origin); STL can only hold float32 world
/// coordinates, which is ~0.5 m at 5e6: use PLY or OBJ for georeferenced output.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>

#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

class InputFile;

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

/// @brief As readMesh(path), from an open file or bytes in memory; the format is the one the
/// extension of @p input's name gives.
TriangleMesh readMesh(InputFile& input);

/// @brief Writes one mesh part by part, for meshes too large to hold: memory does not grow
/// with the mesh. Formats as writeMesh() (without segments; OBJ puts each `vn` after its
/// `v`). The file appears only on commit(); PLY keeps two side files beside it until then.
/// Destroying the writer before commit() leaves no file.
class MeshStreamWriter {
public:
    /// @param origin the world point every part's vertices are relative to
    /// @param normals whether vertices carry normals (then every part must have them)
    /// @param vertexCount the mesh's vertices, when known in advance: PLY then writes its faces
    /// in place as well, instead of copying them from a side file at commit()
    /// @throw InputError for an unknown extension; IoError when the folder is not writable.
    MeshStreamWriter(const std::filesystem::path& path, const Vec3d& origin, bool normals,
                     std::optional<std::uint64_t> vertexCount = std::nullopt);
    ~MeshStreamWriter();
    MeshStreamWriter(const MeshStreamWriter&) = delete;
    MeshStreamWriter& operator=(const MeshStreamWriter&) = delete;

    /// @brief Appends @p part, whose origin must be the stream's. @p index gives each of its
    /// vertices a number in the whole mesh: vertexCount() (then vertexCount() + 1, ...) for a
    /// vertex written now, a smaller one for a vertex an earlier part wrote. Its triangles
    /// are written with those numbers.
    /// @throw InputError when the part or the numbering breaks these rules; ResourceError
    /// past a format's limits (2^31 vertices in PLY, 2^32 triangles in STL).
    void append(const TriangleMesh& part, std::span<const std::uint64_t> index);

    std::uint64_t vertexCount() const;
    std::uint64_t triangleCount() const;

    /// @brief Completes the file and renames it into place.
    /// @throw IoError when a write failed; InputError when vertexCount was announced and
    /// another number of vertices came.
    void commit();

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

/// @brief A binary PLY file for a mesh whose size is known before its parts are: it takes
/// the parts as a MeshSink (extractSurface() into a sink feeds one) and writes each straight
/// to its place in the file, from whichever thread hands it over. The file's bytes are those
/// writeMesh() writes for the same mesh with normals. It appears only on commit();
/// destroying the writer before then leaves no file.
class PlyMeshFile final : public MeshSink {
public:
    /// @throw InputError unless @p path ends in .ply; IoError when the folder is not writable.
    explicit PlyMeshFile(const std::filesystem::path& path);
    ~PlyMeshFile() override;
    PlyMeshFile(const PlyMeshFile&) = delete;
    PlyMeshFile& operator=(const PlyMeshFile&) = delete;

    /// @brief Writes the header. Must come once, before any write().
    /// @throw ResourceError past PLY's int indices (2^31 vertices); IoError when writing fails.
    void begin(const Vec3d& origin, std::uint64_t vertexCount,
               std::uint64_t triangleCount) override;
    /// @brief Writes a part at its place; safe to call from several threads at once.
    /// @throw InputError for a part outside the announced counts or without a normal per
    /// vertex; IoError when writing fails (disk full, for example).
    void write(std::uint64_t firstVertex, std::span<const Vec3f> positions,
               std::span<const Vec3f> normals, std::uint64_t firstTriangle,
               std::span<const std::array<std::uint32_t, 3>> triangles) override;

    /// Counts announced by begin() (0 before).
    std::uint64_t vertexCount() const;
    std::uint64_t triangleCount() const;

    /// @brief Closes the file and renames it into place. The parts written must cover the
    /// mesh; the writer does not check that they do.
    /// @throw InputError when begin() never came or commit() did; IoError when closing or
    /// renaming fails.
    void commit();

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

}  // namespace vdbrecon
