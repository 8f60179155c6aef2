#include "vdbrecon/mesh/PlanarPolygon.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <numbers>
#include <numeric>
#include <tuple>
#include <utility>

#include "PolygonMath.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon {

namespace {

using detail::cross;

// An occupancy raster, row-major, y up.
struct Raster {
    int width = 0, height = 0;
    std::vector<std::uint8_t> cells;
    bool at(int x, int y) const {
        return x >= 0 && y >= 0 && x < width && y < height && cells[y * width + x];
    }
};

// Square-window max (dilate) or min (erode) of radius r, separably.
void morph(Raster& r, int radius, bool dilate) {
    if (radius <= 0) return;
    std::vector<std::uint8_t> tmp(r.cells.size());
    for (int pass = 0; pass < 2; ++pass) {
        const bool rows = pass == 0;
        const int n = rows ? r.width : r.height, lines = rows ? r.height : r.width;
        for (int line = 0; line < lines; ++line) {
            for (int i = 0; i < n; ++i) {
                std::uint8_t v = dilate ? 0 : 1;
                for (int j = std::max(0, i - radius); j <= std::min(n - 1, i + radius); ++j) {
                    const std::uint8_t c =
                        rows ? r.cells[line * r.width + j] : r.cells[j * r.width + line];
                    v = dilate ? std::max(v, c) : std::min(v, c);
                }
                // Beyond the raster counts as empty, for erosion too.
                if (!dilate && (i - radius < 0 || i + radius > n - 1)) v = 0;
                (rows ? tmp[line * r.width + i] : tmp[i * r.width + line]) = v;
            }
        }
        r.cells.swap(tmp);
    }
}

// 4-connected components of cells equal to `value`; returns labels (-1 elsewhere) and sizes,
// and whether each touches the raster's border.
struct Components {
    std::vector<std::int32_t> label;
    std::vector<std::size_t> size;
    std::vector<bool> border;
};
Components components(const Raster& r, std::uint8_t value) {
    Components c;
    c.label.assign(r.cells.size(), -1);
    std::deque<int> queue;
    for (int start = 0; start < static_cast<int>(r.cells.size()); ++start) {
        if (r.cells[start] != value || c.label[start] >= 0) continue;
        const auto id = static_cast<std::int32_t>(c.size.size());
        c.size.push_back(0);
        c.border.push_back(false);
        c.label[start] = id;
        queue.push_back(start);
        while (!queue.empty()) {
            const int at = queue.front();
            queue.pop_front();
            ++c.size[id];
            const int x = at % r.width, y = at / r.width;
            if (x == 0 || y == 0 || x == r.width - 1 || y == r.height - 1) c.border[id] = true;
            const int next[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
            for (const auto& q : next) {
                if (q[0] < 0 || q[1] < 0 || q[0] >= r.width || q[1] >= r.height) continue;
                const int k = q[1] * r.width + q[0];
                if (r.cells[k] == value && c.label[k] < 0) {
                    c.label[k] = id;
                    queue.push_back(k);
                }
            }
        }
    }
    return c;
}

// Directed cell edges with the occupied cell on their left, linked into rings (grid-corner
// coordinates). At a corner shared by two diagonal cells the ring turns left, which keeps
// diagonal neighbours apart (4-connected parts).
std::vector<std::vector<Point2>> traceRings(const Raster& r) {
    struct Edge {
        std::int64_t from, to;
        int dir;  // 0 +x, 1 +y, 2 -x, 3 -y
        bool used;
    };
    const std::int64_t stride = r.width + 1;
    auto corner = [&](int x, int y) { return static_cast<std::int64_t>(y) * stride + x; };
    std::vector<Edge> edges;
    for (int y = 0; y < r.height; ++y) {
        for (int x = 0; x < r.width; ++x) {
            if (!r.at(x, y)) continue;
            if (!r.at(x, y - 1)) edges.push_back({corner(x, y), corner(x + 1, y), 0, false});
            if (!r.at(x + 1, y))
                edges.push_back({corner(x + 1, y), corner(x + 1, y + 1), 1, false});
            if (!r.at(x, y + 1))
                edges.push_back({corner(x + 1, y + 1), corner(x, y + 1), 2, false});
            if (!r.at(x - 1, y)) edges.push_back({corner(x, y + 1), corner(x, y), 3, false});
        }
    }
    std::sort(edges.begin(), edges.end(), [](const Edge& a, const Edge& b) {
        return a.from != b.from ? a.from < b.from : a.dir < b.dir;
    });
    std::vector<std::vector<Point2>> rings;
    for (std::size_t first = 0; first < edges.size(); ++first) {
        if (edges[first].used) continue;
        std::vector<Point2> ring;
        std::size_t e = first;
        int lastDir = -1;
        while (!edges[e].used) {
            edges[e].used = true;
            // Keep only corners where the direction changes.
            if (edges[e].dir != lastDir) {
                ring.push_back({double(edges[e].from % stride), double(edges[e].from / stride)});
            }
            lastDir = edges[e].dir;
            const auto range =
                std::equal_range(edges.begin(), edges.end(), Edge{edges[e].to, 0, 0, false},
                                 [](const Edge& a, const Edge& b) { return a.from < b.from; });
            std::size_t next = edges.size();
            for (auto it = range.first; it != range.second; ++it) {
                if (it->used && static_cast<std::size_t>(it - edges.begin()) != first) continue;
                const auto k = static_cast<std::size_t>(it - edges.begin());
                if (next == edges.size() || it->dir == (lastDir + 1) % 4)
                    next = k;  // a left turn wins
            }
            if (next == edges.size()) break;
            e = next;
        }
        // The start corner may be mid-edge of a straight run: drop it if so.
        if (ring.size() >= 3 && std::abs(cross(ring.back(), ring.front(), ring[1])) == 0)
            ring.erase(ring.begin());
        if (ring.size() >= 3) rings.push_back(std::move(ring));
    }
    return rings;
}

double segmentDistance(const Point2& p, const Point2& a, const Point2& b) {
    const double dx = b[0] - a[0], dy = b[1] - a[1], len2 = dx * dx + dy * dy;
    double t = len2 > 0 ? ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    return std::hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
}

void douglasPeucker(const std::vector<Point2>& pts, std::size_t lo, std::size_t hi, double tol,
                    std::vector<bool>& keep) {
    if (hi <= lo + 1) return;
    double worst = -1;
    std::size_t at = lo;
    for (std::size_t i = lo + 1; i < hi; ++i) {
        const double d = segmentDistance(pts[i], pts[lo], pts[hi % pts.size()]);
        if (d > worst) {
            worst = d;
            at = i;
        }
    }
    if (worst > tol) {
        keep[at] = true;
        douglasPeucker(pts, lo, at, tol, keep);
        douglasPeucker(pts, at, hi, tol, keep);
    }
}

// Closed-ring Douglas-Peucker between the ring's lowest corner and the corner farthest from it.
std::vector<Point2> simplifyRing(const std::vector<Point2>& ring, double tol) {
    const std::size_t n = ring.size();
    if (n <= 3) return ring;
    std::size_t a = 0;
    for (std::size_t i = 1; i < n; ++i) {
        if (ring[i] < ring[a]) a = i;
    }
    std::vector<Point2> rot(ring.begin() + static_cast<std::ptrdiff_t>(a), ring.end());
    rot.insert(rot.end(), ring.begin(), ring.begin() + static_cast<std::ptrdiff_t>(a));
    std::size_t b = 1;
    for (std::size_t i = 1; i < n; ++i) {
        if (std::hypot(rot[i][0] - rot[0][0], rot[i][1] - rot[0][1]) >
            std::hypot(rot[b][0] - rot[0][0], rot[b][1] - rot[0][1])) {
            b = i;
        }
    }
    std::vector<bool> keep(n, false);
    keep[0] = keep[b] = true;
    douglasPeucker(rot, 0, b, tol, keep);
    douglasPeucker(rot, b, n, tol, keep);
    std::vector<Point2> out;
    for (std::size_t i = 0; i < n; ++i) {
        if (keep[i]) out.push_back(rot[i]);
    }
    return out.size() >= 3 ? out : ring;
}

// Points of the raster's cells, for edge refinement: cell k holds ids[start[k], start[k+1]).
struct CellPoints {
    std::vector<std::uint32_t> start, ids;
};

// The line that the edge from a to b moves to (see fitEdges), as its unit normal (away from
// the occupied side) and its level along that normal.
std::pair<Point2, double> fitEdge(const Point2& a, const Point2& b, const std::vector<Point2>& uv,
                                  const CellPoints& cp, const Raster& r, const Point2& g0,
                                  double cell) {
    const double len = std::hypot(b[0] - a[0], b[1] - a[1]);
    Point2 t{(b[0] - a[0]) / len, (b[1] - a[1]) / len};
    // An edge within a cell and a half of a raster axis over its length runs along it:
    // the tilt is the trace's staircase, not the data's.
    const double snap = std::sin(std::atan2(1.5 * cell, len));
    const bool axial = std::abs(t[0]) < snap || std::abs(t[1]) < snap;
    if (std::abs(t[0]) < snap) t = {0.0, t[1] > 0 ? 1.0 : -1.0};
    if (std::abs(t[1]) < snap) t = {t[0] > 0 ? 1.0 : -1.0, 0.0};
    const Point2 m{t[1], -t[0]};  // right of the edge: away from the occupied side
    const double margin = len > 3 * cell ? 0.15 * len : 0.0;
    // Eight slices: long ones put their outermost point close to the true edge (the gap
    // shrinks with the slice's length), and eight tops still fit a line.
    const std::size_t slices = 8;
    const double sliceLength = (len - 2 * margin) / slices;
    std::vector<double> top(slices, -INFINITY), at(slices, 0.0);
    const int x0 = std::max(0, static_cast<int>((std::min(a[0], b[0]) - g0[0]) / cell) - 2);
    const int x1 =
        std::min(r.width - 1, static_cast<int>((std::max(a[0], b[0]) - g0[0]) / cell) + 2);
    const int y0 = std::max(0, static_cast<int>((std::min(a[1], b[1]) - g0[1]) / cell) - 2);
    const int y1 =
        std::min(r.height - 1, static_cast<int>((std::max(a[1], b[1]) - g0[1]) / cell) + 2);
    // Visits the points in the cells around the edge, away from its corners, with their
    // position along it and their distance out of the occupied side.
    auto alongEdge = [&](const auto& visit) {
        for (int y = y0; y <= y1; ++y) {
            for (int x = x0; x <= x1; ++x) {
                const std::size_t k = static_cast<std::size_t>(y) * r.width + x;
                for (std::uint32_t e = cp.start[k]; e < cp.start[k + 1]; ++e) {
                    const Point2& p = uv[cp.ids[e]];
                    const double along = (p[0] - a[0]) * t[0] + (p[1] - a[1]) * t[1];
                    if (along >= margin && along <= len - margin) {
                        visit(along, (p[0] - a[0]) * m[0] + (p[1] - a[1]) * m[1]);
                    }
                }
            }
        }
    };
    alongEdge([&](double along, double out) {
        if (out < -2 * cell || out > cell) return;
        const auto slice =
            std::min(slices - 1, static_cast<std::size_t>((along - margin) / sliceLength));
        if (out > top[slice]) {
            top[slice] = out;
            at[slice] = along;
        }
    });
    // out = alpha + beta * along through the slices' tops.
    double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (std::size_t k = 0; k < slices; ++k) {
        if (!std::isfinite(top[k])) continue;
        sw += 1;
        sx += at[k];
        sy += top[k];
        sxx += at[k] * at[k];
        sxy += at[k] * top[k];
    }
    double alpha = -0.5 * cell, beta = 0.0;
    const double varX = sw * sxx - sx * sx;
    if (!axial && sw >= 2 && varX > 1e-12 * sw * sw * cell * cell) {
        beta = std::clamp((sw * sxy - sx * sy) / varX, -0.2, 0.2);
        alpha = (sy - beta * sx) / sw;
    } else if (sw >= 1) {
        alpha = sy / sw;
    }
    // The outermost point of a slice falls short of the true edge by 1 / (density x slice
    // length) on average (uniform samples): add that, with the density of the two cells
    // inside the fitted line.
    if (sw > 0) {
        std::size_t inside = 0;
        alongEdge([&](double along, double out) {
            const double below = out - (alpha + beta * along);
            inside += below <= 0 && below > -2 * cell;
        });
        if (inside > 0)
            alpha += std::min(cell,
                              2 * cell * static_cast<double>(slices) / static_cast<double>(inside));
    }
    // The fitted line through a + alpha m with direction t + beta m.
    const double tl = std::hypot(1.0, beta);
    const Point2 dir{(t[0] + beta * m[0]) / tl, (t[1] + beta * m[1]) / tl};
    const Point2 normal{dir[1], -dir[0]};
    return {normal, normal[0] * (a[0] + alpha * m[0]) + normal[1] * (a[1] + alpha * m[1])};
}

// Moves each edge of a traced ring (plane units) onto the data: along the edge, away from its
// corners, the outermost point of each of eight slices within two cells inside to one cell
// outside of the edge. An edge along a raster axis moves to their mean; any other is replaced
// by a least-squares line through them (a traced edge runs up to a cell outside the data, and
// simplification can tilt it by a cell). An edge without such points moves half a cell in,
// the traced edge's mean bias. Corners are the neighbouring lines' intersections.
std::vector<Point2> fitEdges(const std::vector<Point2>& ring, const std::vector<Point2>& uv,
                             const CellPoints& cp, const Raster& r, const Point2& g0, double cell) {
    const std::size_t n = ring.size();
    std::vector<Point2> normal(n);
    std::vector<double> level(n);
    for (std::size_t i = 0; i < n; ++i)
        std::tie(normal[i], level[i]) = fitEdge(ring[i], ring[(i + 1) % n], uv, cp, r, g0, cell);
    std::vector<Point2> out(n);
    for (std::size_t i = 0; i < n; ++i) {
        const std::size_t j = (i + n - 1) % n;  // the edge ending at corner i
        const double det = normal[j][0] * normal[i][1] - normal[j][1] * normal[i][0];
        if (std::abs(det) < 1e-9) {
            const double move = level[i] - (normal[i][0] * ring[i][0] + normal[i][1] * ring[i][1]);
            out[i] = {ring[i][0] + move * normal[i][0], ring[i][1] + move * normal[i][1]};
        } else {
            out[i] = {(level[j] * normal[i][1] - level[i] * normal[j][1]) / det,
                      (normal[j][0] * level[i] - normal[i][0] * level[j]) / det};
        }
    }
    return out;
}

bool insideRing(const Point2& p, const std::vector<Point2>& ring) {
    bool in = false;
    for (std::size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
        const Point2 &a = ring[i], &b = ring[j];
        if ((a[1] > p[1]) != (b[1] > p[1]) &&
            p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0])
            in = !in;
    }
    return in;
}

// Convex hull (Andrew's monotone chain), counter-clockwise.
std::vector<Point2> convexHull(std::vector<Point2> pts) {
    std::sort(pts.begin(), pts.end());
    pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
    if (pts.size() < 3) return pts;
    std::vector<Point2> hull(2 * pts.size());
    std::size_t k = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
        while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
        hull[k++] = pts[i];
    }
    for (std::size_t i = pts.size() - 1, lower = k + 1; i-- > 0;) {
        while (k >= lower && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
        hull[k++] = pts[i];
    }
    hull.resize(k - 1);
    return hull;
}

// The direction, as an angle from the u axis, of the longer side of the points' smallest-area
// enclosing rectangle (one of its sides lies on a hull edge): buildings' outlines then run
// along the raster's rows and columns.
double boxAngle(const std::vector<Point2>& pts) {
    const std::vector<Point2> hull = convexHull(pts);
    if (hull.size() < 3) return 0.0;
    double bestArea = INFINITY, bestAngle = 0.0;
    for (std::size_t i = 0; i < hull.size(); ++i) {
        const Point2 &a = hull[i], &b = hull[(i + 1) % hull.size()];
        const double len = std::hypot(b[0] - a[0], b[1] - a[1]);
        if (len == 0) continue;
        const double dx = (b[0] - a[0]) / len, dy = (b[1] - a[1]) / len;
        double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
        for (const Point2& q : hull) {
            const double s = q[0] * dx + q[1] * dy, t = -q[0] * dy + q[1] * dx;
            lo[0] = std::min(lo[0], s);
            hi[0] = std::max(hi[0], s);
            lo[1] = std::min(lo[1], t);
            hi[1] = std::max(hi[1], t);
        }
        const double area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        if (area < bestArea * (1 - 1e-12)) {
            bestArea = area;
            bestAngle = std::atan2(dy, dx) +
                        (hi[0] - lo[0] >= hi[1] - lo[1] ? 0.0 : 0.5 * std::numbers::pi);
        }
    }
    return bestAngle;
}

}  // namespace

