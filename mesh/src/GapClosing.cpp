// Closing small gaps (see GapClosing.h for the rules). Pass 1 finds, per part, the components
// (union-find over the part's vertices), the boundary edges and the small components; decide()
// joins the components through the shared vertices, cancels the boundary edges that two parts
// share along their seam, removes the fragments and traces the loops that are left.
#include "vdbrecon/mesh/GapClosing.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

#include "DisjointSets.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon {

namespace {

using DisjointSets = detail::DisjointSets<std::uint32_t>;

// A 64-bit mix (the finalizer of splitmix64): the per-vertex sums below cancel exactly for
// every edge that has its reverse, and a boundary edge leaves a term that is zero only by a
// 2^-64 chance.
inline std::uint64_t mix(std::uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

struct BoundaryEdge {
    std::uint64_t from, to;
    std::uint32_t node;  // the component node of its part
    std::int32_t segment;
};

struct VertexRecord {
    std::uint64_t id;
    Vec3d world;
    Vec3f normal;
};

// A part's component of at most fragmentTriangles triangles: a fragment when the whole
// component it belongs to is that small.
struct SmallComponent {
    std::uint32_t part, node;
    std::vector<std::uint32_t> triangles, vertices;  // local
    std::vector<std::uint64_t> ids;                  // the vertices' numbers
};

// The length of a box's diagonal; 0 for an empty one.
double diagonal(const std::array<Vec3d, 2>& box) {
    double d2 = 0.0;
    for (int a = 0; a < 3; ++a) {
        const double d = box[1][a] - box[0][a];
        if (!(d >= 0.0)) return 0.0;
        d2 += d * d;
    }
    return std::sqrt(d2);
}

struct Fill {
    std::vector<std::uint64_t> loop;  // the loop's vertices in order; edge i runs i -> i + 1
    std::vector<std::int32_t> segments;
    Vec3d centre;
    Vec3f normal;
};

// Removes the listed vertices and triangles (ascending local indices) from @p mesh in place,
// keeping the order of the rest; the triangles left must not use a removed vertex.
void removeListed(TriangleMesh& mesh, const std::vector<std::uint32_t>& vertices,
                  const std::vector<std::uint32_t>& triangles) {
    if (vertices.empty() && triangles.empty()) return;
    const bool normals = !mesh.normals.empty(), segments = !mesh.segments.empty();
    std::vector<std::uint32_t> to(mesh.vertexCount());
    std::size_t d = 0, kept = 0;
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        if (d < vertices.size() && vertices[d] == v) {
            ++d;
            continue;
        }
        to[v] = static_cast<std::uint32_t>(kept);
        mesh.positions[kept] = mesh.positions[v];
        if (normals) mesh.normals[kept] = mesh.normals[v];
        ++kept;
    }
    mesh.positions.resize(kept);
    if (normals) mesh.normals.resize(kept);
    d = 0;
    kept = 0;
    for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
        if (d < triangles.size() && triangles[d] == t) {
            ++d;
            continue;
        }
        const auto tri = mesh.triangles[t];
        mesh.triangles[kept] = {to[tri[0]], to[tri[1]], to[tri[2]]};
        if (segments) mesh.segments[kept] = mesh.segments[t];
        ++kept;
    }
    mesh.triangles.resize(kept);
    if (segments) mesh.segments.resize(kept);
}

}  // namespace

struct GapCloser::Impl {
    GapSettings settings;
    DisjointSets nodes;
    std::vector<std::uint64_t> nodeTriangles;
    std::vector<std::array<Vec3d, 2>> nodeBox;  ///< per node, the bounds of its vertices
    std::unordered_map<std::uint64_t, std::uint32_t> sharedNode;
    std::vector<BoundaryEdge> edges;
    std::vector<VertexRecord> records;
    std::vector<SmallComponent> small;
    std::size_t parts = 0;
    bool decided = false;
    // Decisions.
    std::vector<std::uint64_t> dropped;  // vertex numbers, ascending
    std::vector<std::vector<std::uint32_t>> dropTriangles, dropVertices;  // per part, ascending
    std::vector<Fill> fills;
    GapStats stats;

