// The splat's step 1b: each point's mean curvature from its neighbours' normals, and whether it
// is isolated (Splat.h states the rules).
#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>
#include <vector>

#include "splat/SplatParts.h"
#include "vdbrecon/base/Parallel.h"

namespace vdbrecon::detail::splat {

namespace {

// A bucket's neighbours within reach, relative to the bucket's cell, as eight-float columns
// (padded with points out of reach): one thread's scratch, reused from bucket to bucket.
struct Neighbours {
    Buffer<float> x, y, z, nx, ny, nz;
    std::size_t size = 0;  // a multiple of 8
    std::vector<const Bucket*> near;

    void reserve(std::size_t n) {
        if (x.size() >= n) return;
        for (Buffer<float>* b : {&x, &y, &z, &nx, &ny, &nz}) b->resize(n);
    }

    // Ends the list after its first k entries, padded to a multiple of eight with points far
    // beyond any radius (weight exactly 0) and a zero normal. Room for 7 more is the caller's.
    void finish(std::size_t k) {
        for (; k % 8 != 0; ++k) {
            x[k] = y[k] = z[k] = 1e4f;
            nx[k] = ny[k] = nz[k] = 0.0f;
        }
        size = k;
    }
};

// Normals at least this close (cosine) are of one side of one surface: the others (the far
// side of a thin part, the other face of a crease) do not bend this point's surface.
constexpr float kSameSide = 0.5f;
// The weight a point's same-side neighbourhood must reach, its own 1 included.
constexpr float kIsolated = 2.0f;
// Samples facing the other way (cosine at most -kSameSide) within kCoincident voxels along a
// point's normal sample the same place as it; it goes when their weight exceeds kOutweighed
// times its same-side weight. At a half, two sides sampled alike both go: kept, they cancel
// into holes and fragments (docs/benchmarks.md, "Choosing the splat's rules").
constexpr float kCoincident = 0.75f;
constexpr float kOutweighed = 0.5f;
// How far (voxels) a point may lie off the surface of its same-side neighbours.
constexpr float kOffSurface = 1.0f;
// Stretches (Splat.h). A point's own stretch comes from its same-side neighbours: 1 where more
// than kSparseNeighbours of them lie within kProbeShare R and they cover the disc around it
// (their tangent spread across their main direction at least kCoverShare of that along it);
// else the least of 1 + j kStretchStep (j = 1, 2, ..., up to the limit) at which they do.
constexpr int kSparseNeighbours = 6;
constexpr float kProbeShare = 0.6f;
constexpr float kCoverShare = 0.2f;
constexpr float kStretchStep = 0.25f;
// Stretches are evened out over regions: the cells within kRegionCells of a point's own cell
// (3 x 3 x 3), weighed by their points; a mean below 1 + kStretchStep / 2 counts as 1.
constexpr int kRegionCells = 1;
// With a core, the noisy stretch goes from 1 to the limit, in steps of kStretchStep, as a
// region's mean spread goes from kCleanSpread to kStretchedSpread (voxels).
constexpr float kStretchedSpread = 0.4f;

// The neighbours of bucket `b` (points of the cells whose bounds lie within `radius` of b's
// bounds along every axis), in the buckets' key order and each bucket's order.
void gatherNeighbours(const Bucket& b, const Buffer<Bucket>& buckets, const LocalPoint* points,
                      float radius, Neighbours& out) {
    const int cell[3] = {keyAxis(b.key, 42), keyAxis(b.key, 21), keyAxis(b.key, 0)};
    int lo[3], hi[3], cells = 1;
    for (int a = 0; a < 3; ++a) {
        lo[a] = (cell[a] * kCellDim + static_cast<int>(std::floor(b.lo[a] - radius))) >> kCellShift;
        hi[a] = (cell[a] * kCellDim + static_cast<int>(std::floor(b.hi[a] + radius))) >> kCellShift;
        cells *= hi[a] - lo[a] + 1;
    }
    if (out.near.size() < static_cast<std::size_t>(cells))
        out.near.resize(static_cast<std::size_t>(cells));
    const int count = bucketsInBox(lo, hi, buckets, out.near.data());
    std::size_t most = 8;
    for (int c = 0; c < count; ++c) most += out.near[c]->end - out.near[c]->begin;
    out.reserve(most);
    std::size_t k = 0;
    const float radius2 = radius * radius;
    for (int c = 0; c < count; ++c) {
        const Bucket& o = *out.near[c];
        float shift[3];
        bool misses = false;
        for (int a = 0; a < 3; ++a) {
            shift[a] = static_cast<float>((keyAxis(o.key, 42 - 21 * a) - cell[a]) * kCellDim);
            misses |=
                o.lo[a] + shift[a] - radius > b.hi[a] || o.hi[a] + shift[a] + radius < b.lo[a];
        }
        if (misses) continue;
        for (std::uint32_t i = o.begin; i < o.end; ++i) {
            const float x = points[i].q[0] + shift[0], y = points[i].q[1] + shift[1],
                        z = points[i].q[2] + shift[2];
            // Only the points within the radius of b's box can be within it of b's points.
            const float gx = std::max({0.0f, b.lo[0] - x, x - b.hi[0]}),
                        gy = std::max({0.0f, b.lo[1] - y, y - b.hi[1]}),
                        gz = std::max({0.0f, b.lo[2] - z, z - b.hi[2]});
            if ((gx * gx + gy * gy) + gz * gz >= radius2) continue;
            out.x[k] = x;
            out.y[k] = y;
            out.z[k] = z;
            out.nx[k] = points[i].n[0];
            out.ny[k] = points[i].n[1];
            out.nz[k] = points[i].n[2];
            ++k;
        }
    }
    out.finish(k);
}

// Neighbours j to j + 7 (Neighbours) as rows: positions and normals.
[[gnu::always_inline]] inline void loadEight(const Neighbours& nb, std::size_t j, Row& x, Row& y,
                                             Row& z, Row& nx, Row& ny, Row& nz) {
    std::memcpy(&x, &nb.x[j], sizeof x);
    std::memcpy(&y, &nb.y[j], sizeof y);
    std::memcpy(&z, &nb.z[j], sizeof z);
    std::memcpy(&nx, &nb.nx[j], sizeof nx);
    std::memcpy(&ny, &nb.ny[j], sizeof ny);
    std::memcpy(&nz, &nb.nz[j], sizeof nz);
}

// The neighbours of nb that can add to point p's sums: those with a weight inside the radius
// (invR2) or the core radius (invCore2), in nb's order, packed into out (Neighbours::finish).
// The others would add exact zeros. A bucket's neighbours fill its box grown by the radius,
// of which about half lie within the radius of one point on a sampled surface
// (docs/benchmarks.md): the fits then run over those only. The test is the fits' own r^2 and
// weights, in the same float operations (this file is built without contraction).
void packNear(const LocalPoint& p, const Neighbours& nb, float invR2, float invCore2,
              Neighbours& out) {
    out.reserve(nb.size + 16);
    std::size_t k = 0;
    for (std::size_t j = 0; j < nb.size; ++j) {
        const float dx = nb.x[j] - p.q[0], dy = nb.y[j] - p.q[1], dz = nb.z[j] - p.q[2];
        const float r2 = (dx * dx + dy * dy) + dz * dz;
        const bool in = 1.0f - r2 * invR2 > 0.0f || 1.0f - r2 * invCore2 > 0.0f;
        // No branch: whether a neighbour is in reach is unpredictable.
        out.x[k] = nb.x[j];
        out.y[k] = nb.y[j];
        out.z[k] = nb.z[j];
        out.nx[k] = nb.nx[j];
        out.ny[k] = nb.ny[j];
        out.nz[k] = nb.nz[j];
        k += in;
    }
    out.finish(k);
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define VDBRECON_PACK_AVX512 1
// packNear 16 neighbours at a time: the same test in the same float operations, each column
// packed in order (vcompressps into a register, then one store), so the same list.
__attribute__((target("avx512f"))) void packNear16(const LocalPoint& p, const Neighbours& nb,
                                                   float invR2, float invCore2, Neighbours& out) {
    out.reserve(nb.size + 16);
    const __m512 px = _mm512_set1_ps(p.q[0]), py = _mm512_set1_ps(p.q[1]),
                 pz = _mm512_set1_ps(p.q[2]);
    const __m512 one = _mm512_set1_ps(1.0f), zero = _mm512_setzero_ps();
    const __m512 r = _mm512_set1_ps(invR2), rc = _mm512_set1_ps(invCore2);
    std::size_t k = 0;
    const float* const in[6] = {nb.x.data(),  nb.y.data(),  nb.z.data(),
                                nb.nx.data(), nb.ny.data(), nb.nz.data()};
    float* const to[6] = {out.x.data(),  out.y.data(),  out.z.data(),
                          out.nx.data(), out.ny.data(), out.nz.data()};
    // nb.size is a multiple of 8: the last block may be half of one.
    for (std::size_t j = 0; j < nb.size; j += 16) {
        const __mmask16 valid =
            nb.size - j >= 16 ? __mmask16(0xffff) : __mmask16((1u << (nb.size - j)) - 1);
        const __m512 x = _mm512_maskz_loadu_ps(valid, in[0] + j);
        const __m512 y = _mm512_maskz_loadu_ps(valid, in[1] + j);
        const __m512 z = _mm512_maskz_loadu_ps(valid, in[2] + j);
        const __m512 dx = _mm512_sub_ps(x, px), dy = _mm512_sub_ps(y, py),
                     dz = _mm512_sub_ps(z, pz);
        const __m512 r2 = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)),
                                        _mm512_mul_ps(dz, dz));
        const __mmask16 near =
            valid &
            (_mm512_cmp_ps_mask(_mm512_sub_ps(one, _mm512_mul_ps(r2, r)), zero, _CMP_GT_OQ) |
             _mm512_cmp_ps_mask(_mm512_sub_ps(one, _mm512_mul_ps(r2, rc)), zero, _CMP_GT_OQ));
        if (near == 0) continue;
        _mm512_storeu_ps(to[0] + k, _mm512_maskz_compress_ps(near, x));
        _mm512_storeu_ps(to[1] + k, _mm512_maskz_compress_ps(near, y));
        _mm512_storeu_ps(to[2] + k, _mm512_maskz_compress_ps(near, z));
        for (int c = 3; c < 6; ++c) {
            const __m512 v = _mm512_maskz_loadu_ps(valid, in[c] + j);
            _mm512_storeu_ps(to[c] + k, _mm512_maskz_compress_ps(near, v));
        }
        k += static_cast<std::size_t>(__builtin_popcount(near));
    }
    out.finish(k);
}
#endif

