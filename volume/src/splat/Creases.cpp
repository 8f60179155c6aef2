// The splat's normal groups (Splat.h states the rule): how a leaf at a crease splits its
// points into planes.
#include <algorithm>
#include <cmath>

#include "splat/SplatParts.h"

namespace vdbrecon::detail::splat {

namespace {

constexpr std::uint32_t kMinGroupPoints = 8;
inline float dot3(const float a[3], const float b[3]) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
constexpr float kMergeCos = 0.866025f;      // cos 30 degrees
constexpr double kCoherentCos = 0.965926;   // cos 15 degrees
constexpr double kPlanarRms = 0.5;          // voxels
constexpr float kBehindSlack = 1.5f;        // voxels
constexpr float kOppositeCos = -0.707107f;  // cos 135 degrees

// One direction bin's sums over a leaf's points.
struct BinSums {
    std::uint32_t points = 0;
    float n[3] = {}, q[3] = {}, qq[6] = {};  // qq: xx, xy, xz, yy, yz, zz
};

void sumBins(const LeafPoints& reaching, BinSums bins[kBins]) {
    for (std::size_t i = 0; i < reaching.size; ++i) {
        const LocalPoint& p = reaching.points[i];
        BinSums& b = bins[reaching.bins[i]];
        ++b.points;
        for (int a = 0; a < 3; ++a) {
            b.n[a] += p.n[a];
            b.q[a] += p.q[a];
        }
        for (int a = 0, k = 0; a < 3; ++a) {
            for (int e = a; e < 3; ++e) b.qq[k++] += p.q[a] * p.q[e];
        }
    }
}

// Groups the bins into g.ofBin: bins of at least kMinGroupPoints merge (transitively) while
// their mean normals lie within 30 degrees; smaller bins join the group of the bin with the
// nearest mean normal. Returns the number of groups, or 0 when the leaf is one group (fewer
// than two major bins, or more than kMaxGroups groups).
int groupBins(const BinSums bins[kBins], LeafGroups& g) {
    float mean[kBins][3];
    int root[kBins];
    int major = 0;
    for (int b = 0; b < kBins; ++b) {
        const float len = std::sqrt(dot3(bins[b].n, bins[b].n));
        for (int a = 0; a < 3; ++a) mean[b][a] = len > 0 ? bins[b].n[a] / len : 0.0f;
        root[b] = bins[b].points >= kMinGroupPoints && len > 0 ? b : -1;
        major += root[b] >= 0;
    }
    if (major < 2) return 0;
    auto dot = [&](int a, int b) { return dot3(mean[a], mean[b]); };
    auto find = [&](int b) {
        while (root[b] != b) b = root[b];
        return b;
    };
    for (int a = 0; a < kBins; ++a) {
        if (root[a] < 0) continue;
        for (int b = a + 1; b < kBins; ++b) {
            if (root[b] >= 0 && dot(a, b) >= kMergeCos) {
                const int ra = find(a), rb = find(b);
                root[std::max(ra, rb)] = std::min(ra, rb);
            }
        }
    }
    int groupOfRoot[kBins];
    std::fill(std::begin(groupOfRoot), std::end(groupOfRoot), -1);
    int groups = 0;
    for (int b = 0; b < kBins; ++b) {
        if (root[b] < 0) continue;
        const int r = find(b);
        if (groupOfRoot[r] < 0) {
            if (groups == kMaxGroups) return 0;
            groupOfRoot[r] = groups++;
        }
        g.ofBin[b] = static_cast<std::uint8_t>(groupOfRoot[r]);
    }
    if (groups < 2) return 0;
    for (int b = 0; b < kBins; ++b) {
        if (root[b] >= 0 || bins[b].points == 0) continue;
        int best = -1;
        for (int m = 0; m < kBins; ++m) {
            if (root[m] >= 0 && (best < 0 || dot(b, m) > dot(b, best))) best = m;
        }
        g.ofBin[b] = g.ofBin[best];
    }
    return groups;
}

// Each group's plane (unit mean normal through its centroid), from all its bins; false when a
// group is not a plane: the mean of its unit normals under kCoherentCos long, or the points'
// RMS distance to the mean plane over kPlanarRms voxel (curved or noisy surfaces, where the
// max or min of the groups could dig pits).
bool groupPlanes(const BinSums bins[kBins], const LeafGroups& g, int groups,
                 float unit[kMaxGroups][3], float centre[kMaxGroups][3]) {
    double n[kMaxGroups][3] = {}, c[kMaxGroups][3] = {}, cc[kMaxGroups][6] = {},
           total[kMaxGroups] = {};
    for (int b = 0; b < kBins; ++b) {
        const int k = g.ofBin[b];
        total[k] += bins[b].points;
        for (int a = 0; a < 3; ++a) {
            n[k][a] += bins[b].n[a];
            c[k][a] += bins[b].q[a];
        }
        for (int a = 0; a < 6; ++a) cc[k][a] += bins[b].qq[a];
    }
    for (int k = 0; k < groups; ++k) {
        const double len = std::sqrt(n[k][0] * n[k][0] + n[k][1] * n[k][1] + n[k][2] * n[k][2]);
        if (len < kCoherentCos * total[k]) return false;
        const double u[3] = {n[k][0] / len, n[k][1] / len, n[k][2] / len};
        const double m[3] = {c[k][0] / total[k], c[k][1] / total[k], c[k][2] / total[k]};
        double variance = 0;
        for (int a = 0, e = 0; a < 3; ++a) {
            for (int b = a; b < 3; ++b, ++e) {
                const double cov = cc[k][e] / total[k] - m[a] * m[b];
                variance += (a == b ? 1.0 : 2.0) * u[a] * u[b] * cov;
            }
        }
        if (variance > kPlanarRms * kPlanarRms) return false;
        for (int a = 0; a < 3; ++a) {
            unit[k][a] = static_cast<float>(u[a]);
            centre[k][a] = static_cast<float>(m[a]);
        }
    }
    return true;
}

// g.convex[a][b]: groups a and b meet in a convex crease, each behind the other's plane (but
// for kBehindSlack voxels of noise); else they meet in a concave one, or one overhangs the
// other, and the max of their planes would carve one with the other.
void markConvexPairs(const LeafPoints& reaching, int groups, const float unit[kMaxGroups][3],
                     const float centre[kMaxGroups][3], LeafGroups& g) {
    // front[k][a]: how far group k's frontmost point lies in front of group a's plane.
    float front[kMaxGroups][kMaxGroups];
    std::fill(&front[0][0], &front[0][0] + kMaxGroups * kMaxGroups, -INFINITY);
    for (std::size_t i = 0; i < reaching.size; ++i) {
        const float* q = reaching.points[i].q;
        const int own = g.ofBin[reaching.bins[i]];
        for (int a = 0; a < groups; ++a) {
            const float offset[3] = {q[0] - centre[a][0], q[1] - centre[a][1], q[2] - centre[a][2]};
            front[own][a] = std::max(front[own][a], dot3(unit[a], offset));
        }
    }
    for (int a = 0; a < groups; ++a) {
        for (int b = 0; b < groups; ++b) {
            g.convex[a][b] = a != b && front[b][a] <= kBehindSlack && front[a][b] <= kBehindSlack;
        }
    }
}

}  // namespace

LeafGroups leafGroups(const LeafPoints& reaching) {
    // Most leaves see one bin only: then their buckets say so.
    if (reaching.oneBin) return LeafGroups{};
    BinSums bins[kBins];
    sumBins(reaching, bins);
    LeafGroups g;
    const int groups = groupBins(bins, g);
    if (groups == 0) return LeafGroups{};
    float unit[kMaxGroups][3], centre[kMaxGroups][3];
    if (!groupPlanes(bins, g, groups, unit, centre)) return LeafGroups{};
    // Groups facing nearly opposite ways are the two sides of a thin sheet, or normals
    // flipped by noise: the plain average handles both.
    for (int a = 0; a < groups; ++a) {
        for (int b = a + 1; b < groups; ++b) {
            if (dot3(unit[a], unit[b]) < kOppositeCos) return LeafGroups{};
        }
    }
    markConvexPairs(reaching, groups, unit, centre, g);
    g.count = groups;
    return g;
}

}  // namespace vdbrecon::detail::splat