    std::uint64_t renumber(std::uint64_t id) const {
        return id - static_cast<std::uint64_t>(
                        std::lower_bound(dropped.begin(), dropped.end(), id) - dropped.begin());
    }
    const VertexRecord& record(std::uint64_t id) const {
        return *std::lower_bound(records.begin(), records.end(), id,
                                 [](const VertexRecord& r, std::uint64_t v) { return r.id < v; });
    }
};

namespace {

// Whether every triangle of the fan from @p centre over the rim @p loop has an area: the
// sine of its angle at the centre above 1e-6, so that its float corners do not fall on one
// line either. @p world gives a vertex's position by its id.
template <typename World>
bool fanHasArea(const Vec3d& centre, const std::vector<std::uint64_t>& loop, World world) {
    for (std::size_t k = 0; k < loop.size(); ++k) {
        const Vec3d& p = world(loop[k]);
        const Vec3d& q = world(loop[(k + 1) % loop.size()]);
        const Vec3d a{p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]};
        const Vec3d b{q[0] - centre[0], q[1] - centre[1], q[2] - centre[2]};
        const Vec3d n{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0]};
        const double n2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
        const double a2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
        const double b2 = b[0] * b[0] + b[1] * b[1] + b[2] * b[2];
        if (!(n2 > 1e-12 * a2 * b2)) return false;
    }
    return true;
}

}  // namespace

GapCloser::GapCloser(const GapSettings& settings) : mImpl(std::make_unique<Impl>()) {
    mImpl->settings = settings;
}

GapCloser::~GapCloser() = default;

const GapStats& GapCloser::stats() const {
    return mImpl->stats;
}

void GapCloser::scan(const TriangleMesh& part, std::span<const std::uint64_t> index,
                     std::span<const std::uint32_t> shared) {
    Impl& m = *mImpl;
    if (m.decided) throw InputError("gap closing: scan() after decide()");
    if (!index.empty() && index.size() != part.vertexCount())
        throw InputError("gap closing: one number per vertex is required");
    const std::size_t V = part.vertexCount();
    const auto& tris = part.triangles;
    auto id = [&](std::size_t v) { return index.empty() ? std::uint64_t{v} : index[v]; };
    // Boundary edges first: a vertex whose outgoing and incoming edges do not pair up leaves a
    // non-zero sum; only edges between two such vertices are looked at one by one.
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed;  // (u << 32 | v, triangle)
    {
        std::vector<std::uint64_t> sum(V, 0);
        for (const auto& t : tris) {
            for (int e = 0; e < 3; ++e) {
                const std::uint32_t u = t[e], v = t[(e + 1) % 3];
                sum[u] += mix(v);
                sum[v] -= mix(u);
            }
        }
        for (std::size_t t = 0; t < tris.size(); ++t) {
            for (int e = 0; e < 3; ++e) {
                const std::uint32_t u = tris[t][e], v = tris[t][(e + 1) % 3];
                if (sum[u] != 0 && sum[v] != 0)
                    keyed.emplace_back((std::uint64_t{u} << 32) | v, static_cast<std::uint32_t>(t));
            }
        }
    }
    std::sort(keyed.begin(), keyed.end());
    // Components of the part, numbered in the order of their least vertex (each set's root is
    // its least vertex, met first).
    std::vector<std::uint32_t> comp(V);
    std::uint32_t comps = 0;
    {
        DisjointSets local;
        local.grow(V);
        for (const auto& t : tris) {
            local.unite(t[0], t[1]);
            local.unite(t[0], t[2]);
        }
        for (std::size_t v = 0; v < V; ++v) {
            const std::uint32_t r = local.find(static_cast<std::uint32_t>(v));
            comp[v] = r == v ? comps++ : comp[r];
        }
    }
    const std::uint32_t base = static_cast<std::uint32_t>(m.nodes.parent.size());
    m.nodes.grow(comps);
    m.nodeTriangles.resize(m.nodeTriangles.size() + comps, 0);
    std::vector<std::uint32_t> count(comps, 0);
    for (const auto& t : tris) ++count[comp[t[0]]];
    for (std::uint32_t c = 0; c < comps; ++c) m.nodeTriangles[base + c] = count[c];
    const double inf = std::numeric_limits<double>::infinity();
    m.nodeBox.resize(m.nodeBox.size() + comps, {Vec3d{inf, inf, inf}, Vec3d{-inf, -inf, -inf}});
    for (std::size_t v = 0; v < V; ++v) {
        auto& box = m.nodeBox[base + comp[v]];
        const Vec3d w = part.world(static_cast<std::uint32_t>(v));
        for (int a = 0; a < 3; ++a) {
            box[0][a] = std::min(box[0][a], w[a]);
            box[1][a] = std::max(box[1][a], w[a]);
        }
    }
    for (const std::uint32_t s : shared) {
        const auto [it, fresh] = m.sharedNode.try_emplace(id(s), base + comp[s]);
        if (!fresh) m.nodes.unite(it->second, base + comp[s]);
    }
    // The small components, with their triangles and vertices.
    std::vector<std::int32_t> smallOf(comps, -1);
    const std::size_t firstSmall = m.small.size();
    for (std::uint32_t c = 0; c < comps; ++c) {
        if (count[c] > m.settings.fragmentTriangles &&
            diagonal(m.nodeBox[base + c]) > m.settings.fragmentSize)
            continue;
        smallOf[c] = static_cast<std::int32_t>(m.small.size());
        m.small.push_back({static_cast<std::uint32_t>(m.parts), base + c, {}, {}, {}});
    }
    if (m.small.size() > firstSmall) {
        for (std::size_t t = 0; t < tris.size(); ++t) {
            const std::int32_t s = smallOf[comp[tris[t][0]]];
            if (s >= 0) m.small[s].triangles.push_back(static_cast<std::uint32_t>(t));
        }
        for (std::size_t v = 0; v < V; ++v) {
            const std::int32_t s = smallOf[comp[v]];
            if (s < 0) continue;
            m.small[s].vertices.push_back(static_cast<std::uint32_t>(v));
            m.small[s].ids.push_back(id(v));
        }
    }
    auto has = [&](std::uint64_t key) {
        auto it = std::lower_bound(keyed.begin(), keyed.end(), std::make_pair(key, 0u));
        return it != keyed.end() && it->first == key;
    };
    const bool normals = !part.normals.empty();
    for (const auto& [key, t] : keyed) {
        const std::uint32_t u = static_cast<std::uint32_t>(key >> 32),
                            v = static_cast<std::uint32_t>(key);
        if (has((std::uint64_t{v} << 32) | u)) continue;
        const std::int32_t segment = part.segments.empty() ? -1 : part.segments[t];
        m.edges.push_back({id(u), id(v), base + comp[u], segment});
        for (const std::uint32_t w : {u, v}) {
            m.records.push_back(
                {id(w), part.world(w), normals ? part.normals[w] : Vec3f{0.0f, 0.0f, 0.0f}});
        }
    }
    ++m.parts;
}

