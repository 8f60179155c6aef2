#include "MeshCompare.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <map>
#include <vector>

namespace vdbrecon::test {

MeshMatch matchMeshes(const TriangleMesh& a, const TriangleMesh& b, const Vec3d& shift,
                      double tolerance) {
    MeshMatch m;
    std::map<Vec3d, std::uint32_t> firstAt;
    std::vector<std::uint32_t> rep(a.vertexCount());
    for (std::size_t i = 0; i < a.vertexCount(); ++i)
        rep[i] = firstAt.emplace(a.world(i), static_cast<std::uint32_t>(i)).first->second;
    auto cellOf = [&](const Vec3d& p) {
        return std::array<long long, 3>{std::llround(p[0] / tolerance),
                                        std::llround(p[1] / tolerance),
                                        std::llround(p[2] / tolerance)};
    };
    std::multimap<std::array<long long, 3>, std::uint32_t> cells;
    for (const auto& [p, i] : firstAt) cells.emplace(cellOf(p), i);
    constexpr std::uint32_t kNone = 0xffffffffu;
    std::vector<std::uint32_t> toA(b.vertexCount(), kNone);
    for (std::size_t i = 0; i < b.vertexCount(); ++i) {
        Vec3d p = b.world(i);
        for (int k = 0; k < 3; ++k) p[k] -= shift[k];
        const auto c = cellOf(p);
        double best = tolerance;
        for (long long dx = -1; dx <= 1; ++dx)
            for (long long dy = -1; dy <= 1; ++dy)
                for (long long dz = -1; dz <= 1; ++dz) {
                    const auto [from, to] = cells.equal_range({c[0] + dx, c[1] + dy, c[2] + dz});
                    for (auto at = from; at != to; ++at) {
                        const Vec3d q = a.world(at->second);
                        const double d = std::hypot(q[0] - p[0], q[1] - p[1], q[2] - p[2]);
                        if (d < best) {
                            best = d;
                            toA[i] = at->second;
                        }
                    }
                }
        m.unmatchedVertices += toA[i] == kNone;
    }
    auto canonical = [](std::array<std::uint32_t, 3> t) {
        const std::array<std::uint32_t, 3> r1{t[1], t[2], t[0]}, r2{t[2], t[0], t[1]};
        return std::min({t, r1, r2});
    };
    std::vector<std::array<std::uint32_t, 3>> ta, tb;
    for (const auto& t : a.triangles) ta.push_back(canonical({rep[t[0]], rep[t[1]], rep[t[2]]}));
    for (const auto& t : b.triangles) tb.push_back(canonical({toA[t[0]], toA[t[1]], toA[t[2]]}));
    std::sort(ta.begin(), ta.end());
    std::sort(tb.begin(), tb.end());
    std::vector<std::array<std::uint32_t, 3>> differ;
    std::set_symmetric_difference(ta.begin(), ta.end(), tb.begin(), tb.end(),
                                  std::back_inserter(differ));
    m.differingTriangles = differ.size();
    return m;
}

}  // namespace vdbrecon::test
