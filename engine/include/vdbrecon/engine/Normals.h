#pragma once
/// @file Normals.h
/// @brief Normal estimation by principal component analysis of the k nearest neighbours
/// (Hoppe et al. 1992): the normal is the eigenvector of the neighbourhood's covariance with
/// the smallest eigenvalue.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "vdbrecon/engine/PointCloud.h"

namespace vdbrecon {

struct NormalSettings {
    int neighbours = 16;  ///< k, including the point itself; must be >= 3
    /// Points whose k nearest make a strip rather than a disc (second eigenvalue below 0.4 of
    /// the largest), or no plane at all, are estimated again from every point within
    /// wideScale times their k-th neighbour's distance, at most wideRadius (local units), and
    /// take that normal where those make a disc (docs/normals.md). 0 for either: no second
    /// pass.
    double wideScale = 2.5;
    double wideRadius = 0.0;
    bool threaded = true;  ///< in the caller's task arena; results are identical either way
};

/// The k nearest neighbours of every point, k per point: point i's list is index[i * k,
/// (i + 1) * k), the point itself first, then the others by distance, equal distances by index
/// (a coincident point comes after the point, never in its place). Where the cloud has fewer
/// than k points the list is padded with i. Normal estimation and orientation share one.
struct NeighbourGraph {
    std::size_t k = 0;
    std::vector<std::uint32_t> index;
};

/// @brief k-nearest-neighbour lists, queries in parallel: a uniform grid of cells about the
/// k-th neighbour's distance apart answers most points, each list checked exact against the
/// grid's geometry; a k-d tree (nanoflann) the points it leaves, and clouds under 4096 points.
/// Memory: 4 k bytes per point, plus about 33 bytes per point while it runs.
/// @throw InputError when @p neighbours < 2 or points x k reaches 2^32.
NeighbourGraph findNeighbours(const PointCloud& cloud, int neighbours, bool threaded = true);

/// @brief Replaces @p cloud's normals with unit PCA normals, unoriented (their sign is
/// arbitrary until an orientation step fixes it). A neighbourhood with fewer than three
/// points, or one whose points are (nearly) collinear — second eigenvalue below 1e-6 of the
/// largest — has no plane; such points and strips get the wider ball's normal
/// (NormalSettings::wideScale) where it has a plane, else the zero normal, and are counted.
/// Cost: one k-nearest query per point (findNeighbours), then a closed-form 3 x 3
/// eigen-decomposition; for the strips, a ball's points from the same grid.
/// @param graph when given, receives the neighbour lists (for propagateOrientation()).
/// @return the number of points left with a zero (degenerate) normal.
std::size_t estimateNormals(PointCloud& cloud, const NormalSettings& settings = {},
                            NeighbourGraph* graph = nullptr);
/// @brief The same over neighbour lists already found for this cloud (k >= 3 to get normals).
std::size_t estimateNormals(PointCloud& cloud, const NeighbourGraph& graph,
                            const NormalSettings& settings = {});

/// @brief Makes the normals' signs consistent by propagation over the k-nearest-neighbour
/// graph (Hoppe et al. 1992): a minimum spanning tree with edge cost 1 - |n_i . n_j|, so the
/// orientation travels first across flat, well-agreeing regions; each point takes the sign
/// that agrees with its tree neighbours. Each connected part of the graph is then turned so
/// that its normals' z, weighted by 1 + the point's relative height in the part, sums
/// positive: scenes face up on balance (toward open air), and on a closed surface the sum is
/// its volume, so closed objects point outward. Zero normals are skipped.
/// The tree is the minimum spanning forest of the graph's edges in order of cost (2^16
/// buckets of sqrt(cost)) then entry number, a strict order, so the forest is unique: each
/// run of 2^15 points finds its own forest in parallel, which decides most edges, and
/// Kruskal's algorithm on the whole graph the rest (docs/normals.md). Any point order gives
/// the same forest; a spatially sorted cloud (sortSpatially()) keeps most edges in runs. A
/// union-find carries each point's sign relative to its part.
/// Limits: surfaces that touch tangentially (a ball resting on the ground) or sheets closer
/// than the neighbourhood's size (both sides of a thin wall) look like one surface to the
/// graph, and one of them may come out inverted.
/// Deterministic for any thread count. Memory beyond the cloud and the graph: up to about
/// 40 bytes per point (the edges left to the whole graph's pass, 8 bytes each, about 0.4 a
/// point on a city scan, in up to three copies; each point's least edge to another run; the
/// union-find) and 8 MiB per thread; then 14 bytes per point.
/// @return the number of normals flipped.
std::size_t propagateOrientation(PointCloud& cloud, const NormalSettings& settings = {});
/// @brief The same over neighbour lists already found for this cloud. They must be exact
/// k-nearest lists, as findNeighbours() finds them: whether one point lists another is read
/// from their distance against the list's last one.
std::size_t propagateOrientation(PointCloud& cloud, const NeighbourGraph& graph,
                                 const NormalSettings& settings = {});

}  // namespace vdbrecon