void GapCloser::decide() {
    Impl& m = *mImpl;
    if (m.decided) return;
    m.decided = true;
    const GapSettings& s = m.settings;
    std::vector<std::uint64_t> total(m.nodes.parent.size(), 0);
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<std::array<Vec3d, 2>> box(total.size(),
                                          {Vec3d{inf, inf, inf}, Vec3d{-inf, -inf, -inf}});
    for (std::uint32_t n = 0; n < total.size(); ++n) {
        const std::uint32_t r = m.nodes.find(n);
        total[r] += m.nodeTriangles[n];
        for (int a = 0; a < 3; ++a) {
            box[r][0][a] = std::min(box[r][0][a], m.nodeBox[n][0][a]);
            box[r][1][a] = std::max(box[r][1][a], m.nodeBox[n][1][a]);
        }
    }
    auto isFragment = [&](std::uint32_t node) {
        const std::uint32_t r = m.nodes.find(node);
        return total[r] <= s.fragmentTriangles || diagonal(box[r]) <= s.fragmentSize;
    };
    // Fragments.
    m.dropTriangles.assign(m.parts, {});
    m.dropVertices.assign(m.parts, {});
    std::vector<std::uint32_t> fragmentRoots;
    for (const SmallComponent& c : m.small) {
        if (!isFragment(c.node)) continue;
        fragmentRoots.push_back(m.nodes.find(c.node));
        auto& t = m.dropTriangles[c.part];
        auto& v = m.dropVertices[c.part];
        t.insert(t.end(), c.triangles.begin(), c.triangles.end());
        v.insert(v.end(), c.vertices.begin(), c.vertices.end());
        m.dropped.insert(m.dropped.end(), c.ids.begin(), c.ids.end());
    }
    m.small.clear();
    for (auto* list : {&m.dropTriangles, &m.dropVertices}) {
        for (auto& l : *list) std::sort(l.begin(), l.end());
    }
    std::sort(m.dropped.begin(), m.dropped.end());
    m.dropped.erase(std::unique(m.dropped.begin(), m.dropped.end()), m.dropped.end());
    std::sort(fragmentRoots.begin(), fragmentRoots.end());
    fragmentRoots.erase(std::unique(fragmentRoots.begin(), fragmentRoots.end()),
                        fragmentRoots.end());
    // Unreferenced vertices go as well, but are not counted as fragments.
    for (const std::uint32_t r : fragmentRoots) {
        m.stats.fragments += total[r] > 0;
        m.stats.fragmentTriangles += total[r];
    }

    // Boundary edges: those two parts share along a seam come once each way and cancel.
    auto byEnds = [](const BoundaryEdge& a, const BoundaryEdge& b) {
        return a.from != b.from ? a.from < b.from : a.to < b.to;
    };
    std::sort(m.edges.begin(), m.edges.end(), byEnds);
    auto find = [&](std::uint64_t from, std::uint64_t to) {
        const BoundaryEdge key{from, to, 0, 0};
        auto it = std::lower_bound(m.edges.begin(), m.edges.end(), key, byEnds);
        return it != m.edges.end() && it->from == from && it->to == to;
    };
    std::vector<BoundaryEdge> open;
    for (const BoundaryEdge& e : m.edges) {
        if (!find(e.to, e.from) && !isFragment(e.node)) open.push_back(e);
    }
    m.edges = std::move(open);
    std::sort(m.records.begin(), m.records.end(),
              [](const VertexRecord& a, const VertexRecord& b) { return a.id < b.id; });
    m.records.erase(
        std::unique(m.records.begin(), m.records.end(),
                    [](const VertexRecord& a, const VertexRecord& b) { return a.id == b.id; }),
        m.records.end());

    // Loops. Edges are sorted by their start; a vertex that starts or ends two makes its
    // loops not simple.
    const std::vector<BoundaryEdge>& E = m.edges;
    std::vector<std::uint64_t> ends(E.size());
    for (std::size_t i = 0; i < E.size(); ++i) ends[i] = E[i].to;
    std::sort(ends.begin(), ends.end());
    auto startsOne = [&](std::uint64_t v, std::size_t& at) {
        const BoundaryEdge key{v, 0, 0, 0};
        auto it = std::lower_bound(E.begin(), E.end(), key, byEnds);
        if (it == E.end() || it->from != v) return false;
        at = static_cast<std::size_t>(it - E.begin());
        return at + 1 == E.size() || E[at + 1].from != v;
    };
    auto endsOne = [&](std::uint64_t v) {
        auto r = std::equal_range(ends.begin(), ends.end(), v);
        return r.second - r.first == 1;
    };
    std::vector<std::uint8_t> seen(E.size(), 0);
    for (std::size_t first = 0; first < E.size(); ++first) {
        if (seen[first]) continue;
        std::vector<std::size_t> loop;
        bool simple = true;
        std::size_t e = first;
        while (!seen[e]) {
            seen[e] = 1;
            loop.push_back(e);
            simple &= endsOne(E[e].from);
            std::size_t next = 0;
            if (!startsOne(E[e].to, next)) {
                simple = false;
                break;
            }
            e = next;
        }
        simple &= e == first;
        if (!simple || loop.size() < 3) {
            ++m.stats.loopsLeft;
            m.stats.boundaryEdgesLeft += loop.size();
            continue;
        }
        double perimeter = 0;
        for (const std::size_t i : loop) {
            const Vec3d& a = m.record(E[i].from).world;
            const Vec3d& b = m.record(E[i].to).world;
            perimeter += std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                                   (a[2] - b[2]) * (a[2] - b[2]));
        }
        const std::uint64_t triangles = total[m.nodes.find(E[first].node)];
        if (!(perimeter <= s.holePerimeter) ||
            triangles < std::uint64_t{s.trianglesPerHoleEdge} * loop.size()) {
            ++m.stats.loopsLeft;
            m.stats.boundaryEdgesLeft += loop.size();
            continue;
        }
        // The fill: start at the least vertex by position, so that the fill does not depend
        // on how the mesh's vertices are numbered; the centre and normal are summed in the
        // vertices' order by position for the same reason.
        std::size_t start = 0;
        for (std::size_t k = 1; k < loop.size(); ++k) {
            if (m.record(E[loop[k]].from).world < m.record(E[loop[start]].from).world) start = k;
        }
        Fill f;
        std::vector<const VertexRecord*> byPosition;
        for (std::size_t k = 0; k < loop.size(); ++k) {
            const BoundaryEdge& edge = E[loop[(start + k) % loop.size()]];
            f.loop.push_back(edge.from);
            f.segments.push_back(edge.segment);
            byPosition.push_back(&m.record(edge.from));
        }
        std::sort(byPosition.begin(), byPosition.end(),
                  [](const VertexRecord* a, const VertexRecord* b) { return a->world < b->world; });
        Vec3d c{0, 0, 0}, n{0, 0, 0};
        for (const VertexRecord* r : byPosition) {
            for (int a = 0; a < 3; ++a) {
                c[a] += r->world[a];
                n[a] += r->normal[a];
            }
        }
        const double count = static_cast<double>(loop.size());
        const Vec3d mean{c[0] / count, c[1] / count, c[2] / count};
        if (n[0] == 0 && n[1] == 0 && n[2] == 0) {
            // No vertex normals (or they cancel): the fan's own normal, the area vector of the
            // loop run backwards (Newell), as the fan's triangles run it.
            for (std::size_t k = 0; k < f.loop.size(); ++k) {
                const Vec3d& p = m.record(f.loop[k]).world;
                const Vec3d& q = m.record(f.loop[(k + 1) % f.loop.size()]).world;
                const Vec3d a{p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]};
                const Vec3d b{q[0] - mean[0], q[1] - mean[1], q[2] - mean[2]};
                n[0] -= a[1] * b[2] - a[2] * b[1];
                n[1] -= a[2] * b[0] - a[0] * b[2];
                n[2] -= a[0] * b[1] - a[1] * b[0];
            }
        }
        const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        Vec3d unit{0, 0, 0};
        if (length > 0) unit = {n[0] / length, n[1] / length, n[2] / length};
        // The rim lies off the surface's tangent plane at the hole's middle by about
        // kappa r^2 / 2, so their mean does too: lift it back, with the curvature the rim's
        // normals give (kappa = sum (n_i - n) . (p_i - c) / sum |p_i - c|^2, exact on a
        // sphere), the lift at most half the rim's mean radius.
        double bend = 0, spread = 0;
        bool normals = length > 0;
        for (const VertexRecord* r : byPosition) {
            const Vec3f& ni = r->normal;
            normals &= ni[0] != 0 || ni[1] != 0 || ni[2] != 0;
            double d2 = 0;
            for (int a = 0; a < 3; ++a) {
                const double d = r->world[a] - mean[a];
                bend += (ni[a] - unit[a]) * d;
                d2 += d * d;
            }
            spread += d2;
        }
        double lift = 0;
        if (normals && spread > 0) {
            const double meanR2 = spread / count;
            lift = std::clamp(0.5 * (bend / spread) * meanR2, -0.5 * std::sqrt(meanR2),
                              0.5 * std::sqrt(meanR2));
        }
        for (int a = 0; a < 3; ++a) {
            f.centre[a] = mean[a] + lift * unit[a];
            f.normal[a] = static_cast<float>(unit[a]);
        }
        // A rim that spans no area (a slit: its vertices on one line, the centre with them)
        // would be filled with zero-area triangles: it stays open.
        if (!fanHasArea(f.centre, f.loop,
                        [&](std::uint64_t id) -> const Vec3d& { return m.record(id).world; })) {
            ++m.stats.loopsLeft;
            m.stats.boundaryEdgesLeft += loop.size();
            continue;
        }
        ++m.stats.holesFilled;
        m.stats.fillTriangles += loop.size();
        m.fills.push_back(std::move(f));
    }
    std::sort(m.fills.begin(), m.fills.end(), [&](const Fill& a, const Fill& b) {
        return m.record(a.loop.front()).world < m.record(b.loop.front()).world;
    });
}