// packNear, 16 at a time where the CPU has AVX-512 (the same list either way).
void packNearFor(bool wide, const LocalPoint& p, const Neighbours& nb, float invR2, float invCore2,
                 Neighbours& out) {
#ifdef VDBRECON_PACK_AVX512
    if (wide) {
        packNear16(p, nb, invR2, invCore2, out);
        return;
    }
#else
    (void)wide;
#endif
    packNear(p, nb, invR2, invCore2, out);
}

// A point's fit: half its mean curvature, the spread (voxels): the RMS distance of its
// same-side neighbours within the core radius from its tangent sphere, and its shape
// operator's anisotropy (LocalPoint::aniso).
struct PointFit {
    float halfCurvature;
    float spread;
    float aniso[2] = {0.0f, 0.0f};
};

// The weighted sums from which a point's shape operator is fitted, in the tangent basis (u, v)
// of its normal: per neighbour j, d = (u, v) . (p_j - p_i) and m = (u, v) . (n_j - n_i);
// P = sum w d d^T (p11, p12, p22), q11, q12, q22 the sums of w d1 m1, w (d2 m1 + d1 m2) and
// w d2 m2, and mm that of w |m|^2.
struct ShapeSums {
    double p11, p12, p22, q11, q12, q22, mm;
};

// Fraction of the normals' variation a fitted shape operator may leave unexplained for its
// anisotropy to count fully, and at which it no longer counts (Splat.h). Clean samples of a
// smooth surface leave about 1 %; face normals of a faceted mesh or noisy normals 30 % or more.
constexpr double kShapeFits = 0.05, kShapeFails = 0.1;
// The neighbours' spread across their main tangent direction relative to that along it (the
// ratio of the eigenvalues of P) at which the fit counts fully, and below which it does not
// count (a scan line: the curvature across it is not determined).
constexpr double kShapeWide = 0.2, kShapeNarrow = 0.1;