namespace {

// The plane's frame: the points' centroid c (local), the unit normal, and in-plane axes u, v
// along the longer side of the points' smallest enclosing rectangle.
struct PlaneAxes {
    double c[3] = {0, 0, 0};
    Vec3d u, v, nrm;
    Point2 uv(const Vec3f& p) const {
        const double d[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
        return Point2{d[0] * u[0] + d[1] * u[1] + d[2] * u[2],
                      d[0] * v[0] + d[1] * v[1] + d[2] * v[2]};
    }
};

PlaneAxes planeAxes(std::span<const Vec3f> positions, const Vec3d& normal) {
    PlaneAxes ax;
    const double nl = std::hypot(normal[0], normal[1], normal[2]);
    const Vec3d nrm{normal[0] / nl, normal[1] / nl, normal[2] / nl};
    double* c = ax.c;
    for (const Vec3f& p : positions) {
        for (int a = 0; a < 3; ++a) c[a] += p[a];
    }
    for (int a = 0; a < 3; ++a) c[a] /= static_cast<double>(positions.size());
    // Any in-plane pair, then turned to the points' principal in-plane axis.
    Vec3d e1 = std::abs(nrm[0]) < 0.9 ? Vec3d{1, 0, 0} : Vec3d{0, 1, 0};
    const double proj = e1[0] * nrm[0] + e1[1] * nrm[1] + e1[2] * nrm[2];
    e1 = {e1[0] - proj * nrm[0], e1[1] - proj * nrm[1], e1[2] - proj * nrm[2]};
    const double l1 = std::hypot(e1[0], e1[1], e1[2]);
    e1 = {e1[0] / l1, e1[1] / l1, e1[2] / l1};
    Vec3d e2{nrm[1] * e1[2] - nrm[2] * e1[1], nrm[2] * e1[0] - nrm[0] * e1[2],
             nrm[0] * e1[1] - nrm[1] * e1[0]};
    ax.u = e1;
    ax.v = e2;
    std::vector<Point2> flat(positions.size());
    for (std::size_t i = 0; i < positions.size(); ++i) flat[i] = ax.uv(positions[i]);
    const double theta = boxAngle(flat);
    ax.u = {std::cos(theta) * e1[0] + std::sin(theta) * e2[0],
            std::cos(theta) * e1[1] + std::sin(theta) * e2[1],
            std::cos(theta) * e1[2] + std::sin(theta) * e2[2]};
    ax.v = {nrm[1] * ax.u[2] - nrm[2] * ax.u[1], nrm[2] * ax.u[0] - nrm[0] * ax.u[2],
            nrm[0] * ax.u[1] - nrm[1] * ax.u[0]};
    ax.nrm = nrm;
    return ax;
}

// The occupancy raster of the points' plane coordinates, cells of s.cellSize with its lower
// corner at g0: closed by s.closeCells, holes under s.minHoleCells filled, parts under
// s.minPartCells dropped.
Raster rasterize(const std::vector<Point2>& uv, const OutlineSettings& s, Point2& g0) {
    Point2 lo{INFINITY, INFINITY}, hi{-INFINITY, -INFINITY};
    for (const Point2& q : uv) {
        for (int a = 0; a < 2; ++a) {
            lo[a] = std::min(lo[a], q[a]);
            hi[a] = std::max(hi[a], q[a]);
        }
    }
    const double cell = s.cellSize;
    const int margin = std::max(0, s.closeCells) + 2;
    g0 = {lo[0] - 0.5 * cell - margin * cell, lo[1] - 0.5 * cell - margin * cell};
    const double w = std::ceil((hi[0] - g0[0]) / cell) + margin + 1,
                 h = std::ceil((hi[1] - g0[1]) / cell) + margin + 1;
    if (w * h > double(1 << 28))
        throw InputError("polygons: the raster would exceed 2^28 cells; raise the cell size");
    Raster r;
    r.width = static_cast<int>(w);
    r.height = static_cast<int>(h);
    r.cells.assign(static_cast<std::size_t>(r.width) * static_cast<std::size_t>(r.height), 0);
    for (const Point2& q : uv) {
        const int x = static_cast<int>((q[0] - g0[0]) / cell),
                  y = static_cast<int>((q[1] - g0[1]) / cell);
        r.cells[static_cast<std::size_t>(y) * r.width + x] = 1;
    }
    morph(r, s.closeCells, true);
    morph(r, s.closeCells, false);
    const Components empty = components(r, 0);
    for (std::size_t k = 0; k < r.cells.size(); ++k) {
        const auto id = static_cast<std::size_t>(empty.label[k]);
        if (!r.cells[k] && !empty.border[id] &&
            static_cast<double>(empty.size[id]) < s.minHoleCells)
            r.cells[k] = 1;
    }
    const Components full = components(r, 1);
    for (std::size_t k = 0; k < r.cells.size(); ++k) {
        if (r.cells[k] && static_cast<double>(full.size[static_cast<std::size_t>(full.label[k])]) <
                              s.minPartCells) {
            r.cells[k] = 0;
        }
    }
    return r;
}

// The points of each raster cell.
CellPoints cellPoints(const std::vector<Point2>& uv, const Raster& r, const Point2& g0,
                      double cell) {
    CellPoints cp;
    cp.start.assign(r.cells.size() + 1, 0);
    std::vector<std::size_t> cellOf(uv.size());
    for (std::size_t i = 0; i < uv.size(); ++i) {
        cellOf[i] = static_cast<std::size_t>((uv[i][1] - g0[1]) / cell) * r.width +
                    static_cast<std::size_t>((uv[i][0] - g0[0]) / cell);
        ++cp.start[cellOf[i] + 1];
    }
    for (std::size_t k = 0; k < r.cells.size(); ++k) cp.start[k + 1] += cp.start[k];
    cp.ids.resize(uv.size());
    std::vector<std::uint32_t> at(cp.start.begin(), cp.start.end() - 1);
    for (std::size_t i = 0; i < uv.size(); ++i)
        cp.ids[at[cellOf[i]]++] = static_cast<std::uint32_t>(i);
    return cp;
}

// The raster's rings, simplified, in plane units, fitted to the data, as polygons: outer
// rings largest first, each hole in the smallest outer ring around it.
std::vector<Polygon2> tracePolygons(const Raster& r, const std::vector<Point2>& uv,
                                    const Point2& g0, const OutlineSettings& s) {
    const double cell = s.cellSize;
    const CellPoints cp = cellPoints(uv, r, g0, cell);
    const double tol = (s.tolerance > 0 ? s.tolerance : cell) / cell;
    std::vector<std::vector<Point2>> outers, holes;
    for (auto& ring : traceRings(r)) {
        std::vector<Point2> simple = simplifyRing(ring, tol);
        for (Point2& p : simple) p = {g0[0] + p[0] * cell, g0[1] + p[1] * cell};
        simple = fitEdges(simple, uv, cp, r, g0, cell);
        (signedArea(simple) > 0 ? outers : holes).push_back(std::move(simple));
    }
    std::sort(outers.begin(), outers.end(),
              [](const auto& a, const auto& b) { return signedArea(a) > signedArea(b); });
    std::vector<Polygon2> polygons(outers.size());
    for (std::size_t k = 0; k < outers.size(); ++k) polygons[k].outer = std::move(outers[k]);
    for (auto& hole : holes) {
        std::size_t owner = polygons.size();
        for (std::size_t k = 0; k < polygons.size(); ++k) {
            if (insideRing(hole.front(), polygons[k].outer)) owner = k;
        }
        if (owner < polygons.size()) polygons[owner].holes.push_back(std::move(hole));
    }
    return polygons;
}

// The outline's area and its polygons as triangles, in the frame's axes.
void meshPolygons(PlanarOutline& out, const PlaneAxes& ax) {
    const Vec3d &u = ax.u, &v = ax.v, &nrm = ax.nrm;
    out.mesh.origin = out.frame.origin;
    for (const Polygon2& poly : out.polygons) {
        out.area += signedArea(poly.outer);
        for (const auto& hole : poly.holes) out.area += signedArea(hole);
        const auto first = static_cast<std::uint32_t>(out.mesh.positions.size());
        auto addVertex = [&](const Point2& p) {
            out.mesh.positions.push_back({static_cast<float>(p[0] * u[0] + p[1] * v[0]),
                                          static_cast<float>(p[0] * u[1] + p[1] * v[1]),
                                          static_cast<float>(p[0] * u[2] + p[1] * v[2])});
            out.mesh.normals.push_back({static_cast<float>(nrm[0]), static_cast<float>(nrm[1]),
                                        static_cast<float>(nrm[2])});
        };
        for (const Point2& p : poly.outer) addVertex(p);
        for (const auto& hole : poly.holes) {
            for (const Point2& p : hole) addVertex(p);
        }
        for (const auto& t : triangulatePolygon(poly))
            out.mesh.triangles.push_back({first + t[0], first + t[1], first + t[2]});
    }
}

}  // namespace

PlanarOutline outlinePlanarPoints(std::span<const Vec3f> positions, const Vec3d& origin,
                                  const Vec3d& normal, const OutlineSettings& s) {
    if (!(s.cellSize > 0)) throw InputError("polygons: the cell size must be > 0");
    PlanarOutline out;
    if (positions.empty()) return out;
    const PlaneAxes ax = planeAxes(positions, normal);
    out.frame = {
        {origin[0] + ax.c[0], origin[1] + ax.c[1], origin[2] + ax.c[2]}, ax.u, ax.v, ax.nrm};
    std::vector<Point2> uv(positions.size());
    for (std::size_t i = 0; i < positions.size(); ++i) uv[i] = ax.uv(positions[i]);
    Point2 g0;
    const Raster r = rasterize(uv, s, g0);
    out.polygons = tracePolygons(r, uv, g0, s);
    meshPolygons(out, ax);
    return out;
}

}  // namespace vdbrecon
