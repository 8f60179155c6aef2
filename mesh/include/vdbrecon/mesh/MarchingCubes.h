#pragma once
/// @file MarchingCubes.h
/// @brief Marching cubes (Lorensen and Cline 1987) over the active leaf nodes of an OpenVDB
/// grid, in parallel, producing an indexed, welded mesh with gradient normals.
///
/// Method. Each active leaf (8^3 voxels) is a unit of work. A cube belongs to the leaf that
/// holds its minimum corner; a cube with an inactive corner (outside the narrow band) produces
/// nothing. A vertex lies on a cube edge and belongs to the leaf holding the edge's lower end,
/// which creates it exactly once; cubes in other leaves refer to it by index. Two passes over
/// the leaves, count then fill, with an exclusive scan in between, write every vertex and
/// triangle to a position fixed in advance: no locks, no shared appends, and the output is
/// byte-identical for any number of threads.
///
/// Geometry. Vertices interpolate the isovalue crossing linearly along their edge. Normals
/// are central-difference gradients at the edge's two corners (one-sided where a neighbour is
/// inactive), interpolated to the crossing, mapped to world space and normalized; they point
/// toward increasing values (outward for a level set), and triangle winding agrees.

#include "vdbrecon/mesh/TriangleMesh.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

struct MarchingCubesSettings {
    /// Surface value; for a signed-distance level set 0, for a fog volume e.g. 0.5.
    double isovalue = 0.0;
    /// Run in parallel in the calling thread's task arena (the caller sizes it); false runs
    /// the same passes serially.
    bool threaded = true;
};

/// @brief Extracts the isosurface of @p grid at settings.isovalue. Works on level sets and
/// fog volumes alike. In a level set (grid class `level set`) an inactive voxel is outside the
/// band and a cube touching it produces nothing; in other grids inactive voxels hold the
/// background value and count as samples. Grids with active tiles, and grids that are not
/// level sets, are processed on a voxelized (and, for the latter, one-voxel dilated) copy. The mesh is in world space
/// (its origin chosen by chooseOrigin() from the first leaf), with one normal per vertex.
/// @throw ResourceError when the mesh would exceed 2^32 vertices.
TriangleMesh extractSurface(const openvdb::FloatGrid& grid, const MarchingCubesSettings& settings = {});
TriangleMesh extractSurface(const openvdb::DoubleGrid& grid, const MarchingCubesSettings& settings = {});

}  // namespace vdbrecon