// The traceless part of a point's shape operator in its tangent basis (tangentBasis()), into
// aniso: (s11 - s22) / 2 and s12 of the symmetric S that fits m = S d best (least squares), so
// that the principal curvatures are the mean curvature plus and minus |aniso|, times its
// share: none where the fit is not determined or does not fit, continuously. Its size is
// limited to room (the curvature limit less the mean curvature's magnitude).
void anisotropy(const ShapeSums& f, float room, float aniso[2]) {
    aniso[0] = aniso[1] = 0.0f;
    const double trace = f.p11 + f.p22;
    const double half = 0.5 * (f.p11 - f.p22);
    const double spread = std::sqrt(half * half + f.p12 * f.p12);
    if (!(trace > 0.0) || !(room > 0.0f) || !(f.mm > 0.0)) return;
    const double ratio = (0.5 * trace - spread) / (0.5 * trace + spread);
    const double wide = std::clamp((ratio - kShapeNarrow) / (kShapeWide - kShapeNarrow), 0.0, 1.0);
    if (!(wide > 0.0)) return;
    // The normal equations in (s11, s12, s22), solved by Cramer's rule.
    const double m[3][3] = {{f.p11, f.p12, 0.0}, {f.p12, trace, f.p12}, {0.0, f.p12, f.p22}};
    const double r[3] = {f.q11, f.q12, f.q22};
    auto det = [](const double(&a)[3][3]) {
        return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
               a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
               a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    };
    const double d = det(m);
    if (!(d > 0.0)) return;
    double s[3];
    for (int c = 0; c < 3; ++c) {
        double mc[3][3];
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) mc[i][j] = j == c ? r[i] : m[i][j];
        s[c] = det(mc) / d;
    }
    const double unexplained = (f.mm - (s[0] * r[0] + s[1] * r[1] + s[2] * r[2])) / f.mm;
    const double share =
        wide * std::clamp((kShapeFails - unexplained) / (kShapeFails - kShapeFits), 0.0, 1.0);
    double a = 0.5 * (s[0] - s[2]), b = s[1];
    const double size = std::sqrt(a * a + b * b);
    const double scale = share * (size > room ? room / size : 1.0);
    aniso[0] = static_cast<float>(a * scale);
    aniso[1] = static_cast<float>(b * scale);
}

