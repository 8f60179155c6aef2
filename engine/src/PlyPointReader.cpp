// PLY point reader: the "vertex" element of any PLY file, in any encoding and property order.
#include <algorithm>
#include <sstream>

#include "FormatReaders.h"
#include "vdbrecon/mesh/PlyFormat.h"
#include "vdbrecon/volume/Error.h"
#include "vdbrecon/volume/InputFile.h"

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
    return static_cast<std::uint8_t>(std::clamp(v + 0.5, 0.0, 255.0));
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

class PlyPointReader final : public PointReader {
public:
    PlyPointReader(PointFileInfo info, const ReadOptions& options, std::unique_ptr<InputFile> file,
                   PlyHeader header, std::size_t vertexElement, const Vec3d& offset)
        : PointReader(std::move(info), options),
          mFile(std::move(file)),
          mHeader(std::move(header)),
          mElement(mHeader.elements[vertexElement]),
          mMap(mElement),
          mOffset(offset) {
        // Skip elements stored before the vertices (rare, but legal).
        for (std::size_t e = 0; e < vertexElement; ++e) {
            PlyRecordReader(*mFile, mHeader, e).skipRemaining();
        }
        mRecords = std::make_unique<PlyRecordReader>(*mFile, mHeader, vertexElement);
        mValues.resize(mElement.properties.size());
    }

    std::size_t read(PointBatch& batch, std::size_t maxPoints) override {
        batch.clear();
        const auto& v = mValues;
        while (batch.size() < maxPoints && mRecords->remaining() > 0) {
            const std::uint64_t index = mElement.count - mRecords->remaining();
            mRecords->next(mValues);
            const Vec3d p{v[mMap.x] + mOffset[0], v[mMap.y] + mOffset[1], v[mMap.z] + mOffset[2]};
            if (!finite(p)) {
                rejectInvalid(index, "vertex record " + std::to_string(index));
                continue;
            }
            batch.positions.push_back(p);
            if (mMap.hasNormals) {
                batch.normals.push_back({static_cast<float>(v[*mMap.normal[0]]),
                                         static_cast<float>(v[*mMap.normal[1]]),
                                         static_cast<float>(v[*mMap.normal[2]])});
            }
            if (mMap.hasColors) {
                Rgb8 c;
                for (int a = 0; a < 3; ++a) {
                    const std::size_t i = *mMap.color[a];
                    c[a] = toColor8(v[i], mElement.properties[i].type);
                }
                batch.colors.push_back(c);
            }
            if (mMap.intensity) {
                batch.intensities.push_back(static_cast<std::uint16_t>(
                    std::clamp(v[*mMap.intensity] + 0.5, 0.0, 65535.0)));
            }
            if (mMap.classification) {
                batch.classifications.push_back(
                    static_cast<std::uint8_t>(std::clamp(v[*mMap.classification], 0.0, 255.0)));
            }
            if (mMap.label) batch.labels.push_back(static_cast<std::int32_t>(v[*mMap.label]));
        }
        return batch.size();
    }

private:
    std::unique_ptr<InputFile> mFile;
    PlyHeader mHeader;
    const PlyElement& mElement;  ///< inside mHeader, which never changes after construction
    PropertyMap mMap;
    Vec3d mOffset;
    std::unique_ptr<PlyRecordReader> mRecords;
    std::vector<double> mValues;
};

}  // namespace

std::unique_ptr<PointReader> openPlyPoints(const std::filesystem::path& path,
                                           const ReadOptions& options) {
    auto file = std::make_unique<InputFile>(path);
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
        const std::uint64_t need = header.dataOffset + el.count * recordBytes;
        if (file->size() < need) {
            throw InputError(path, "truncated: header declares " + std::to_string(el.count) +
                                       " vertices (" + std::to_string(need) +
                                       " bytes) but the file has " +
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
        if (in >> lo[0] >> lo[1] >> lo[2] >> hi[0] >> hi[1] >> hi[2] && lo[0] <= hi[0] && lo[1] <= hi[1] &&
            lo[2] <= hi[2]) {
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
