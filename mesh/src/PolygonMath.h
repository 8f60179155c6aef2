#pragma once
// Private: the planar-geometry primitive that polygon outlining and triangulation share.

#include "vdbrecon/mesh/PlanarPolygon.h"

namespace vdbrecon::detail {

/// Twice the signed area of triangle (o, a, b): positive when it turns counter-clockwise.
inline double cross(const Point2& o, const Point2& a, const Point2& b) {
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
}

}  // namespace vdbrecon::detail