// Point p's fit (the rules in Splat.h), or a NaN curvature for an isolated point: eight
// neighbours at a time, in eight lanes summed in a fixed order, so every build and thread
// count gives the same value.
VDBRECON_SPLAT_CLONES
PointFit fitPoint(const LocalPoint& p, const Neighbours& nb, float invR2, float invCore2,
                  float limit) {
    const Row zero = {}, one = zero + 1.0f;
    Row num = zero, den = zero, sw = zero, height = zero, opposed = zero;
    // The shape operator's sums (ShapeSums), in p's tangent basis (u, v).
    float u[3], v[3];
    tangentBasis(p.n, u, v);
    Row p11 = zero, p12 = zero, p22 = zero, q11 = zero, q12 = zero, q22 = zero, mm = zero;
    Row nearW = zero, height2 = zero, heightR2 = zero, r4 = zero;
    for (std::size_t j = 0; j < nb.size; j += 8) {
        Row x, y, z, nx, ny, nz;
        loadEight(nb, j, x, y, z, nx, ny, nz);
        const Row dx = x - p.q[0], dy = y - p.q[1], dz = z - p.q[2];
        const Row r2 = (dx * dx + dy * dy) + dz * dz;
        Row t = one - r2 * invR2;
        t = t > zero ? t : zero;
        const Row t2 = t * t;
        const Row cosine = (nx * p.n[0] + ny * p.n[1]) + nz * p.n[2];
        const Row w = cosine >= kSameSide ? t2 : zero;
        const Row bend = ((nx - p.n[0]) * dx + (ny - p.n[1]) * dy) + (nz - p.n[2]) * dz;
        num += w * bend;
        den += w * r2;
        const Row d1 = (u[0] * dx + u[1] * dy) + u[2] * dz;
        const Row d2 = (v[0] * dx + v[1] * dy) + v[2] * dz;
        const Row mx = nx - p.n[0], my = ny - p.n[1], mz = nz - p.n[2];
        const Row m1 = (u[0] * mx + u[1] * my) + u[2] * mz;
        const Row m2 = (v[0] * mx + v[1] * my) + v[2] * mz;
        const Row wd1 = w * d1, wd2 = w * d2;
        p11 += wd1 * d1;
        p12 += wd1 * d2;
        p22 += wd2 * d2;
        q11 += wd1 * m1;
        q12 += wd2 * m1 + wd1 * m2;
        q22 += wd2 * m2;
        mm += w * (m1 * m1 + m2 * m2);
        sw += w;
        const Row a = (nx * dx + ny * dy) + nz * dz;
        height += w * a;
        // The spread is taken within the core radius only: farther, detail the support does
        // not resolve would count as noise.
        Row c = one - r2 * invCore2;
        c = c > zero ? c : zero;
        const Row wc = cosine >= kSameSide ? c * c : zero;
        nearW += wc;
        height2 += wc * (a * a);
        heightR2 += wc * (a * r2);
        r4 += wc * (r2 * r2);
        // Samples of a surface facing the other way at about the same place.
        const Row along = (p.n[0] * dx + p.n[1] * dy) + p.n[2] * dz;
        const Row close = along < kCoincident && along > -kCoincident ? t2 : zero;
        opposed += cosine <= -kSameSide ? close : zero;
    }
    ShapeSums shape{};
    for (int l = 0; l < 8; ++l) {
        shape.p11 += p11[l];
        shape.p12 += p12[l];
        shape.p22 += p22[l];
        shape.q11 += q11[l];
        shape.q12 += q12[l];
        shape.q22 += q22[l];
        shape.mm += mm[l];
    }
    float n = 0, d = 0, s = 0, above = 0, against = 0;
    float sc = 0, above2 = 0, aboveR2 = 0, d2 = 0;
    for (int l = 0; l < 8; ++l) {
        against += opposed[l];
        n += num[l];
        d += den[l];
        s += sw[l];
        above += height[l];
        sc += nearW[l];
        above2 += height2[l];
        aboveR2 += heightR2[l];
        d2 += r4[l];
    }
    // The point itself weighs 1: with less than one neighbour's worth of weight besides it, a
    // point is isolated (an outlier, or a normal at odds with all around it), and alone it
    // would only make a disc of its own. Outweighed by the other side of the same place, it
    // would cancel that side instead.
    if (!(s >= kIsolated)) return {NAN, 0.0f};
    if (against > kOutweighed * s) return {NAN, 0.0f};
    if (!(d > 0.0f)) return {0.0f, kNoisySpread};
    const float k = 0.5f * std::clamp(n / d, -limit, limit);
    // How far the point lies off its neighbours' surface: the mean over them of its distance
    // to their tangent spheres (with its own curvature), e_j = n_j . (p - p_j) + k |p - p_j|^2.
    const float off = (k * d - above) / (s - 1.0f);
    if (!(std::abs(off) <= kOffSurface)) return {NAN, 0.0f};
    float aniso[2] = {0.0f, 0.0f};
    anisotropy(shape, limit - std::abs(2.0f * k), aniso);
    // Within the core radius: e_j's root mean square, from the sums of e_j^2's terms.
    if (!(sc > 1.0f)) return {k, kNoisySpread, {aniso[0], aniso[1]}};
    const float mean2 = (above2 - 2.0f * k * aboveR2 + k * k * d2) / (sc - 1.0f);
    return {k, std::sqrt(std::max(0.0f, mean2)), {aniso[0], aniso[1]}};
}

