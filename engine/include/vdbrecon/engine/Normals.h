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

/// @brief Makes the normals' signs consistent by propagation over the k-nearest-neighbour
/// graph (Hoppe et al. 1992): a minimum spanning tree by Prim's algorithm with edge cost
/// 1 - |n_i . n_j|, so the orientation travels first across flat, well-agreeing regions;
/// each point takes the sign that agrees with its tree parent. Each connected part of the
/// graph starts from its highest point, whose normal is turned up (+z): closed objects end up
/// pointing outward and scenes toward open air. Zero normals are skipped.
/// Limits: surfaces that touch tangentially (a ball resting on the ground) or sheets closer
/// than the neighbourhood's size (both sides of a thin wall) look like one surface to the
/// graph, and one of them may come out inverted.
/// Deterministic; the neighbour queries run in parallel, the tree serially.
/// Memory: about 8 k + 9 bytes per point beyond the cloud (neighbour lists both ways), plus the
/// tree's frontier.
/// @return the number of normals flipped.
std::size_t propagateOrientation(PointCloud& cloud, const NormalSettings& settings = {});

}  // namespace vdbrecon