bool GapCloser::edit(std::size_t p, const TriangleMesh& part, std::span<const std::uint64_t> index,
                     TriangleMesh& out, std::vector<std::uint64_t>& outIndex) const {
    const Impl& m = *mImpl;
    if (!m.decided || p >= m.parts) throw InputError("gap closing: edit() of a part not scanned");
    const auto& dropT = m.dropTriangles[p];
    const auto& dropV = m.dropVertices[p];
    outIndex.clear();
    if (dropT.empty() && dropV.empty()) {
        outIndex.reserve(index.size());
        for (const std::uint64_t id : index) outIndex.push_back(m.renumber(id));
        return false;
    }
    std::size_t d = 0;
    for (std::size_t v = 0; v < index.size(); ++v) {
        if (d < dropV.size() && dropV[d] == v) {
            ++d;
        } else {
            outIndex.push_back(m.renumber(index[v]));
        }
    }
    out = part;
    removeListed(out, dropV, dropT);
    return true;
}

TriangleMesh GapCloser::fills(const Vec3d& origin, std::uint64_t firstNew,
                              std::vector<std::uint64_t>& index) const {
    const Impl& m = *mImpl;
    TriangleMesh f;
    f.origin = origin;
    index.clear();
    auto local = [&](const Vec3d& w) {
        return Vec3f{static_cast<float>(w[0] - origin[0]), static_cast<float>(w[1] - origin[1]),
                     static_cast<float>(w[2] - origin[2])};
    };
    std::uint64_t next = firstNew;
    for (const Fill& fill : m.fills) {
        const std::uint32_t first = static_cast<std::uint32_t>(f.positions.size());
        const std::uint32_t n = static_cast<std::uint32_t>(fill.loop.size());
        for (const std::uint64_t id : fill.loop) {
            const VertexRecord& r = m.record(id);
            f.positions.push_back(local(r.world));
            f.normals.push_back(r.normal);
            index.push_back(m.renumber(id));
        }
        f.positions.push_back(local(fill.centre));
        f.normals.push_back(fill.normal);
        index.push_back(next++);
        for (std::uint32_t i = 0; i < n; ++i) {
            // Loop edge i runs i -> i + 1 in a triangle of the mesh; the fill's triangle runs
            // the other way, so the two agree in orientation.
            f.triangles.push_back({first + (i + 1) % n, first + i, first + n});
            f.segments.push_back(fill.segments[i]);
        }
    }
    return f;
}