// Whether neighbours whose tangent-plane second moments about a point are (p11, p12, p22)
// cover the disc around it: their spread across their main direction is at least
// kCoverShare of that along it, so they are no scan line or single row of a terrace.
inline bool coversDisc(float p11, float p12, float p22) {
    const float mean = 0.5f * (p11 + p22), half = 0.5f * (p11 - p22);
    const float spread = std::sqrt(half * half + p12 * p12);
    return mean - spread >= kCoverShare * (mean + spread);
}

// The stretches tried: 1 + j kStretchStep for j = 0, 1, ..., the last one the limit.
int stretchSteps(float limit) {
    int steps = 1;
    while (1.0f + static_cast<float>(steps) * kStretchStep < limit) ++steps;
    return steps;  // step j < steps is 1 + j kStretchStep; step `steps` is the limit
}
float stretchOfStep(int j, int steps, float limit) {
    return j >= steps ? limit : 1.0f + static_cast<float>(j) * kStretchStep;
}

// Whether point p's same-side neighbours within `probe` (nb: gathered for its bucket, padded
// to eight) number more than kSparseNeighbours and cover the disc around it: eight at a
// time, in eight lanes summed in a fixed order, as fitPoint.
VDBRECON_SPLAT_CLONES
bool denselyCovered(const LocalPoint& p, const Neighbours& nb, float probe) {
    const Row zero = {}, one = zero + 1.0f;
    float u[3], v[3];
    tangentBasis(p.n, u, v);
    const float probe2 = probe * probe;
    Row count = zero, p11 = zero, p12 = zero, p22 = zero;
    for (std::size_t j = 0; j < nb.size; j += 8) {
        Row x, y, z, nx, ny, nz;
        loadEight(nb, j, x, y, z, nx, ny, nz);
        const Row dx = x - p.q[0], dy = y - p.q[1], dz = z - p.q[2];
        const Row r2 = (dx * dx + dy * dy) + dz * dz;
        const Row cosine = (nx * p.n[0] + ny * p.n[1]) + nz * p.n[2];
        const Mask in = cosine >= kSameSide && r2 < probe2;
        const Row d1 = (u[0] * dx + u[1] * dy) + u[2] * dz;
        const Row d2 = (v[0] * dx + v[1] * dy) + v[2] * dz;
        count += in ? one : zero;
        p11 += in ? d1 * d1 : zero;
        p12 += in ? d1 * d2 : zero;
        p22 += in ? d2 * d2 : zero;
    }
    float c = 0, m11 = 0, m12 = 0, m22 = 0;
    for (int l = 0; l < 8; ++l) {
        c += count[l];
        m11 += p11[l];
        m12 += p12[l];
        m22 += p22[l];
    }
    return c > static_cast<float>(kSparseNeighbours) && coversDisc(m11, m12, m22);
}

