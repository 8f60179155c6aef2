#pragma once
// Private: how a segmentation is recorded in a run's report (segment and reconstruct
// --segment share it).

#include "vdbrecon/engine/Report.h"
#include "vdbrecon/engine/Segment.h"

namespace vdbrecon {

/// Counts "clusters", "unclustered", "segment_rounds"; values "spacing", "distance",
/// "tolerance", "angle_degrees"; section "clusters" (id, normal, offset, centroid, points, rms).
void recordSegmentation(const Segmentation& seg, const SegmentSettings& settings, Report& report);

}  // namespace vdbrecon
