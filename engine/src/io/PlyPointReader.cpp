// PLY point reader: the "vertex" element of any PLY file, in any encoding and property order.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <sstream>

#include "io/FormatReaders.h"
#include "io/KeepMarked.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"
#include "vdbrecon/base/PlyFormat.h"

namespace vdbrecon::detail {

namespace {

// Property names that writers in the wild use for each attribute, first match wins.
constexpr const char* kNormalNames[3][3] = {
    {"nx", "normal_x", "nX"}, {"ny", "normal_y", "nY"}, {"nz", "normal_z", "nZ"}};
constexpr const char* kColorNames[3][3] = {
    {"red", "r", "diffuse_red"}, {"green", "g", "diffuse_green"}, {"blue", "b", "diffuse_blue"}};
constexpr const char* kIntensityNames[] = {"intensity", "scalar_intensity", "scalar_Intensity"};
constexpr const char* kClassNames[] = {"classification", "scalar_classification",
                                       "scalar_Classification"};
constexpr const char* kLabelNames[] = {"segment", "label"};

template <std::size_t N>
std::optional<std::size_t> findAny(const PlyElement& e, const char* const (&names)[N]) {
    for (const char* name : names) {
        if (auto i = e.find(name)) return i;
    }
    return std::nullopt;
}

// Colour channels: 8-bit as is, 16-bit scaled down, float in [0, 1] scaled up.
std::uint8_t toColor8(double v, PlyType type) {
    if (type == PlyType::UInt16) v /= 257.0;
    if (type == PlyType::Float32 || type == PlyType::Float64) v *= 255.0;
    return clampedCast<std::uint8_t>(v + 0.5);
}

// Which vertex property feeds which attribute.
struct PropertyMap {
    std::size_t x = 0, y = 0, z = 0;
    std::optional<std::size_t> normal[3], color[3], intensity, classification, label;
    bool hasNormals = false, hasColors = false;

    explicit PropertyMap(const PlyElement& el) {
        x = *el.find("x");
        y = *el.find("y");
        z = *el.find("z");
        for (int a = 0; a < 3; ++a) {
            normal[a] = findAny(el, kNormalNames[a]);
            color[a] = findAny(el, kColorNames[a]);
        }
        hasNormals = normal[0] && normal[1] && normal[2];
        hasColors = color[0] && color[1] && color[2];
        intensity = findAny(el, kIntensityNames);
        classification = findAny(el, kClassNames);
        label = findAny(el, kLabelNames);
    }

    PointAttributes attributes() const {
        PointAttributes a;
        a.normals = hasNormals;
        a.colors = hasColors;
        a.intensity = intensity.has_value();
        a.classification = classification.has_value();
        a.labels = label.has_value();
        return a;
    }
};

// Grows every array of @p batch that @p map fills by @p n elements (left for assign()).
void grow(PointBatch& batch, const PropertyMap& map, std::size_t n) {
    const std::size_t size = batch.size() + n;
    batch.positions.resize(size);
    if (map.hasNormals) batch.normals.resize(size);
    if (map.hasColors) batch.colors.resize(size);
    if (map.intensity) batch.intensities.resize(size);
    if (map.classification) batch.classifications.resize(size);
    if (map.label) batch.labels.resize(size);
}

class PlyPointReader final : public PointReader {
public:
    PlyPointReader(PointFileInfo info, const ReadOptions& options, std::unique_ptr<InputFile> file,
                   PlyHeader header, std::size_t vertexElement, const Vec3d& offset)
        : PointReader(std::move(info), options),
          mFile(std::move(file)),
          mHeader(std::move(header)),
          mElement(mHeader.elements[vertexElement]),
          mMap(mElement),
          mOffset(offset),
          mBigEndian(mHeader.encoding == PlyEncoding::BinaryBigEndian) {
        // Skip elements stored before the vertices (rare, but legal).
        for (std::size_t e = 0; e < vertexElement; ++e) {
            PlyRecordReader(*mFile, mHeader, e).skipRemaining();
        }
        mRecords = std::make_unique<PlyRecordReader>(*mFile, mHeader, vertexElement);
        mValues.resize(mElement.properties.size());
        mRecordBytes = mHeader.encoding == PlyEncoding::Ascii ? 0 : mElement.fixedRecordBytes();
        std::size_t at = 0;
        for (const PlyProperty& p : mElement.properties) {
            mOffsets.push_back(at);
            at += plySize(p.type);
        }
    }