std::uint64_t GapCloser::editedVertexCount(std::uint64_t vertices) const {
    return vertices - mImpl->dropped.size() + mImpl->fills.size();
}

GapStats closeGaps(TriangleMesh& mesh, const GapSettings& settings) {
    GapCloser closer(settings);
    closer.scan(mesh, {}, {});
    closer.decide();
    const GapCloser::Impl& m = *closer.mImpl;
    // In place: a copy would double the mesh's memory for a few triangles.
    removeListed(mesh, m.dropVertices[0], m.dropTriangles[0]);
    const bool normals = !mesh.normals.empty(), segments = !mesh.segments.empty();
    const std::uint64_t before = mesh.vertexCount();
    std::vector<std::uint64_t> fillIndex;
    const TriangleMesh f = closer.fills(mesh.origin, before, fillIndex);
    mesh.positions.reserve(before + m.fills.size());
    if (normals) mesh.normals.reserve(before + m.fills.size());
    mesh.triangles.reserve(mesh.triangleCount() + f.triangleCount());
    if (segments) mesh.segments.reserve(mesh.triangleCount() + f.triangleCount());
    std::vector<std::uint32_t> to(f.vertexCount());
    for (std::size_t v = 0; v < f.vertexCount(); ++v) {
        to[v] = static_cast<std::uint32_t>(fillIndex[v]);
        if (fillIndex[v] < before) continue;
        mesh.positions.push_back(f.positions[v]);
        if (normals) mesh.normals.push_back(f.normals[v]);
    }
    for (std::size_t t = 0; t < f.triangleCount(); ++t) {
        const auto& tri = f.triangles[t];
        mesh.triangles.push_back({to[tri[0]], to[tri[1]], to[tri[2]]});
        if (segments) mesh.segments.push_back(f.segments[t]);
    }
    return closer.stats();
}

}  // namespace vdbrecon