// The most stretch steps (stretchSteps() for the largest limit the splat takes, 8).
constexpr int kMostSteps = 32;

// Point p's own stretch where denselyCovered() fails: the least stretch step at which its
// same-side neighbours within that many times `probe` (nb: gathered out to limit * probe)
// number more than kSparseNeighbours and cover its disc; 1 where none does.
float sparseStretch(const LocalPoint& p, const Neighbours& nb, float probe, float limit) {
    const int steps = stretchSteps(limit);
    float reach2[kMostSteps + 1];
    for (int j = 0; j <= steps; ++j) {
        const float r = probe * stretchOfStep(j, steps, limit);
        reach2[j] = r * r;
    }
    int count[kMostSteps + 1] = {};
    float p11[kMostSteps + 1] = {}, p12[kMostSteps + 1] = {}, p22[kMostSteps + 1] = {};
    float u[3], v[3];
    tangentBasis(p.n, u, v);
    for (std::size_t j = 0; j < nb.size; ++j) {
        const float dx = nb.x[j] - p.q[0], dy = nb.y[j] - p.q[1], dz = nb.z[j] - p.q[2];
        const float cosine = (nb.nx[j] * p.n[0] + nb.ny[j] * p.n[1]) + nb.nz[j] * p.n[2];
        if (!(cosine >= kSameSide)) continue;
        const float r2 = (dx * dx + dy * dy) + dz * dz;
        int ring = 0;
        while (ring <= steps && !(r2 < reach2[ring])) ++ring;
        if (ring > steps) continue;
        const float d1 = (u[0] * dx + u[1] * dy) + u[2] * dz;
        const float d2 = (v[0] * dx + v[1] * dy) + v[2] * dz;
        ++count[ring];
        p11[ring] += d1 * d1;
        p12[ring] += d1 * d2;
        p22[ring] += d2 * d2;
    }
    int total = 0;
    float m11 = 0, m12 = 0, m22 = 0;
    for (int ring = 0; ring <= steps; ++ring) {
        total += count[ring];
        m11 += p11[ring];
        m12 += p12[ring];
        m22 += p22[ring];
        if (total > kSparseNeighbours && coversDisc(m11, m12, m22))
            return stretchOfStep(ring, steps, limit);
    }
    return 1.0f;
}

