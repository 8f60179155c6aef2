#include "vdbrecon/engine/PointCloud.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Morton.h"
#include "vdbrecon/base/Parallel.h"
#include "vdbrecon/engine/PointReader.h"

namespace vdbrecon {

void PointCloud::append(const PointBatch& batch) {
    // Geometric growth: reserving the exact size for each batch would copy the array per batch.
    if (positions.capacity() < positions.size() + batch.size()) {
        positions.reserve(std::max(positions.size() + batch.size(), 2 * positions.capacity()));
    }
    for (const Vec3d& w : batch.positions) positions.push_back(toLocal(w, origin));
    normals.insert(normals.end(), batch.normals.begin(), batch.normals.end());
    colors.insert(colors.end(), batch.colors.begin(), batch.colors.end());
    intensities.insert(intensities.end(), batch.intensities.begin(), batch.intensities.end());
    classifications.insert(classifications.end(), batch.classifications.begin(),
                           batch.classifications.end());
    labels.insert(labels.end(), batch.labels.begin(), batch.labels.end());
}

void PointCloud::reserve(std::size_t n, const PointBatch& like) {
    positions.reserve(n);
    if (!like.normals.empty()) normals.reserve(n);
    if (!like.colors.empty()) colors.reserve(n);
    if (!like.intensities.empty()) intensities.reserve(n);
    if (!like.classifications.empty()) classifications.reserve(n);
    if (!like.labels.empty()) labels.reserve(n);
}

bool PointCloud::consistent() const {
    const std::size_t n = positions.size();
    auto ok = [n](std::size_t s) { return s == 0 || s == n; };
    return ok(normals.size()) && ok(colors.size()) && ok(intensities.size()) &&
           ok(classifications.size()) && ok(labels.size());
}

BBoxd PointCloud::bounds() const {
    BBoxd box;
    for (std::size_t i = 0; i < positions.size(); ++i) box.expand(world(i));
    return box;
}

double PointCloud::maxLocalMagnitude() const {
    double m = 0.0;
    for (const Vec3f& p : positions) {
        m = std::max({m, std::abs(double(p[0])), std::abs(double(p[1])), std::abs(double(p[2]))});
    }
    return m;
}

std::size_t PointCloud::bytesPerPoint() const {
    std::size_t b = sizeof(Vec3f);
    if (!normals.empty()) b += sizeof(Vec3f);
    if (!colors.empty()) b += sizeof(Rgb8);
    if (!intensities.empty()) b += sizeof(std::uint16_t);
    if (!classifications.empty()) b += sizeof(std::uint8_t);
    if (!labels.empty()) b += sizeof(std::int32_t);
    return b;
}

namespace {

template <typename T>
void permute(std::vector<T>& values, const std::vector<std::uint32_t>& order) {
    if (values.empty()) return;
    std::vector<T> out(values.size());
    tbb::parallel_for(std::size_t(0), order.size(),
                      [&](std::size_t i) { out[i] = values[order[i]]; });
    values = std::move(out);
}

// Sort records: a Morton key, then the tie-break, then the point's index. Both orders are
// total (indices and ranks are distinct), so the result does not depend on the thread count.
struct ByIndex {
    std::uint64_t key;
    std::uint32_t index;
    bool operator<(const ByIndex& o) const { return key != o.key ? key < o.key : index < o.index; }
};
struct ByRank {
    std::uint64_t key, rank;
    std::uint32_t index;
    bool operator<(const ByRank& o) const { return key != o.key ? key < o.key : rank < o.rank; }
};

// The records in order: first into buckets by the top kTopBits of their 63-bit Morton key
// (a counting pass over fixed parts of the points, in parallel), then each bucket sorted on
// its own, in parallel: the buckets are small (a few thousand points of a city), so the
// comparisons are few, and the pass moves each record once.
template <typename Record, typename Make>
void sortedOrder(std::size_t n, std::vector<std::uint32_t>& order, const Make& make) {
    constexpr int kTopBits = 16, kShift = 63 - kTopBits;
    constexpr std::size_t kBuckets = std::size_t{1} << kTopBits, kParts = 16;
    std::vector<Record> records(n);
    tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) { records[i] = make(i); });
    auto bucketOf = [](const Record& r) { return static_cast<std::size_t>(r.key >> kShift); };
    auto partRange = [&](std::size_t p) { return std::pair(n * p / kParts, n * (p + 1) / kParts); };
    std::vector<std::uint32_t> at(kParts * kBuckets, 0);
    tbb::parallel_for(std::size_t(0), kParts, [&](std::size_t p) {
        const auto [b, e] = partRange(p);
        for (std::size_t i = b; i < e; ++i) ++at[p * kBuckets + bucketOf(records[i])];
    });
    // A bucket starts at part 0's first slot in it.
    const std::uint32_t total = detail::chunkOffsets(at.data(), kParts, kBuckets);
    std::vector<std::size_t> start(at.begin(), at.begin() + kBuckets);
    start.push_back(total);
    std::vector<Record> sorted(n);
    tbb::parallel_for(std::size_t(0), kParts, [&](std::size_t p) {
        const auto [b, e] = partRange(p);
        for (std::size_t i = b; i < e; ++i)
            sorted[at[p * kBuckets + bucketOf(records[i])]++] = records[i];
    });
    records = {};
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, kBuckets, 64), [&](const auto& r) {
        for (std::size_t k = r.begin(); k != r.end(); ++k)
            std::sort(sorted.begin() + start[k], sorted.begin() + start[k + 1]);
    });
    tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) { order[i] = sorted[i].index; });
}

}  // namespace

std::vector<std::uint32_t> sortSpatially(PointCloud& cloud) {
    Vec3f lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
    for (const Vec3f& p : cloud.positions) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
        }
    }
    return sortSpatially(cloud, lo, hi, {});
}

std::vector<std::uint32_t> sortSpatially(PointCloud& cloud, const Vec3f& lo, const Vec3f& hi,
                                         std::span<const std::uint64_t> rank) {
    const std::size_t n = cloud.size();
    if (n > 0xffffffffu) throw InputError("more than 2^32 points in one cloud; tile the input");
    if (!rank.empty() && rank.size() != n)
        throw InputError("sortSpatially: one rank per point is required");
    std::vector<std::uint32_t> order(n);
    if (n == 0) return order;
    const double extent =
        std::max({double(hi[0]) - lo[0], double(hi[1]) - lo[1], double(hi[2]) - lo[2], 1e-30});
    const double scale = double((1u << 21) - 1) / extent;
    auto mortonKey = [&](std::size_t i) {
        const Vec3f& p = cloud.positions[i];
        std::uint64_t key = 0;
        for (int a = 0; a < 3; ++a) {
            key |= spreadBits(static_cast<std::uint64_t>((double(p[a]) - lo[a]) * scale)) << a;
        }
        return key;
    };
    if (rank.empty()) {
        // Ties by index: 16-byte records sort faster than the 24 bytes that ranks need.
        sortedOrder<ByIndex>(n, order, [&](std::size_t i) {
            return ByIndex{mortonKey(i), static_cast<std::uint32_t>(i)};
        });
    } else {
        sortedOrder<ByRank>(n, order, [&](std::size_t i) {
            return ByRank{mortonKey(i), rank[i], static_cast<std::uint32_t>(i)};
        });
    }
    cloud.forEachArray([&](auto& values) { permute(values, order); });
    return order;
}

}  // namespace vdbrecon
