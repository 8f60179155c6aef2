// PCD 0.7 point reader (the Point Cloud Library's format): DATA ascii, binary and
// binary_compressed (LZF, field-major). Points with a NaN coordinate are "no return" by the
// format's convention (organized clouds keep one entry per pixel) and are skipped; VIEWPOINT's
// translation is the sensor origin.
//
// Memory: ascii and binary data stream in batches. binary_compressed stores each field for
// all points one after another, so its block is decompressed whole (points × point size).
#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>

#include "io/FormatReaders.h"
#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"

namespace vdbrecon::detail {

namespace {

enum class Data { Ascii, Binary, BinaryCompressed };

struct PcdField {
    std::string name;
    std::size_t size = 4;
    char type = 'F';
    std::size_t count = 1;
    std::size_t offset = 0;  ///< byte offset inside a binary record
    std::size_t token = 0;   ///< first value's position on an ascii line
};

struct PcdHeader {
    std::vector<PcdField> fields;
    std::uint64_t width = 0, height = 1, points = 0;
    std::size_t recordBytes = 0, tokensPerLine = 0;
    Data data = Data::Ascii;
    std::optional<Vec3d> viewpoint;
    std::string version;
};

std::vector<std::string_view> words(std::string_view line) {
    std::vector<std::string_view> out;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
        const std::size_t s = i;
        while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
        if (i > s) out.push_back(line.substr(s, i - s));
    }
    return out;
}

template <typename T>
bool parseWord(std::string_view w, T& v) {
    auto [ptr, ec] = std::from_chars(w.data(), w.data() + w.size(), v);
    return ec == std::errc() && ptr == w.data() + w.size();
}

double decodeValue(const unsigned char* p, char type, std::size_t size) {
    switch (type) {
        case 'F':
            return size == 8 ? loadLittle<double>(p) : loadLittle<float>(p);
        case 'U':
            switch (size) {
                case 1:
                    return p[0];
                case 2:
                    return loadLittle<std::uint16_t>(p);
                case 4:
                    return loadLittle<std::uint32_t>(p);
                default:
                    return static_cast<double>(loadLittle<std::uint64_t>(p));
            }
        default:
            switch (size) {
                case 1:
                    return static_cast<std::int8_t>(p[0]);
                case 2:
                    return loadLittle<std::int16_t>(p);
                case 4:
                    return loadLittle<std::int32_t>(p);
                default:
                    return static_cast<double>(loadLittle<std::int64_t>(p));
            }
    }
}

// Field indices of the attributes vdbrecon keeps.
struct FieldMap {
    int x = -1, y = -1, z = -1, nx = -1, ny = -1, nz = -1, rgb = -1, intensity = -1, label = -1;
};

class PcdPointReader final : public PointReader {
public:
    PcdPointReader(PointFileInfo info, const ReadOptions& options, std::unique_ptr<InputFile> file,
                   PcdHeader header, FieldMap map, std::vector<unsigned char> block)
        : PointReader(std::move(info), options),
          mFile(std::move(file)),
          mHeader(std::move(header)),
          mMap(map),
          mBlock(std::move(block)) {}