// Per bucket, the mean over its region (the buckets within kRegionCells cells along every
// axis, in key order) of value[c].first / value[c].second summed: into out, NaN where the
// region has no weight.
void regionMeans(bool threaded, const Buffer<Bucket>& buckets,
                 const std::vector<std::pair<float, float>>& value, std::vector<float>& out) {
    out.resize(buckets.size());
    constexpr int kSide = 2 * kRegionCells + 1;
    detail::forRange(threaded, buckets.size(), 64, [&](const tbb::blocked_range<std::size_t>& r) {
        const Bucket* near[kSide * kSide * kSide];
        for (std::size_t b = r.begin(); b != r.end(); ++b) {
            int lo[3], hi[3];
            for (int a = 0; a < 3; ++a) {
                const int cell = keyAxis(buckets[b].key, 42 - 21 * a);
                lo[a] = cell - kRegionCells;
                hi[a] = cell + kRegionCells;
            }
            const int count = bucketsInBox(lo, hi, buckets, near);
            float sum = 0, weight = 0;
            for (int c = 0; c < count; ++c) {
                const auto& [v, w] = value[static_cast<std::size_t>(near[c] - buckets.data())];
                sum += v;
                weight += w;
            }
            out[b] = weight > 0 ? sum / weight : NAN;
        }
    });
}

// A regional stretch, snapped to 1 below 1 + kStretchStep / 2.
inline float snappedStretch(float mean) {
    return mean >= 1.0f + 0.5f * kStretchStep ? mean : 1.0f;
}

}  // namespace

