#pragma once
/// @file Normals.h
/// @brief Normal estimation by principal component analysis of the k nearest neighbours
/// (Hoppe et al. 1992): the normal is the eigenvector of the neighbourhood's covariance with
/// the smallest eigenvalue.

#include <cstddef>

#include "vdbrecon/engine/PointCloud.h"

namespace vdbrecon {

struct NormalSettings {
    int neighbours = 16;  ///< k, including the point itself; must be >= 3
    bool threaded = true; ///< in the caller's task arena; results are identical either way
};

/// @brief Replaces @p cloud's normals with unit PCA normals, unoriented (their sign is
/// arbitrary until an orientation step fixes it). A neighbourhood with fewer than three
/// points, or one whose points are (nearly) collinear — second eigenvalue below 1e-6 of the
/// largest — has no plane: its point gets a zero normal and is counted.
/// Cost: a k-d tree (nanoflann) over the points, then one k-nearest query per point.
/// @return the number of points left with a zero (degenerate) normal.
std::size_t estimateNormals(PointCloud& cloud, const NormalSettings& settings = {});

}  // namespace vdbrecon