    std::size_t readBatch(PointBatch& batch, std::size_t maxPoints) override {
        batch.clear();
        while (batch.size() < maxPoints && mNext < mHeader.points) {
            switch (mHeader.data) {
                case Data::Ascii:
                    readAscii(batch, maxPoints);
                    break;
                case Data::Binary:
                    readBinary(batch, maxPoints);
                    break;
                case Data::BinaryCompressed:
                    readCompressed(batch, maxPoints);
                    break;
            }
        }
        return batch.size();
    }

private:
    // Emits point mNext (then advances) from a field accessor: value(f) gives the first value
    // of field f as double, rgbBits(f) its raw 32 bits.
    template <typename Value, typename Bits>
    void emit(PointBatch& batch, Value value, Bits rgbBits, const std::string& where) {
        const std::uint64_t index = mNext++;
        const Vec3d p{value(mMap.x), value(mMap.y), value(mMap.z)};
        if (std::isnan(p[0]) || std::isnan(p[1]) || std::isnan(p[2])) {
            ++mSkippedNoReturn;
            return;
        }
        if (!finite(p)) {
            rejectInvalid(index, where);
            return;
        }
        batch.positions.push_back(p);
        const PointAttributes& a = mInfo.attributes;
        if (a.normals) {
            batch.normals.push_back({static_cast<float>(value(mMap.nx)),
                                     static_cast<float>(value(mMap.ny)),
                                     static_cast<float>(value(mMap.nz))});
        }
        if (a.colors) {
            const std::uint32_t c = rgbBits(mMap.rgb);
            batch.colors.push_back({static_cast<std::uint8_t>(c >> 16),
                                    static_cast<std::uint8_t>(c >> 8),
                                    static_cast<std::uint8_t>(c)});
        }
        if (a.intensity) {
            const double i = value(mMap.intensity);
            // PCL stores intensity as float, either 0–1 or sensor counts.
            const double scaled = i <= 1.0 ? i * 65535.0 : i;
            batch.intensities.push_back(clampedCast<std::uint16_t>(scaled + 0.5));
        }
        if (a.labels) batch.labels.push_back(clampedCast<std::int32_t>(value(mMap.label), -1));
    }

    void readAscii(PointBatch& batch, std::size_t maxPoints) {
        while (batch.size() < maxPoints && mNext < mHeader.points) {
            if (!mFile->readLine(mLine)) {
                throw InputError(mInfo.path,
                                 "truncated: POINTS says " + std::to_string(mHeader.points) +
                                     " but the data ends after " + std::to_string(mNext));
            }
            const auto w = words(mLine);
            if (w.empty()) continue;
            if (w.size() != mHeader.tokensPerLine) {
                throw InputError(mInfo.path, "line " + std::to_string(mFile->lineNumber()) +
                                                 ": expected " +
                                                 std::to_string(mHeader.tokensPerLine) +
                                                 " values, found " + std::to_string(w.size()));
            }
            auto fail = [&](std::string_view token) {
                return InputError(mInfo.path, "line " + std::to_string(mFile->lineNumber()) +
                                                  ": '" + std::string(token) + "' is not a number");
            };
            auto value = [&](int f) {
                const std::string_view t = w[mHeader.fields[f].token];
                double v = 0;
                if (!parseWord(t, v)) throw fail(t);
                return v;
            };
            auto bits = [&](int f) -> std::uint32_t {
                const PcdField& field = mHeader.fields[f];
                const std::string_view t = w[field.token];
                if (field.type == 'F') {
                    float v = 0;
                    if (!parseWord(t, v)) throw fail(t);
                    return std::bit_cast<std::uint32_t>(v);
                }
                std::uint32_t v = 0;
                if (!parseWord(t, v)) throw fail(t);
                return v;
            };
            emit(batch, value, bits, "line " + std::to_string(mFile->lineNumber()));
        }
    }

    void readBinary(PointBatch& batch, std::size_t maxPoints) {
        const std::size_t n = static_cast<std::size_t>(
            std::min<std::uint64_t>(maxPoints - batch.size(), mHeader.points - mNext));
        const std::size_t rec = mHeader.recordBytes;
        mChunk.resize(n * rec);
        mFile->readExact(mChunk.data(), mChunk.size(), "PCD binary points");
        for (std::size_t i = 0; i < n; ++i) {
            const unsigned char* r = mChunk.data() + i * rec;
            auto value = [&](int f) {
                const PcdField& field = mHeader.fields[f];
                return decodeValue(r + field.offset, field.type, field.size);
            };
            auto bits = [&](int f) {
                return loadLittle<std::uint32_t>(r + mHeader.fields[f].offset);
            };
            emit(batch, value, bits, "record " + std::to_string(mNext));
        }
    }