    std::size_t readBatch(PointBatch& batch, std::size_t maxPoints) override {
        batch.clear();
        if (mRecordBytes > 0) {
            // Whole blocks of records, decoded in parallel; a block of only invalid points
            // (dropped with skipInvalid) must not read as the end of the file.
            while (batch.size() == 0 && mRecords->remaining() > 0) readBlock(batch, maxPoints);
            return batch.size();
        }
        while (batch.size() < maxPoints && mRecords->remaining() > 0) {
            const std::uint64_t index = mElement.count - mRecords->remaining();
            mRecords->next(mValues);
            auto value = [this](std::size_t p) { return mValues[p]; };
            if (!finite(position(value))) {
                rejectInvalid(index, "vertex record " + std::to_string(index));
                continue;
            }
            grow(batch, mMap, 1);
            assign(batch, batch.size() - 1, value);
        }
        return batch.size();
    }

private:
    template <typename Value>
    Vec3d position(const Value& v) const {
        return {v(mMap.x) + mOffset[0], v(mMap.y) + mOffset[1], v(mMap.z) + mOffset[2]};
    }

    // Point i of @p batch from the record whose property p is v(p).
    template <typename Value>
    void assign(PointBatch& batch, std::size_t i, const Value& v) const {
        batch.positions[i] = position(v);
        if (mMap.hasNormals) {
            batch.normals[i] = {static_cast<float>(v(*mMap.normal[0])),
                                static_cast<float>(v(*mMap.normal[1])),
                                static_cast<float>(v(*mMap.normal[2]))};
        }
        if (mMap.hasColors) {
            Rgb8 c;
            for (int a = 0; a < 3; ++a) {
                const std::size_t p = *mMap.color[a];
                c[a] = toColor8(v(p), mElement.properties[p].type);
            }
            batch.colors[i] = c;
        }
        if (mMap.intensity) {
            batch.intensities[i] = clampedCast<std::uint16_t>(v(*mMap.intensity) + 0.5);
        }
        if (mMap.classification) {
            batch.classifications[i] = clampedCast<std::uint8_t>(v(*mMap.classification));
        }
        if (mMap.label) batch.labels[i] = clampedCast<std::int32_t>(v(*mMap.label), -1);
    }

    // Appends the next block of up to maxPoints fixed-size binary records. Each record
    // decodes alone, so a block goes in parallel (in the caller's task arena), and only the
    // properties that feed an attribute are decoded; points keep their file order.
    void readBlock(PointBatch& batch, std::size_t maxPoints) {
        const std::uint64_t first = mElement.count - mRecords->remaining();
        const auto n =
            static_cast<std::size_t>(std::min<std::uint64_t>(maxPoints, mRecords->remaining()));
        mBytes.resize(n * mRecordBytes);
        mRecords->readRaw(mBytes.data(), n);
        grow(batch, mMap, n);
        std::atomic<bool> nonFinite{false};
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              bool bad = false;
                              for (std::size_t i = r.begin(); i != r.end(); ++i) {
                                  const unsigned char* record = mBytes.data() + i * mRecordBytes;
                                  auto value = [&](std::size_t p) {
                                      return decodePly(record + mOffsets[p],
                                                       mElement.properties[p].type, mBigEndian);
                                  };
                                  assign(batch, i, value);
                                  bad |= !finite(batch.positions[i]);
                              }
                              if (bad) nonFinite.store(true, std::memory_order_relaxed);
                          });
        if (nonFinite.load()) dropNonFinite(batch, first);
    }

    // Removes the points with a non-finite coordinate from @p batch, whose point i is vertex
    // first + i, in file order (rejectInvalid() throws at the first unless skipInvalid).
    void dropNonFinite(PointBatch& batch, std::uint64_t first) {
        std::vector<std::uint8_t> keep(batch.size());
        for (std::size_t i = 0; i < batch.size(); ++i) {
            keep[i] = finite(batch.positions[i]);
            if (!keep[i]) rejectInvalid(first + i, "vertex record " + std::to_string(first + i));
        }
        batch.forEachArray([&](auto& values) { keepMarked(values, keep); });
    }

