#include "vdbrecon/mesh/Hull.h"

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

#include <cstdio>
#include <vector>

#include "vdbrecon/base/Error.h"

namespace vdbrecon {

namespace {

// Qhull's state, freed on every path out.
class Qhull {
public:
    Qhull() { qh_zero(&mQh, nullptr); }
    ~Qhull() {
        qh_freeqhull(&mQh, !qh_ALL);
        int curlong = 0, totlong = 0;
        qh_memfreeshort(&mQh, &curlong, &totlong);
    }
    Qhull(const Qhull&) = delete;
    Qhull& operator=(const Qhull&) = delete;
    qhT* get() { return &mQh; }

private:
    qhT mQh;
};

}  // namespace

TriangleMesh convexHull(std::span<const Vec3f> positions, const Vec3d& origin) {
    if (positions.size() < 4) throw InputError("convex hull: at least 4 points are needed");
    std::vector<coordT> coords(positions.size() * 3);
    for (std::size_t i = 0; i < positions.size(); ++i) {
        for (int a = 0; a < 3; ++a) coords[i * 3 + a] = positions[i][a];
    }
    Qhull hull;
    qhT* qh = hull.get();
    char options[] = "qhull Qt";
    // Qhull reports its own errors through the exit code; its messages go nowhere.
    std::FILE* sink = std::fopen("/dev/null", "w");
    const int code = qh_new_qhull(qh, 3, static_cast<int>(positions.size()), coords.data(), False,
                                  options, nullptr, sink);
    if (sink) std::fclose(sink);
    if (code != 0)
        throw InputError(
            "convex hull: the points span no volume (flat or degenerate); outline them instead");
    // Hull vertices in point order.
    std::vector<std::int64_t> index(positions.size(), -1);
    vertexT* vertex = nullptr;
    FORALLvertices {
        index[static_cast<std::size_t>(qh_pointid(qh, vertex->point))] = 0;
    }
    TriangleMesh mesh;
    mesh.origin = origin;
    for (std::size_t i = 0; i < positions.size(); ++i) {
        if (index[i] < 0) continue;
        index[i] = static_cast<std::int64_t>(mesh.positions.size());
        mesh.positions.push_back(positions[i]);
    }
    facetT* facet = nullptr;
    FORALLfacets {
        if (facet->upperdelaunay || qh_setsize(qh, facet->vertices) != 3) continue;
        std::uint32_t t[3];
        const coordT* p[3];
        int k = 0;
        vertexT** vertexp = nullptr;
        FOREACHvertex_(facet->vertices) {
            const int id = qh_pointid(qh, vertex->point);
            t[k] = static_cast<std::uint32_t>(index[static_cast<std::size_t>(id)]);
            p[k++] = vertex->point;
        }
        // Wind the triangle so that its normal agrees with the facet's outward normal.
        const double e1[3] = {p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]};
        const double e2[3] = {p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
        const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                             e1[0] * e2[1] - e1[1] * e2[0]};
        if (n[0] * facet->normal[0] + n[1] * facet->normal[1] + n[2] * facet->normal[2] < 0)
            std::swap(t[1], t[2]);
        mesh.triangles.push_back({t[0], t[1], t[2]});
    }
    return mesh;
}

double enclosedVolume(const TriangleMesh& mesh) {
    double v = 0;
    for (const auto& t : mesh.triangles) {
        const Vec3f &a = mesh.positions[t[0]], &b = mesh.positions[t[1]], &c = mesh.positions[t[2]];
        v += double(a[0]) * (double(b[1]) * c[2] - double(b[2]) * c[1]) -
             double(a[1]) * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
             double(a[2]) * (double(b[0]) * c[1] - double(b[1]) * c[0]);
    }
    return v / 6.0;
}

}  // namespace vdbrecon