    void readCompressed(PointBatch& batch, std::size_t maxPoints) {
        const std::uint64_t points = mHeader.points;
        while (batch.size() < maxPoints && mNext < points) {
            const std::uint64_t i = mNext;
            auto at = [&](int f) {
                const PcdField& field = mHeader.fields[f];
                return mBlock.data() + points * field.offset + i * field.size * field.count;
            };
            auto value = [&](int f) {
                const PcdField& field = mHeader.fields[f];
                return decodeValue(at(f), field.type, field.size);
            };
            auto bits = [&](int f) { return loadLittle<std::uint32_t>(at(f)); };
            emit(batch, value, bits, "record " + std::to_string(i));
        }
    }

    std::unique_ptr<InputFile> mFile;
    PcdHeader mHeader;
    FieldMap mMap;
    std::vector<unsigned char> mBlock;  ///< decompressed data (binary_compressed only)
    std::vector<unsigned char> mChunk;
    std::string mLine;
    std::uint64_t mNext = 0;
};

PcdHeader parseHeader(InputFile& file) {
    PcdHeader h;
    std::string line;
    bool haveSize = false, haveType = false, havePoints = false;
    std::vector<std::string_view> w;
    auto fail = [&](const std::string& problem) {
        return InputError(file.path(),
                          "PCD header line " + std::to_string(file.lineNumber()) + ": " + problem);
    };
    for (;;) {
        if (!file.readLine(line)) throw InputError(file.path(), "PCD header has no DATA line");
        w = words(line);
        if (w.empty() || w[0].starts_with("#")) continue;
        const std::string_view key = w[0];
        const std::size_t n = w.size() - 1;
        if (key == "VERSION") {
            h.version = n > 0 ? std::string(w[1]) : "";
        } else if (key == "FIELDS" || key == "COLUMNS") {
            h.fields.resize(n);
            for (std::size_t i = 0; i < n; ++i) h.fields[i].name = std::string(w[i + 1]);
        } else if (key == "SIZE" || key == "TYPE" || key == "COUNT") {
            if (n != h.fields.size()) {
                throw fail(std::string(key) + " lists " + std::to_string(n) + " entries for " +
                           std::to_string(h.fields.size()) + " fields");
            }
            for (std::size_t i = 0; i < n; ++i) {
                PcdField& f = h.fields[i];
                const std::string_view v = w[i + 1];
                if (key == "TYPE") {
                    if (v.size() != 1 || (v[0] != 'F' && v[0] != 'U' && v[0] != 'I')) {
                        throw fail("TYPE must be F, U or I, not '" + std::string(v) + "'");
                    }
                    f.type = v[0];
                } else if (key == "SIZE") {
                    if (!parseWord(v, f.size) ||
                        (f.size != 1 && f.size != 2 && f.size != 4 && f.size != 8)) {
                        throw fail("SIZE must be 1, 2, 4 or 8, not '" + std::string(v) + "'");
                    }
                } else if (!parseWord(v, f.count) || f.count == 0 || f.count > 4096) {
                    throw fail("bad COUNT '" + std::string(v) + "'");
                }
            }
            if (key == "SIZE") haveSize = true;
            if (key == "TYPE") haveType = true;
        } else if (key == "WIDTH") {
            if (n != 1 || !parseWord(w[1], h.width)) throw fail("bad WIDTH");
        } else if (key == "HEIGHT") {
            if (n != 1 || !parseWord(w[1], h.height)) throw fail("bad HEIGHT");
        } else if (key == "VIEWPOINT") {
            double v[7];
            if (n != 7) throw fail("VIEWPOINT needs 7 values (tx ty tz qw qx qy qz)");
            for (int i = 0; i < 7; ++i) {
                if (!parseWord(w[i + 1], v[i])) throw fail("bad VIEWPOINT value");
            }
            h.viewpoint = Vec3d{v[0], v[1], v[2]};
        } else if (key == "POINTS") {
            if (n != 1 || !parseWord(w[1], h.points)) throw fail("bad POINTS");
            havePoints = true;
        } else if (key == "DATA") {
            if (n != 1) throw fail("DATA needs one of ascii, binary, binary_compressed");
            if (w[1] == "ascii") {
                h.data = Data::Ascii;
            } else if (w[1] == "binary") {
                h.data = Data::Binary;
            } else if (w[1] == "binary_compressed") {
                h.data = Data::BinaryCompressed;
            } else {
                throw fail("unknown DATA '" + std::string(w[1]) + "'");
            }
            break;
        } else {
            throw fail("unknown keyword '" + std::string(key) + "'");
        }
    }
    if (h.fields.empty()) throw InputError(file.path(), "PCD header has no FIELDS");
    if (!haveSize || !haveType) throw InputError(file.path(), "PCD header lacks SIZE or TYPE");
    if (!havePoints) h.points = h.width * h.height;
    if (h.width * h.height != h.points) {
        throw InputError(file.path(), "PCD WIDTH x HEIGHT (" + std::to_string(h.width) + " x " +
                                          std::to_string(h.height) + ") does not match POINTS " +
                                          std::to_string(h.points));
    }
    for (PcdField& f : h.fields) {
        // A float is 4 or 8 bytes: a float field of another size would be decoded past its
        // bytes (found by fuzz_pcd_points: a 4-byte read from a 2-byte field).
        if (f.type == 'F' && f.size != 4 && f.size != 8) {
            throw InputError(file.path(), "PCD field '" + f.name + "' is TYPE F with SIZE " +
                                              std::to_string(f.size) +
                                              ": a float field has SIZE 4 or 8");
        }
        f.offset = h.recordBytes;
        f.token = h.tokensPerLine;
        h.recordBytes += f.size * f.count;
        h.tokensPerLine += f.count;
    }
    return h;
}

}  // namespace

