#include "vdbrecon/mesh/MeshCheck.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "DisjointSets.h"
#include "TriangleGrid.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Memory.h"

namespace vdbrecon {

namespace {

using detail::D3;
using detail::TriangleGrid;

using DisjointSets = detail::DisjointSets<std::size_t>;

std::vector<D3> localPoints(const TriangleMesh& m, const Vec3d& origin) {
    std::vector<D3> out(m.vertexCount());
    for (std::size_t i = 0; i < out.size(); ++i) {
        const Vec3d w = m.world(i);
        out[i] = {w[0] - origin[0], w[1] - origin[1], w[2] - origin[2]};
    }
    return out;
}

// Every vertex plus @p target area-weighted points inside the triangles, from a fixed
// low-discrepancy sequence (R2, Roberts 2018), so results do not depend on any random state.
// The inner points come on top of the vertices, not in their place: a simplified mesh's
// vertices all lie on the mesh it came from, and only points between them show its error.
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
    if (total <= 0 || target == 0) return out;
    out.reserve(out.size() + target + 1);
    const double perArea = static_cast<double>(target) / total;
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
    const TriangleGrid gridA(a, {mesh.triangles.data(), mesh.triangles.size()}),
        gridB(b, {reference.triangles.data(), reference.triangles.size()});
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
