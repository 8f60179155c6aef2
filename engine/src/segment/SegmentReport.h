#pragma once
// Private: how a segmentation is recorded in a run's report (segmentToFiles and a segmented
// reconstruction share it).

#include <vector>

#include "vdbrecon/engine/PointCloud.h"
#include "vdbrecon/engine/Report.h"
#include "vdbrecon/engine/Segment.h"
#include "vdbrecon/mesh/PlanarPolygon.h"

namespace vdbrecon {

/// The planar outline of each cluster (clusters[k] -> result[k]) at @p cellSize, in parallel.
std::vector<PlanarOutline> outlineClusters(const PointCloud& cloud, const Segmentation& seg,
                                           double cellSize);

/// Counts "clusters", "unclustered", "segment_rounds"; values "spacing", "distance",
/// "tolerance", "angle_degrees"; section "clusters" (id, normal, offset, centroid, points, rms,
/// and with outlines the area, and with @p polygons the rings in world coordinates).
void recordSegmentation(const Segmentation& seg, const SegmentSettings& settings, Report& report,
                        const std::vector<PlanarOutline>& outlines = {}, bool polygons = false);

}  // namespace vdbrecon
