#pragma once
/// @file MarchingCubes.h
/// @brief Marching cubes (Lorensen and Cline 1987) over the active leaf nodes of an OpenVDB
/// grid, in parallel, producing an indexed, welded mesh with gradient normals.
///
/// Method. Each active leaf (8^3 voxels) is a unit of work. A cube belongs to the leaf that
/// holds its minimum corner; a cube with an inactive corner (outside the narrow band) produces
/// nothing. A vertex lies on a cube edge and belongs to the leaf holding the edge's lower end,
/// which creates it exactly once; cubes in other leaves refer to it by index. By default a
/// cube whose corner signs leave its surface ambiguous is meshed as the trilinear interpolant
/// of its values is (MeshTopology::Exact, MarchingCubesTable.h), with up to three vertices
/// inside it where that surface needs them; these belong to the cube's leaf and follow its
/// edge vertices. Two passes over
/// the leaves, count then fill, with an exclusive scan in between, write every vertex and
/// triangle to a position fixed in advance: no locks, no shared appends, and the output is
/// byte-identical for any number of threads.
///
/// Geometry. Vertices interpolate the isovalue crossing linearly along their edge, or, on
/// request, sit where a cubic along the edge crosses it, moved off the level set to centre the
/// facets on a curved surface (VertexPlacement). Where a sample equals the isovalue, or
/// nearly (quantized and half-float grids, exact distances at lattice points), the crossings
/// of the edges meeting at that corner all lie on it: coincident vertices, and zero-area
/// triangles between them. So a crossing closer than kCornerGap of its edge to a corner that
/// the surface crosses at least one other edge of is put kCornerGap from it. A crossing that
/// is the corner's only one stays, so a plane through lattice points keeps its vertices on
/// it. The rule moves a vertex by at most kCornerGap voxels and leaves the triangles as they
/// are: meshes stay closed, manifold and oriented. Its limit: the vertices' float positions
/// resolve the gap within about 2^16 voxels of the mesh's origin. Normals
/// are central-difference gradients at the edge's two corners (one-sided where a neighbour is
/// inactive), interpolated to the crossing, mapped to world space and normalized; they point
/// toward increasing values (outward for a level set), and triangle winding agrees.

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "vdbrecon/mesh/TriangleMesh.h"
#include "vdbrecon/mesh/VertexPlacement.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

/// How close (a fraction of the edge) a vertex may come to either end of its edge.
inline constexpr double kCornerGap = 1.0 / 256;

struct MarchingCubesSettings {
    /// Surface value; for a signed-distance level set 0, for a fog volume e.g. 0.5.
    double isovalue = 0.0;
    /// Run in parallel in the calling thread's task arena (the caller sizes it); false runs
    /// the same passes serially.
    bool threaded = true;
    /// World point the mesh's vertices are stored relative to (TriangleMesh::origin). Empty:
    /// chooseOrigin() of the first leaf. Meshes that are to be joined vertex for vertex give
    /// them all the same origin, so equal vertices have equal floats.
    std::optional<Vec3d> origin;
    VertexPlacement vertices = VertexPlacement::Linear;
    MeshTopology topology = MeshTopology::Exact;
};

/// @brief Extracts the isosurface of @p grid at settings.isovalue. Works on level sets and
/// fog volumes alike. In a level set (grid class `level set`) an inactive voxel is outside the
/// band and a cube touching it produces nothing; in other grids inactive voxels hold the
/// background value and count as samples. Grids with active tiles, and grids that are not
/// level sets, are processed on a voxelized (and, for the latter, one-voxel dilated) copy. The mesh
/// is in world space (its origin chosen by chooseOrigin() from the first leaf), with one normal per
/// vertex.
/// @throw ResourceError when the mesh would exceed 2^32 vertices.
TriangleMesh extractSurface(const openvdb::FloatGrid& grid,
                            const MarchingCubesSettings& settings = {});
TriangleMesh extractSurface(const openvdb::DoubleGrid& grid,
                            const MarchingCubesSettings& settings = {});

/// @brief extractSurface() of a float grid into @p mesh, which it replaces (segments left
/// empty) while keeping its arrays' storage. Repeated extractions into one mesh thus write
/// into memory they have touched before, where a new mesh's arrays are fresh pages that the
/// system must fault in and clear: for large meshes that is a good part of the time.
/// @throw ResourceError as extractSurface(), leaving @p mesh empty.
void extractSurface(const openvdb::FloatGrid& grid, TriangleMesh& mesh,
                    const MarchingCubesSettings& settings = {});

/// @brief extractSurface() of a float grid into @p sink instead of a mesh: the same vertices,
/// normals and triangles at the same indices, handed over in parts as they are made (from
/// the worker threads when settings.threaded), so that the whole mesh is never held. The
/// sink's begin() comes after the count pass, before any part.
/// @throw ResourceError as extractSurface(); whatever the sink throws.
void extractSurface(const openvdb::FloatGrid& grid, MeshSink& sink,
                    const MarchingCubesSettings& settings = {});

/// The part of a surface that a box of cubes makes, with the vertices it shares with its
/// neighbours.
struct BoxMesh {
    TriangleMesh mesh;
    std::vector<BorderVertex> border;  ///< in vertex order
};

/// @brief Marching cubes on the cubes of a level set whose minimum corners lie in @p cubes
/// (index space, inclusive; leaf aligned: min and max + 1 multiples of 8). Boxes that
/// partition the index space give meshes that join without cracks or repeated triangles:
/// every triangle comes from exactly one box, and a vertex on an edge that boxes share is
/// made by each of them identically (same values, same settings.origin) and listed in
/// border with its edge. The grid must hold the values of the box's leaves and of one leaf
/// around them; leaves beyond are ignored.
/// @throw InputError when @p cubes is not leaf aligned or the grid is not a level set
/// without active tiles; ResourceError as extractSurface().
BoxMesh extractSurfaceInBox(const openvdb::FloatGrid& grid, const openvdb::CoordBBox& cubes,
                            const MarchingCubesSettings& settings = {});

}  // namespace vdbrecon
