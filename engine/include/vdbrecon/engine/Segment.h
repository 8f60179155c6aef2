#pragma once
/// @file Segment.h
/// @brief Planar segmentation of oriented points (the seed system's stage 1): cluster by
/// similar normals, split by spatial distance, fit planes, re-assign left-over points, repeat
/// on the remainder until no cluster is found. Outliers and curved areas stay unclustered.

#include <cstdint>
#include <vector>

#include "vdbrecon/engine/PointCloud.h"

namespace vdbrecon {

struct SegmentSettings {
    double angleDegrees =
        10.0;                ///< normals agree when within this angle (clustering, re-assignment)
    double distance = 0.0;   ///< spatial link, world units; 0: 3 x the point spacing
    double tolerance = 0.0;  ///< distance to a plane that counts as on it; 0: the spacing
    std::size_t minPoints = 100;  ///< smallest cluster
    int maxRounds = 8;            ///< rounds of steps 1-3 at most
    bool threaded = true;         ///< in the caller's task arena; results are identical either way
};

/// One planar cluster. Its plane is normal . x = offset for world points x.
struct PlaneCluster {
    std::int32_t id = 0;      ///< label of its points: 1, 2, ... (largest cluster first)
    Vec3d normal{0, 0, 1};    ///< unit, on the side the points' normals face
    double offset = 0.0;      ///< world units
    Vec3d centroid{0, 0, 0};  ///< world coordinates
    std::size_t points = 0;
    double rms = 0.0;  ///< RMS distance of its points to the plane, world units
};

struct Segmentation {
    std::vector<std::int32_t> labels;    ///< per point: a cluster id, or -1 (unclustered)
    std::vector<PlaneCluster> clusters;  ///< by id: clusters[i].id == i + 1
    double spacing = 0.0;                ///< the point spacing the defaults came from
    double distance = 0.0;               ///< the thresholds used, world units
    double tolerance = 0.0;
    int rounds = 0;  ///< rounds run
    std::size_t unclustered = 0;
};

/// @brief Segments @p cloud (which must have unit normals, oriented; zero normals stay
/// unclustered) into planar clusters.
///
/// Each round, over the points not yet clustered:
/// 1. Normal groups: normals are binned on a cube map (cells of about half the angle); from
///    the fullest bin on, each seed's mean direction is refined twice and takes every free
///    point whose normal lies within the angle of it.
/// 2. Each group splits into pieces connected through touching cells of size `distance`
///    (26 neighbours: points closer than `distance` are always connected, points up to
///    about 3.5 x `distance` apart may be). A piece of at least minPoints points gets a
///    least-squares plane (refitted twice on its inliers: within max(tolerance, 3 RMS) and
///    within the angle) and is kept when its inliers still number minPoints and it is flat:
///    the normals must not turn with position (their linear change across the piece, a
///    shape-operator fit, stays under half the angle). A curved patch (part of a sphere)
///    fails this however small its distance to the plane.
/// 3. Every free point in a cell touching a cluster's cells, within the cluster's tolerance of
///    its plane and within the angle of its normal, joins the nearest such plane.
/// Rounds stop when one finds no cluster. Planes are refitted on their final points; ids are
/// by size (ties: the lowest first point).
/// Deterministic for any thread count.
/// @throw InputError when the normals are missing or the settings are out of range.
Segmentation segmentPlanes(const PointCloud& cloud, const SegmentSettings& settings = {});

/// @brief The points of each cluster, in cloud order, from one pass over the labels:
/// result[k] holds those of cluster id k + 1, and result[clusters.size()] the unclustered.
std::vector<std::vector<std::uint32_t>> pointsByCluster(const Segmentation& seg);

}  // namespace vdbrecon
