#include "vdbrecon/mesh/MeshCheck.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Memory.h"

namespace vdbrecon {

namespace {

// Union-find with path halving; deterministic given the order of unions.
class DisjointSets {
public:
    explicit DisjointSets(std::size_t n) : mParent(n) {
        std::iota(mParent.begin(), mParent.end(), 0);
    }
    std::size_t find(std::size_t x) {
        while (mParent[x] != x) x = mParent[x] = mParent[mParent[x]];
        return x;
    }
    void unite(std::size_t a, std::size_t b) {
        a = find(a);
        b = find(b);
        if (a != b) mParent[std::max(a, b)] = std::min(a, b);
    }

private:
    std::vector<std::size_t> mParent;
};

struct D3 {
    double x, y, z;
};
D3 operator-(const D3& a, const D3& b) {
    return {a.x - b.x, a.y - b.y, a.z - b.z};
}
D3 operator+(const D3& a, const D3& b) {
    return {a.x + b.x, a.y + b.y, a.z + b.z};
}
D3 operator*(const D3& a, double s) {
    return {a.x * s, a.y * s, a.z * s};
}
double dot(const D3& a, const D3& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
D3 cross(const D3& a, const D3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double length(const D3& a) {
    return std::sqrt(dot(a, a));
}

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
D3 closestOnTriangle(const D3& p, const D3& a, const D3& b, const D3& c) {
    const D3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const D3 bp = p - b;
    const double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
    const D3 cp = p - c;
    const double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    const double denom = 1.0 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

// Triangles bucketed into a uniform grid of cells, for nearest-triangle queries.
class TriangleGrid {
public:
    TriangleGrid(const std::vector<D3>& points, const Buffer<std::array<std::uint32_t, 3>>& tris)
        : mPoints(points), mTris(tris) {
        for (const D3& p : points) {
            mMin = {std::min(mMin.x, p.x), std::min(mMin.y, p.y), std::min(mMin.z, p.z)};
            mMax = {std::max(mMax.x, p.x), std::max(mMax.y, p.y), std::max(mMax.z, p.z)};
        }
        const D3 ext = mMax - mMin;
        const double volume =
            std::max(ext.x, 1e-12) * std::max(ext.y, 1e-12) * std::max(ext.z, 1e-12);
        // About two triangles per cell for a surface: cells ~ T, side from the box's volume,
        // but never thinner than the box's largest side over 1024.
        const double cells = std::max<double>(1.0, static_cast<double>(tris.size()));
        mCell = std::max(std::cbrt(volume / cells), std::max({ext.x, ext.y, ext.z}) / 1024.0);
        if (mCell <= 0) mCell = 1.0;
        mDims = {dim(ext.x), dim(ext.y), dim(ext.z)};
        std::vector<std::uint32_t> count(cellCount() + 1, 0);
        forEachCell([&](std::size_t, std::size_t cell) { ++count[cell + 1]; });
        std::partial_sum(count.begin(), count.end(), count.begin());
        mStart = count;
        mItems.resize(count.back());
        forEachCell([&](std::size_t t, std::size_t cell) {
            mItems[count[cell]++] = static_cast<std::uint32_t>(t);
        });
    }

    /// Distance from p to the nearest triangle (infinity without triangles).
    double distance(const D3& p) const {
        if (mTris.empty()) return std::numeric_limits<double>::infinity();
        const std::array<long, 3> c = {clampCell(p.x, mMin.x, 0), clampCell(p.y, mMin.y, 1),
                                       clampCell(p.z, mMin.z, 2)};
        // Distance from p to the grid box, which bounds what cells far away can offer.
        const D3 outside = {std::max({mMin.x - p.x, 0.0, p.x - mMax.x}),
                            std::max({mMin.y - p.y, 0.0, p.y - mMax.y}),
                            std::max({mMin.z - p.z, 0.0, p.z - mMax.z})};
        const double toBox = length(outside);
        double best = std::numeric_limits<double>::infinity();
        const long maxRing = std::max({mDims[0], mDims[1], mDims[2]});
        for (long r = 0; r <= maxRing; ++r) {
            for (long x = c[0] - r; x <= c[0] + r; ++x) {
                for (long y = c[1] - r; y <= c[1] + r; ++y) {
                    for (long z = c[2] - r; z <= c[2] + r; ++z) {
                        if (std::max({std::labs(x - c[0]), std::labs(y - c[1]),
                                      std::labs(z - c[2])}) != r)
                            continue;
                        if (x < 0 || y < 0 || z < 0 || x >= mDims[0] || y >= mDims[1] ||
                            z >= mDims[2])
                            continue;
                        const std::size_t cell = index(x, y, z);
                        for (std::uint32_t k = mStart[cell]; k < mStart[cell + 1]; ++k) {
                            const auto& t = mTris[mItems[k]];
                            const D3 q =
                                closestOnTriangle(p, mPoints[t[0]], mPoints[t[1]], mPoints[t[2]]);
                            best = std::min(best, length(p - q));
                        }
                    }
                }
            }
            // Cells beyond ring r are at least r cells from p's (clamped) cell.
            if (best <= toBox + static_cast<double>(r) * mCell) break;
        }
        return best;
    }

private:
    long dim(double extent) const {
        return std::max<long>(1, static_cast<long>(std::ceil(extent / mCell)) + 1);
    }
    std::size_t cellCount() const {
        return static_cast<std::size_t>(mDims[0] * mDims[1] * mDims[2]);
    }
    std::size_t index(long x, long y, long z) const {
        return static_cast<std::size_t>((x * mDims[1] + y) * mDims[2] + z);
    }
    long clampCell(double v, double lo, int axis) const {
        return std::clamp(static_cast<long>(std::floor((v - lo) / mCell)), 0L, mDims[axis] - 1);
    }
    template <typename F>
    void forEachCell(F f) const {
        for (std::size_t t = 0; t < mTris.size(); ++t) {
            const D3 &a = mPoints[mTris[t][0]], &b = mPoints[mTris[t][1]],
                     &c = mPoints[mTris[t][2]];
            const long x0 = clampCell(std::min({a.x, b.x, c.x}), mMin.x, 0),
                       x1 = clampCell(std::max({a.x, b.x, c.x}), mMin.x, 0);
            const long y0 = clampCell(std::min({a.y, b.y, c.y}), mMin.y, 1),
                       y1 = clampCell(std::max({a.y, b.y, c.y}), mMin.y, 1);
            const long z0 = clampCell(std::min({a.z, b.z, c.z}), mMin.z, 2),
                       z1 = clampCell(std::max({a.z, b.z, c.z}), mMin.z, 2);
            for (long x = x0; x <= x1; ++x)
                for (long y = y0; y <= y1; ++y)
                    for (long z = z0; z <= z1; ++z) f(t, index(x, y, z));
        }
    }

    const std::vector<D3>& mPoints;
    const Buffer<std::array<std::uint32_t, 3>>& mTris;
    D3 mMin{1e300, 1e300, 1e300}, mMax{-1e300, -1e300, -1e300};
    double mCell = 1.0;
    std::array<long, 3> mDims{1, 1, 1};
    std::vector<std::uint32_t> mStart, mItems;
};

std::vector<D3> localPoints(const TriangleMesh& m, const Vec3d& origin) {
    std::vector<D3> out(m.vertexCount());
    for (std::size_t i = 0; i < out.size(); ++i) {
        const Vec3d w = m.world(i);
        out[i] = {w[0] - origin[0], w[1] - origin[1], w[2] - origin[2]};
    }
    return out;
}

// Every vertex plus area-weighted points inside the triangles, from a fixed low-discrepancy
// sequence (R2, Roberts 2018), so results do not depend on any random state.
std::vector<D3> samples(const std::vector<D3>& pts, const TriangleMesh& m, std::size_t target) {
    std::vector<D3> out;
    std::vector<char> used(pts.size(), 0);
    double total = 0;
    for (const auto& t : m.triangles) {
        total += 0.5 * length(cross(pts[t[1]] - pts[t[0]], pts[t[2]] - pts[t[0]]));
        for (auto v : t) used[v] = 1;
    }
    for (std::size_t i = 0; i < pts.size(); ++i) {
        if (used[i]) out.push_back(pts[i]);
    }
    if (total <= 0 || target <= out.size()) return out;
    const double perArea = static_cast<double>(target - out.size()) / total;
    double carry = 0;
    std::uint64_t n = 0;
    const double g1 = 0.7548776662466927, g2 = 0.5698402909980532;
    for (const auto& t : m.triangles) {
        const D3 &a = pts[t[0]], &b = pts[t[1]], &c = pts[t[2]];
        carry += 0.5 * length(cross(b - a, c - a)) * perArea;
        for (; carry >= 1.0; carry -= 1.0, ++n) {
            double u = std::fmod(0.5 + g1 * static_cast<double>(n), 1.0);
            double v = std::fmod(0.5 + g2 * static_cast<double>(n), 1.0);
            if (u + v > 1) u = 1 - u, v = 1 - v;
            out.push_back(a + (b - a) * u + (c - a) * v);
        }
    }
    return out;
}

std::vector<double> directed(const std::vector<D3>& from, const TriangleGrid& to) {
    std::vector<double> d(from.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, from.size(), 256),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                          for (std::size_t i = r.begin(); i != r.end(); ++i)
                              d[i] = to.distance(from[i]);
                      });
    return d;
}

}  // namespace

MeshCheck checkMesh(const TriangleMesh& mesh) {
    if (!mesh.consistent()) throw InputError("mesh check: inconsistent mesh (index out of range)");
    MeshCheck r;
    const std::size_t nt = mesh.triangleCount();
    r.triangles = nt;
    // Directed half-edges sorted by their undirected key group the triangles of each edge.
    struct Half {
        std::uint64_t key;
        std::uint32_t tri;
        bool forward;  // from the smaller index to the larger
    };
    std::vector<Half> halves;
    halves.reserve(3 * nt);
    std::vector<char> used(mesh.vertexCount(), 0);
    std::vector<std::array<std::uint32_t, 3>> sortedTris;
    sortedTris.reserve(nt);
    for (std::size_t t = 0; t < nt; ++t) {
        const auto& tri = mesh.triangles[t];
        auto s = tri;
        std::sort(s.begin(), s.end());
        sortedTris.push_back(s);
        const Vec3d a = mesh.world(tri[0]), b = mesh.world(tri[1]), c = mesh.world(tri[2]);
        const D3 ab{b[0] - a[0], b[1] - a[1], b[2] - a[2]},
            ac{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const double area = 0.5 * length(cross(ab, ac));
        r.area += area;
        if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] || area == 0.0) {
            ++r.degenerateTriangles;
        }
        for (int k = 0; k < 3; ++k) {
            const std::uint32_t u = tri[k], v = tri[(k + 1) % 3];
            used[u] = 1;
            if (u == v) continue;
            const std::uint64_t key = (std::uint64_t{std::min(u, v)} << 32) | std::max(u, v);
            halves.push_back({key, static_cast<std::uint32_t>(t), u < v});
        }
    }
    std::sort(sortedTris.begin(), sortedTris.end());
    for (std::size_t i = 1; i < sortedTris.size(); ++i)
        r.duplicateTriangles += sortedTris[i] == sortedTris[i - 1];
    std::sort(halves.begin(), halves.end(), [](const Half& a, const Half& b) {
        return a.key != b.key ? a.key < b.key : a.tri < b.tri;
    });
    DisjointSets components(nt);
    // Corners (triangle, vertex) joined across shared edges: a vertex whose corners end up in
    // more than one set has more than one fan.
    DisjointSets fans(3 * nt);
    auto corner = [&](std::uint32_t t, std::uint32_t v) {
        const auto& tri = mesh.triangles[t];
        return 3 * std::size_t{t} + (tri[0] == v ? 0 : tri[1] == v ? 1 : 2);
    };
    for (std::size_t i = 0; i < halves.size();) {
        std::size_t j = i;
        while (j < halves.size() && halves[j].key == halves[i].key) ++j;
        const std::size_t n = j - i;
        ++r.edges;
        if (n == 1) ++r.boundaryEdges;
        if (n > 2) ++r.nonManifoldEdges;
        if (n == 2 && halves[i].forward == halves[i + 1].forward) ++r.misorientedEdges;
        const auto u = static_cast<std::uint32_t>(halves[i].key >> 32);
        const auto v = static_cast<std::uint32_t>(halves[i].key & 0xffffffffu);
        for (std::size_t k = i + 1; k < j; ++k) {
            components.unite(halves[i].tri, halves[k].tri);
            if (n == 2) {
                fans.unite(corner(halves[i].tri, u), corner(halves[k].tri, u));
                fans.unite(corner(halves[i].tri, v), corner(halves[k].tri, v));
            }
        }
        i = j;
    }
    for (std::size_t t = 0; t < nt; ++t) r.components += components.find(t) == t;
    std::vector<std::size_t> fanOf(mesh.vertexCount(), SIZE_MAX);
    std::vector<char> counted(mesh.vertexCount(), 0);
    for (std::size_t t = 0; t < nt; ++t) {
        for (int k = 0; k < 3; ++k) {
            const std::uint32_t v = mesh.triangles[t][k];
            const std::size_t root = fans.find(3 * t + k);
            if (fanOf[v] == SIZE_MAX) {
                fanOf[v] = root;
            } else if (fanOf[v] != root && !counted[v]) {
                counted[v] = 1;
                ++r.nonManifoldVertices;
            }
        }
    }
    for (char u : used) (u ? r.vertices : r.unreferencedVertices) += 1;
    // Referenced vertices at the position of another referenced one (their floats as stored,
    // all relative to the one origin).
    std::vector<Vec3f> at;
    at.reserve(r.vertices);
    for (std::size_t v = 0; v < used.size(); ++v) {
        if (used[v]) at.push_back(mesh.positions[v]);
    }
    std::sort(at.begin(), at.end());
    for (std::size_t i = 1; i < at.size(); ++i) r.coincidentVertices += at[i] == at[i - 1];
    r.eulerCharacteristic = static_cast<std::int64_t>(r.vertices) -
                            static_cast<std::int64_t>(r.edges) +
                            static_cast<std::int64_t>(r.triangles);
    return r;
}

MeshDistance compareMeshes(const TriangleMesh& mesh, const TriangleMesh& reference,
                           double threshold, std::size_t samplesPerMesh) {
    const Vec3d origin = reference.origin;
    const std::vector<D3> a = localPoints(mesh, origin), b = localPoints(reference, origin);
    MeshDistance r;
    if (threshold <= 0) {
        const BBoxd box = reference.bounds();
        const D3 ext{box.max[0] - box.min[0], box.max[1] - box.min[1], box.max[2] - box.min[2]};
        threshold = box.empty() ? 0.0 : 0.01 * length(ext);
    }
    r.threshold = threshold;
    const TriangleGrid gridA(a, mesh.triangles), gridB(b, reference.triangles);
    const std::vector<double> ab = directed(samples(a, mesh, samplesPerMesh), gridB);
    const std::vector<double> ba = directed(samples(b, reference, samplesPerMesh), gridA);
    auto summarize = [&](const std::vector<double>& d, double& mean, double& within,
                         double& worst) {
        double sum = 0;
        std::size_t close = 0;
        for (double x : d) {
            sum += x;
            close += x <= threshold;
            worst = std::max(worst, x);
        }
        mean = d.empty() ? 0.0 : sum / static_cast<double>(d.size());
        within = d.empty() ? 0.0 : static_cast<double>(close) / static_cast<double>(d.size());
    };
    double meanAB = 0, meanBA = 0;
    summarize(ab, meanAB, r.precision, r.meshToReference);
    summarize(ba, meanBA, r.recall, r.referenceToMesh);
    r.hausdorff = std::max(r.meshToReference, r.referenceToMesh);
    r.chamfer = 0.5 * (meanAB + meanBA);
    r.fScore =
        r.precision + r.recall > 0 ? 2 * r.precision * r.recall / (r.precision + r.recall) : 0.0;
    return r;
}

}  // namespace vdbrecon