std::size_t estimateCurvatures(bool threaded, bool wide, BucketedPoints& bucketed, float radius,
                               float core, float limit, Buffer<std::uint8_t>& keep) {
    Buffer<Bucket>& buckets = bucketed.buckets;
    LocalPoint* points = bucketed.points.data();
    Buffer<PointFit> fits(bucketed.points.size());
    const float invR2 = 1.0f / (radius * radius);
    const float invCore2 = core > 0 ? 1.0f / (core * core) : invR2;
    const bool stretching = limit > 1.0f;
    const float probe = kProbeShare * radius;
    // Each point's fit at the settings' radius, and with a stretch, its own sparse stretch:
    // the neighbours within R hold those within the probe radius 0.6 R, so one gather serves
    // both; only a bucket with a sparse point gathers again, out to its largest stretch.
    detail::forRange(threaded, buckets.size(), 16, [&](const tbb::blocked_range<std::size_t>& r) {
        Neighbours nb, near;
        for (std::size_t b = r.begin(); b != r.end(); ++b) {
            gatherNeighbours(buckets[b], buckets, points, radius, nb);
            bool sparse = false;
            for (std::uint32_t i = buckets[b].begin; i < buckets[b].end; ++i) {
                // The probe radius 0.6 R lies within R: `near` holds its neighbours too.
                packNearFor(wide, points[i], nb, invR2, invCore2, near);
                // A radius of curvature below half the support is below what it resolves.
                fits[i] = fitPoint(points[i], near, invR2, invCore2, 2.0f / radius);
                if (!stretching) continue;
                points[i].stretch = denselyCovered(points[i], near, probe) ? 1.0f : 0.0f;
                sparse |= points[i].stretch == 0.0f;
            }
            if (!sparse) continue;
            gatherNeighbours(buckets[b], buckets, points, probe * limit, nb);
            for (std::uint32_t i = buckets[b].begin; i < buckets[b].end; ++i) {
                if (points[i].stretch == 0.0f)
                    points[i].stretch = sparseStretch(points[i], nb, probe, limit);
            }
        }
    });
    if (stretching) {
        // Evened out over regions: a point's own stretch follows its few nearest samples,
        // and points of very different radii side by side tear the surface between them.
        std::vector<std::pair<float, float>> sums(buckets.size());
        for (std::size_t b = 0; b < buckets.size(); ++b) {
            float total = 0;
            for (std::uint32_t i = buckets[b].begin; i < buckets[b].end; ++i)
                total += points[i].stretch;
            sums[b] = {total, static_cast<float>(buckets[b].end - buckets[b].begin)};
        }
        std::vector<float> mean;
        regionMeans(threaded, buckets, sums, mean);
        for (std::size_t b = 0; b < buckets.size(); ++b) {
            buckets[b].stretch = snappedStretch(mean[b]);
            for (std::uint32_t i = buckets[b].begin; i < buckets[b].end; ++i)
                points[i].stretch = buckets[b].stretch;
        }
        // The stretched buckets' fits again, each point at its own radius, from the
        // neighbours within the bucket's.
        detail::forRange(
            threaded, buckets.size(), 16, [&](const tbb::blocked_range<std::size_t>& r) {
                Neighbours nb, near;
                for (std::size_t b = r.begin(); b != r.end(); ++b) {
                    if (!(buckets[b].stretch > 1.0f)) continue;
                    gatherNeighbours(buckets[b], buckets, points, radius * buckets[b].stretch, nb);
                    for (std::uint32_t i = buckets[b].begin; i < buckets[b].end; ++i) {
                        const float g = points[i].stretch;
                        packNearFor(wide, points[i], nb, invR2 / (g * g), invCore2, near);
                        fits[i] = fitPoint(points[i], near, invR2 / (g * g), invCore2,
                                           2.0f / (radius * g));
                    }
                }
            });
    }
    keep = Buffer<std::uint8_t>(fits.size());
    std::size_t isolated = 0;
    std::vector<std::pair<float, float>> spreads(buckets.size());
    for (std::size_t bi = 0; bi < buckets.size(); ++bi) {
        const Bucket& b = buckets[bi];
        // The noise share of the cell's points, from the mean spread over its kept points: 0
        // where their neighbours agree (the core's average holds), 1 where they are noisy (a
        // narrow average would follow the noise). Over the cell, not per point: a point at a
        // detail would otherwise count as noisy among clean ones.
        float spread = 0;
        std::uint32_t kept = 0;
        for (std::uint32_t i = b.begin; i < b.end; ++i) {
            keep[i] = !std::isnan(fits[i].halfCurvature);
            isolated += !keep[i];
            bucketed.points[i].k = keep[i] ? fits[i].halfCurvature : 0.0f;
            bucketed.points[i].aniso[0] = keep[i] ? fits[i].aniso[0] : 0.0f;
            bucketed.points[i].aniso[1] = keep[i] ? fits[i].aniso[1] : 0.0f;
            if (keep[i]) spread += fits[i].spread, ++kept;
        }
        float noisy = 1;
        if (core > 0 && kept > 0) {
            noisy = std::clamp((spread / kept - kCleanSpread) / (kNoisySpread - kCleanSpread), 0.0f,
                               1.0f);
        }
        for (std::uint32_t i = b.begin; i < b.end; ++i) bucketed.points[i].noisy = noisy;
        spreads[bi] = {spread, static_cast<float>(kept)};
    }
    if (!(core > 0) || !(limit > 1.0f)) return isolated;
    // The noisy stretch: the region's mean spread (the core's measure, so only with a core),
    // from kCleanSpread (1) to kStretchedSpread (the limit). It comes after the fits, which
    // keep their own radius; the curvature is limited as for the stretched radius.
    std::vector<float> mean;
    regionMeans(threaded, buckets, spreads, mean);
    for (std::size_t bi = 0; bi < buckets.size(); ++bi) {
        if (!(mean[bi] > kCleanSpread)) continue;
        const float share =
            std::min(1.0f, (mean[bi] - kCleanSpread) / (kStretchedSpread - kCleanSpread));
        // In whole steps: the spread is a float sum with some rounding, which a continuous
        // map would carry into the radius.
        const float steps = std::floor(share * (limit - 1.0f) / kStretchStep);
        const float stretch = std::min(limit, 1.0f + steps * kStretchStep);
        for (std::uint32_t i = buckets[bi].begin; i < buckets[bi].end; ++i) {
            LocalPoint& p = bucketed.points[i];
            if (!(stretch > p.stretch)) continue;
            p.stretch = stretch;
            const float most = 1.0f / (radius * stretch);  // half the curvature's limit
            p.k = std::clamp(p.k, -most, most);
            const float room = std::max(0.0f, 2.0f * most - 2.0f * std::abs(p.k));
            const float size = std::hypot(p.aniso[0], p.aniso[1]);
            if (size > room) {
                p.aniso[0] *= room / size;
                p.aniso[1] *= room / size;
            }
        }
    }
    return isolated;
}

}  // namespace vdbrecon::detail::splat
