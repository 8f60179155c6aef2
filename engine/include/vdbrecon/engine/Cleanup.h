#pragma once
/// @file Cleanup.h
/// @brief Optional clean-up before reconstruction: statistical outlier removal and voxel
/// down-sampling. Both keep the surviving points' attributes as they are, in cloud order.

#include <cstddef>

#include "vdbrecon/engine/PointCloud.h"

namespace vdbrecon {

/// @brief Removes points whose mean distance to their k nearest neighbours exceeds the mean
/// of that figure over the cloud by more than @p stdRatio standard deviations (the classic
/// statistical outlier filter). Deterministic; the neighbour queries run in parallel.
/// @return the number of points removed.
/// @throw InputError when k < 2 or stdRatio <= 0.
std::size_t removeStatisticalOutliers(PointCloud& cloud, int k, double stdRatio);

/// @brief Keeps one point per cubic cell of size @p voxel (cells aligned with the cloud's
/// local origin): the point nearest to the cell's centroid (ties: the first), so every kept
/// point is a measured one with its own attributes.
/// @return the number of points removed.
/// @throw InputError when voxel <= 0.
std::size_t voxelDownsample(PointCloud& cloud, double voxel);

}  // namespace vdbrecon