std::unique_ptr<PointReader> openPcdPoints(std::unique_ptr<InputFile> file,
                                           const ReadOptions& options) {
    const std::filesystem::path path = file->path();
    PcdHeader h = parseHeader(*file);
    FieldMap m;
    for (std::size_t i = 0; i < h.fields.size(); ++i) {
        const std::string& n = h.fields[i].name;
        const int f = static_cast<int>(i);
        int* slot = n == "x"                      ? &m.x
                    : n == "y"                    ? &m.y
                    : n == "z"                    ? &m.z
                    : n == "normal_x"             ? &m.nx
                    : n == "normal_y"             ? &m.ny
                    : n == "normal_z"             ? &m.nz
                    : (n == "rgb" || n == "rgba") ? &m.rgb
                    : n == "intensity"            ? &m.intensity
                    : n == "label"                ? &m.label
                                                  : nullptr;
        if (slot && *slot < 0) *slot = f;
    }
    if (m.x < 0 || m.y < 0 || m.z < 0) throw InputError(path, "PCD has no x, y and z fields");
    if (m.rgb >= 0 && h.fields[m.rgb].size != 4) {
        throw InputError(path, "PCD rgb field must have SIZE 4");
    }

    std::vector<unsigned char> block;
    const std::uint64_t dataStart = file->offset();
    if (h.data == Data::Binary) {
        const std::uint64_t room = file->size() - dataStart;
        if (h.recordBytes > 0 && h.points > room / h.recordBytes) {
            throw InputError(path, "truncated: POINTS " + std::to_string(h.points) + " x " +
                                       std::to_string(h.recordBytes) + " bytes need " +
                                       std::to_string(h.points * h.recordBytes) +
                                       " bytes of data after byte offset " +
                                       std::to_string(dataStart) + ", the file has " +
                                       std::to_string(room));
        }
    } else if (h.data == Data::BinaryCompressed) {
        unsigned char sizes[8];
        file->readExact(sizes, sizeof(sizes), "PCD compressed block sizes");
        const auto packed = loadLittle<std::uint32_t>(sizes);
        const auto unpacked = loadLittle<std::uint32_t>(sizes + 4);
        // LZF's densest token, a 3-byte back-reference, yields 264 bytes: a block that claims
        // more is corrupt, and must not size a buffer.
        if (unpacked > 88ull * packed) {
            throw InputError(path, "PCD compressed block of " + std::to_string(packed) +
                                       " bytes claims to unpack to " + std::to_string(unpacked) +
                                       ", more than LZF can encode (88 times)");
        }
        if (h.points > 0 && unpacked != h.points * h.recordBytes) {
            throw InputError(path, "PCD compressed block unpacks to " + std::to_string(unpacked) +
                                       " bytes but POINTS x point size is " +
                                       std::to_string(h.points * h.recordBytes));
        }
        if (packed > file->size() - file->offset()) {
            throw InputError(path, "truncated: compressed block of " + std::to_string(packed) +
                                       " bytes at byte offset " + std::to_string(file->offset()) +
                                       " runs past the end of the file");
        }
        std::vector<unsigned char> in(packed);
        file->readExact(in.data(), in.size(), "PCD compressed block");
        block.resize(unpacked);
        if (h.points > 0 && !lzfDecompress(in.data(), in.size(), block.data(), block.size())) {
            throw InputError(path, "PCD compressed block at byte offset " +
                                       std::to_string(dataStart + 8) + " is corrupt (LZF)");
        }
    }

    PointFileInfo info;
    info.path = path;
    info.format = PointFormat::Pcd;
    info.encoding = h.data == Data::Ascii    ? "ascii"
                    : h.data == Data::Binary ? "binary"
                                             : "binary_compressed";
    info.declaredPoints = h.points;
    info.sensorOrigin = h.viewpoint;
    info.attributes.normals = m.nx >= 0 && m.ny >= 0 && m.nz >= 0;
    info.attributes.colors = m.rgb >= 0;
    info.attributes.intensity = m.intensity >= 0;
    info.attributes.labels = m.label >= 0;
    for (const auto& f : h.fields) {
        info.properties.push_back(f.name + " (" + f.type + std::to_string(f.size) +
                                  (f.count > 1 ? " x" + std::to_string(f.count) : "") + ")");
    }
    info.facts = {{"version", h.version},
                  {"width", std::to_string(h.width)},
                  {"height", std::to_string(h.height)},
                  {"organized", h.height > 1 ? "yes" : "no"},
                  {"data", info.encoding}};
    if (h.viewpoint) {
        const Vec3d& v = *h.viewpoint;
        info.facts.emplace_back("viewpoint", std::to_string(v[0]) + " " + std::to_string(v[1]) +
                                                 " " + std::to_string(v[2]));
    }
    return std::make_unique<PcdPointReader>(std::move(info), options, std::move(file), std::move(h),
                                            m, std::move(block));
}

bool lzfDecompress(const unsigned char* in, std::size_t inSize, unsigned char* out,
                   std::size_t outSize) {
    std::size_t ip = 0, op = 0;
    while (ip < inSize) {
        const unsigned ctrl = in[ip++];
        if (ctrl < 32) {  // literal run of ctrl + 1 bytes
            const std::size_t len = ctrl + 1;
            if (ip + len > inSize || op + len > outSize) return false;
            std::memcpy(out + op, in + ip, len);
            ip += len;
            op += len;
            continue;
        }
        std::size_t len = ctrl >> 5;  // back-reference of len + 2 bytes
        if (len == 7) {
            if (ip >= inSize) return false;
            len += in[ip++];
        }
        if (ip >= inSize) return false;
        const std::size_t distance = ((ctrl & 0x1f) << 8) + in[ip++] + 1;
        len += 2;
        if (distance > op || op + len > outSize) return false;
        // Byte by byte: the source may overlap the bytes being written (run-length style).
        for (std::size_t k = 0; k < len; ++k, ++op) out[op] = out[op - distance];
    }
    return op == outSize;
}

}  // namespace vdbrecon::detail
