// Polygons with holes into triangles: holes bridged into the outer ring, then ear clipping.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "PolygonMath.h"
#include "vdbrecon/mesh/PlanarPolygon.h"

namespace vdbrecon {

namespace {

using detail::cross;
using Ring = std::vector<std::uint32_t>;

// The index of a ring's rightmost vertex (lowest of equals).
std::size_t rightmost(const std::vector<Point2>& pts, const Ring& h) {
    std::size_t m = 0;
    for (std::size_t i = 1; i < h.size(); ++i) {
        if (pts[h[i]][0] > pts[h[m]][0] ||
            (pts[h[i]][0] == pts[h[m]][0] && pts[h[i]][1] < pts[h[m]][1]))
            m = i;
    }
    return m;
}

// The ring vertex that hole vertex m sees to the right, or ring.size() when m is not inside
// the ring: the nearer end of the nearest edge hit by the ray from m towards +x, unless a
// reflex ring vertex inside the triangle (m, hit, that end) would block the view; then the
// one closest in angle to the ray.
std::size_t bridgeVertex(const std::vector<Point2>& pts, const Ring& ring, const Point2& m) {
    double bestX = INFINITY;
    std::size_t bridge = ring.size();
    for (std::size_t i = 0; i < ring.size(); ++i) {
        const Point2 &a = pts[ring[i]], &b = pts[ring[(i + 1) % ring.size()]];
        if ((a[1] > m[1]) == (b[1] > m[1])) continue;
        const double x = a[0] + (m[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
        if (x < m[0] || x >= bestX) continue;
        bestX = x;
        bridge = a[0] > b[0] ? i : (i + 1) % ring.size();
    }
    if (bridge == ring.size()) return bridge;
    const Point2 hit{bestX, m[1]}, p = pts[ring[bridge]];
    double bestCos = -2;
    for (std::size_t i = 0; i < ring.size(); ++i) {
        const Point2& q = pts[ring[i]];
        if (q == p) continue;
        const Point2 &prev = pts[ring[(i + ring.size() - 1) % ring.size()]],
                     &next = pts[ring[(i + 1) % ring.size()]];
        if (cross(prev, q, next) >= 0) continue;  // convex
        const double d1 = cross(m, hit, q), d2 = cross(hit, p, q), d3 = cross(p, m, q);
        const bool inside = (d1 >= 0 && d2 >= 0 && d3 >= 0) || (d1 <= 0 && d2 <= 0 && d3 <= 0);
        if (!inside) continue;
        const double len = std::hypot(q[0] - m[0], q[1] - m[1]);
        const double c = len > 0 ? (q[0] - m[0]) / len : -2;
        if (c > bestCos) {
            bestCos = c;
            bridge = i;
        }
    }
    return bridge;
}

// Joins each hole (clockwise), rightmost first, into the (counter-clockwise) ring through a
// bridge to a vertex it sees; a hole outside the ring is ignored.
void bridgeHoles(const std::vector<Point2>& pts, Ring& ring, std::vector<Ring> holes) {
    std::sort(holes.begin(), holes.end(), [&](const auto& a, const auto& b) {
        return pts[a[rightmost(pts, a)]][0] > pts[b[rightmost(pts, b)]][0];
    });
    for (const auto& hole : holes) {
        const std::size_t mi = rightmost(pts, hole);
        const std::size_t bridge = bridgeVertex(pts, ring, pts[hole[mi]]);
        if (bridge == ring.size()) continue;
        Ring merged(ring.begin(), ring.begin() + static_cast<std::ptrdiff_t>(bridge) + 1);
        for (std::size_t k = 0; k <= hole.size(); ++k)
            merged.push_back(hole[(mi + k) % hole.size()]);
        merged.push_back(ring[bridge]);
        merged.insert(merged.end(), ring.begin() + static_cast<std::ptrdiff_t>(bridge) + 1,
                      ring.end());
        ring = std::move(merged);
    }
}

// Ear clipping of a counter-clockwise ring into @p out.
void clipEars(const std::vector<Point2>& pts, Ring ring,
              std::vector<std::array<std::uint32_t, 3>>& out) {
    while (ring.size() > 3) {
        const std::size_t n = ring.size();
        std::size_t ear = n;
        for (std::size_t i = 0; i < n && ear == n; ++i) {
            const Point2 &a = pts[ring[(i + n - 1) % n]], &b = pts[ring[i]],
                         &c = pts[ring[(i + 1) % n]];
            if (cross(a, b, c) <= 0) continue;
            bool blocked = false;
            for (std::size_t j = 0; j < n && !blocked; ++j) {
                const Point2& q = pts[ring[j]];
                if (q == a || q == b || q == c) continue;
                blocked = cross(a, b, q) >= 0 && cross(b, c, q) >= 0 && cross(c, a, q) >= 0;
            }
            if (!blocked) ear = i;
        }
        if (ear == n) {
            // No ear (a degenerate or self-touching ring): drop the flattest vertex.
            double flattest = INFINITY;
            for (std::size_t i = 0; i < n; ++i) {
                const double c = std::abs(
                    cross(pts[ring[(i + n - 1) % n]], pts[ring[i]], pts[ring[(i + 1) % n]]));
                if (c < flattest) {
                    flattest = c;
                    ear = i;
                }
            }
            ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(ear));
            continue;
        }
        out.push_back({ring[(ear + n - 1) % n], ring[ear], ring[(ear + 1) % n]});
        ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(ear));
    }
    if (cross(pts[ring[0]], pts[ring[1]], pts[ring[2]]) > 0)
        out.push_back({ring[0], ring[1], ring[2]});
}

}  // namespace

double signedArea(const std::vector<Point2>& ring) {
    double a = 0;
    for (std::size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
        a += ring[j][0] * ring[i][1] - ring[i][0] * ring[j][1];
    }
    return 0.5 * a;
}

std::vector<std::array<std::uint32_t, 3>> triangulatePolygon(const Polygon2& polygon) {
    std::vector<Point2> pts(polygon.outer);
    for (const auto& h : polygon.holes) pts.insert(pts.end(), h.begin(), h.end());
    Ring ring(polygon.outer.size());
    std::iota(ring.begin(), ring.end(), 0u);
    std::vector<std::array<std::uint32_t, 3>> out;
    if (ring.size() < 3) return out;
    auto ringArea = [&](const Ring& r) {
        std::vector<Point2> p;
        for (auto i : r) p.push_back(pts[i]);
        return signedArea(p);
    };
    if (ringArea(ring) < 0) std::reverse(ring.begin(), ring.end());
    std::vector<Ring> holes;
    std::uint32_t base = static_cast<std::uint32_t>(polygon.outer.size());
    for (const auto& h : polygon.holes) {
        Ring idx(h.size());
        std::iota(idx.begin(), idx.end(), base);
        base += static_cast<std::uint32_t>(h.size());
        if (idx.size() < 3) continue;
        if (ringArea(idx) > 0) std::reverse(idx.begin(), idx.end());
        holes.push_back(std::move(idx));
    }
    bridgeHoles(pts, ring, std::move(holes));
    clipEars(pts, std::move(ring), out);
    return out;
}

}  // namespace vdbrecon