    std::unique_ptr<InputFile> mFile;
    PlyHeader mHeader;
    const PlyElement& mElement;  ///< inside mHeader, which never changes after construction
    PropertyMap mMap;
    Vec3d mOffset;
    bool mBigEndian;
    std::unique_ptr<PlyRecordReader> mRecords;
    std::vector<double> mValues;
    std::size_t mRecordBytes = 0;       ///< of a binary record without lists; 0 otherwise
    std::vector<std::size_t> mOffsets;  ///< of each property within such a record
    std::vector<unsigned char> mBytes;  ///< the block of records being decoded
};

}  // namespace

std::unique_ptr<PointReader> openPlyPoints(std::unique_ptr<InputFile> file,
                                           const ReadOptions& options) {
    const std::filesystem::path path = file->path();
    PlyHeader header = readPlyHeader(*file);
    const auto v = header.findElement("vertex");
    if (!v) throw InputError(path, "PLY has no 'vertex' element");
    const PlyElement& el = header.elements[*v];
    if (!el.find("x") || !el.find("y") || !el.find("z")) {
        throw InputError(path, "PLY vertex element lacks an x, y or z property");
    }
    for (const char* axis : {"x", "y", "z"}) {
        if (el.properties[*el.find(axis)].isList) {
            throw InputError(path, std::string("PLY property '") + axis + "' is a list");
        }
    }
    // A binary file must be long enough for the fixed-size vertex records it declares.
    const std::size_t recordBytes = el.fixedRecordBytes();
    if (header.encoding != PlyEncoding::Ascii && recordBytes > 0 && *v == 0) {
        // A hostile count must not wrap the product: overflow means "too long" as well.
        std::uint64_t need = 0;
        const bool wraps = __builtin_mul_overflow(el.count, std::uint64_t{recordBytes}, &need) ||
                           __builtin_add_overflow(need, std::uint64_t{header.dataOffset}, &need);
        if (wraps || file->size() < need) {
            char bytes[32];
            std::snprintf(bytes, sizeof bytes, "%.0f",
                          double(header.dataOffset) + double(el.count) * double(recordBytes));
            throw InputError(path, "truncated: header declares " + std::to_string(el.count) +
                                       " vertices (" + bytes + " bytes) but the file has " +
                                       std::to_string(file->size()) + " bytes");
        }
    }

    PointFileInfo info;
    info.path = path;
    info.format = PointFormat::Ply;
    info.encoding = plyEncodingName(header.encoding);
    info.declaredPoints = el.count;
    for (const auto& p : el.properties) {
        info.properties.push_back(p.isList ? "list " + p.name
                                           : std::string(plyTypeName(p.type)) + " " + p.name);
    }
    Vec3d offset{0.0, 0.0, 0.0};
    // Files converted with a shifted origin record it as "comment offset_xyz X Y Z"; adding
    // it back gives the original coordinates.
    for (const std::string& c : header.comments) {
        if (c.rfind("offset_xyz ", 0) == 0) {
            std::istringstream in(c.substr(11));
            Vec3d o;
            if (in >> o[0] >> o[1] >> o[2]) {
                offset = o;
                info.originHint = o;
                info.facts.emplace_back("offset_xyz", c.substr(11));
            }
        }
    }
    // vdbrecon's own files state their bounds (world coordinates) as "comment bounds X0 Y0 Z0
    // X1 Y1 Z1", as a LAS header does: tiled runs then need no scan for them.
    for (const std::string& c : header.comments) {
        if (c.rfind("bounds ", 0) != 0) continue;
        std::istringstream in(c.substr(7));
        Vec3d lo, hi;
        if (in >> lo[0] >> lo[1] >> lo[2] >> hi[0] >> hi[1] >> hi[2] && lo[0] <= hi[0] &&
            lo[1] <= hi[1] && lo[2] <= hi[2]) {
            BBoxd box;
            box.expand(lo);
            box.expand(hi);
            info.declaredBounds = box;
            info.facts.emplace_back("bounds", c.substr(7, c.find_last_not_of(' ') - 6));
        }
    }
    for (const auto& e : header.elements) {
        info.facts.emplace_back("element " + e.name, std::to_string(e.count));
    }
    info.attributes = PropertyMap(el).attributes();
    return std::make_unique<PlyPointReader>(std::move(info), options, std::move(file),
                                            std::move(header), *v, offset);
}

}  // namespace vdbrecon::detail
