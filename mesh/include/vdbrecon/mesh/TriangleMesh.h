#pragma once
/// @file TriangleMesh.h
/// @brief Indexed triangle mesh in a local frame with a double-precision origin.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "vdbrecon/base/Memory.h"
#include "vdbrecon/base/Types.h"

namespace vdbrecon {

/// @brief Indexed triangles. World position of vertex i is origin + positions[i]; keeping the
/// georeferenced offset in double and the vertices in float costs 12 bytes per vertex, and
/// within kFloatSafeMagnitude (8,192 units) of the origin a vertex lies within 0.49 mm of
/// its double position (LocalFrame.h).
///
/// Invariants (checked by consistent()): normals is empty or has one entry per vertex;
/// segments is empty or has one entry per triangle; every index is < positions.size().
/// Triangles are counter-clockwise seen from the side their normals point to. The arrays are
/// Buffers: resize() leaves new elements uninitialized, for writers that fill them in full.
struct TriangleMesh {
    Vec3d origin{0.0, 0.0, 0.0};
    Buffer<Vec3f> positions;
    Buffer<Vec3f> normals;
    Buffer<std::array<std::uint32_t, 3>> triangles;
    Buffer<std::int32_t> segments;

    std::size_t vertexCount() const { return positions.size(); }
    std::size_t triangleCount() const { return triangles.size(); }

    Vec3d world(std::size_t vertex) const {
        const Vec3f& p = positions[vertex];
        return {origin[0] + p[0], origin[1] + p[1], origin[2] + p[2]};
    }

    /// @brief Whether the invariants above hold.
    bool consistent() const;

    /// @brief World-space bounds of the vertices (empty box for an empty mesh).
    BBoxd bounds() const;

    /// @brief Appends @p part (re-expressed in this mesh's frame), giving each of its
    /// triangles segment id @p segment. An empty mesh takes @p part's origin. Normals are
    /// kept only when both meshes have them (or this one is empty).
    void append(const TriangleMesh& part, std::int32_t segment);
};

/// @brief Receives a mesh part by part while it is made, for meshes that need not be held
/// whole (extractSurface() with a sink, PlyMeshFile).
///
/// begin() comes first, once; then write() for parts that together hold every vertex and
/// triangle exactly once. Parts may come in any order and from several threads at once, so
/// write() must be safe to call concurrently for disjoint ranges.
class MeshSink {
public:
    virtual ~MeshSink() = default;

    /// @brief The mesh's frame and size: vertex i is at origin + positions[i].
    virtual void begin(const Vec3d& origin, std::uint64_t vertexCount,
                       std::uint64_t triangleCount) = 0;

    /// @brief Vertices [firstVertex, firstVertex + positions.size()), with one normal each
    /// (normals.size() == positions.size()), and triangles [firstTriangle, firstTriangle +
    /// triangles.size()); triangle indices number the whole mesh's vertices.
    virtual void write(std::uint64_t firstVertex, std::span<const Vec3f> positions,
                       std::span<const Vec3f> normals, std::uint64_t firstTriangle,
                       std::span<const std::array<std::uint32_t, 3>> triangles) = 0;
};

/// A vertex of a box's mesh that lies on the box's boundary: the mesh of the adjacent box
/// (extracted from the same values) has the same vertex, with the same edge.
struct BorderVertex {
    std::uint32_t vertex = 0;             ///< index in the box's mesh
    std::array<std::int32_t, 3> lower{};  ///< index-space lower end of the vertex's cube edge
    std::uint8_t axis = 0;                ///< the edge's direction: 0 x, 1 y, 2 z
};

}  // namespace vdbrecon
