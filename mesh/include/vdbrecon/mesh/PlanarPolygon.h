#pragma once
/// @file PlanarPolygon.h
/// @brief Planar points to compact polygons (the seed system's stage 2, point rasterization):
/// project onto the plane, rasterize an occupancy image, close small gaps and holes, trace
/// the outer boundaries and holes, simplify, triangulate.

#include <array>
#include <span>
#include <vector>

#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

using Point2 = std::array<double, 2>;

/// A polygon with holes in plane coordinates: outer ring counter-clockwise, holes clockwise,
/// no repeated closing vertex.
struct Polygon2 {
    std::vector<Point2> outer;
    std::vector<std::vector<Point2>> holes;
};

/// The plane's frame: world point origin + u * axisU + v * axisV for plane coordinates (u, v);
/// axisU x axisV = normal. axisU runs along the longer side of the points. smallest enclosing
/// rectangle, so that rectangular outlines align with the raster.
struct PlaneFrame {
    Vec3d origin{0, 0, 0};
    Vec3d axisU{1, 0, 0}, axisV{0, 1, 0}, normal{0, 0, 1};
    Vec3d world(const Point2& p) const {
        return {origin[0] + p[0] * axisU[0] + p[1] * axisV[0],
                origin[1] + p[0] * axisU[1] + p[1] * axisV[1],
                origin[2] + p[0] * axisU[2] + p[1] * axisV[2]};
    }
};

struct OutlineSettings {
    double cellSize = 0.0;  ///< raster cell, world units; must be > 0
    int closeCells = 1;     ///< morphological closing radius, cells: gaps up to twice this close
    double minHoleCells = 16.0;  ///< enclosed holes smaller than this many cells are filled
    double minPartCells = 4.0;   ///< occupied parts smaller than this many cells are dropped
    double tolerance = 0.0;      ///< simplification (Douglas-Peucker), world units; 0: one cell
};

struct PlanarOutline {
    PlaneFrame frame;
    std::vector<Polygon2> polygons;  ///< one per connected part of the occupancy
    double area = 0.0;               ///< of the polygons, holes taken out, world units^2
    /// The polygons triangulated (vertices on the plane, normals = the plane's), frame origin
    /// as the mesh's origin.
    TriangleMesh mesh;
};

/// @brief Outlines points lying on a plane.
///
/// Traced rings run along cell edges, up to a cell outside the data; after simplification
/// each edge is moved onto the data (its outermost point near the edge, away from the
/// corners) and the corners re-intersected, so that outlines and areas are not biased by
/// the cell size.
/// @param positions points relative to @p origin (world units), all near the plane
/// @param normal the plane's unit normal (the outline's front side)
/// @throw InputError when cellSize <= 0 or the raster would exceed 2^28 cells.
PlanarOutline outlinePlanarPoints(std::span<const Vec3f> positions, const Vec3d& origin,
                                  const Vec3d& normal, const OutlineSettings& settings);

/// @brief Triangulates a polygon with holes by ear clipping (holes bridged to the outer ring
/// first). Returns triangles as indices into the concatenation outer, holes[0], holes[1], ...
/// counter-clockwise. Degenerate input gives fewer triangles, never a crash.
std::vector<std::array<std::uint32_t, 3>> triangulatePolygon(const Polygon2& polygon);

/// @brief Signed area of a ring: positive counter-clockwise.
double signedArea(const std::vector<Point2>& ring);

}  // namespace vdbrecon
