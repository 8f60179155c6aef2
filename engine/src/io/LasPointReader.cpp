// LAS 1.0–1.4 point reader (ASPRS LAS specification R15), point data record formats 0–10.
// Integer coordinates are scaled and offset in double; extra bytes after the standard
// fields of a record are skipped; waveform data and extended VLRs are ignored.
#include <cmath>
#include <cstdio>

#include "io/FormatReaders.h"
#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"

namespace vdbrecon::detail {

namespace {

constexpr std::size_t kHeader12Bytes = 227;  // LAS 1.0–1.2 public header block
constexpr std::size_t kHeader14Bytes = 375;  // LAS 1.4 public header block

// Standard record size per point format, and where RGB starts (0: no colour).
constexpr std::uint16_t kRecordBytes[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
constexpr std::uint16_t kRgbOffset[11] = {0, 0, 20, 28, 0, 28, 0, 30, 30, 0, 30};

struct LasHeader {
    int versionMajor = 0, versionMinor = 0;
    std::uint16_t headerSize = 0;
    std::uint32_t pointOffset = 0;
    std::uint32_t vlrCount = 0;
    int pointFormat = 0;
    std::uint16_t recordLength = 0;
    std::uint64_t pointCount = 0;
    std::uint32_t legacyCount = 0;
    Vec3d scale{}, offset{}, min{}, max{};
};

std::string formatDouble(double v) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.12g", v);
    return buf;
}

std::string formatVec(const Vec3d& v) {
    return formatDouble(v[0]) + " " + formatDouble(v[1]) + " " + formatDouble(v[2]);
}

class LasPointReader final : public PointReader {
public:
    LasPointReader(PointFileInfo info, const ReadOptions& options, std::unique_ptr<InputFile> file,
                   const LasHeader& header)
        : PointReader(std::move(info), options), mFile(std::move(file)), mHeader(header) {
        mFile->seek(mHeader.pointOffset);
    }

    std::size_t read(PointBatch& batch, std::size_t maxPoints) override {
        batch.clear();
        const std::uint64_t left = mHeader.pointCount - mDone;
        const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(left, maxPoints));
        if (n == 0) return 0;
        const std::size_t len = mHeader.recordLength;
        mChunk.resize(n * len);
        mFile->readExact(mChunk.data(), mChunk.size(), "LAS point records");
        const int format = mHeader.pointFormat;
        const bool extended = format >= 6;
        const std::size_t rgb = kRgbOffset[format];
        batch.positions.resize(n);
        batch.intensities.resize(n);
        batch.classifications.resize(n);
        if (rgb) batch.colors.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            const unsigned char* r = mChunk.data() + i * len;
            for (int a = 0; a < 3; ++a) {
                batch.positions[i][a] =
                    loadLittle<std::int32_t>(r + 4 * a) * mHeader.scale[a] + mHeader.offset[a];
            }
            batch.intensities[i] = loadLittle<std::uint16_t>(r + 12);
            // Formats 0–5 pack the class into the low 5 bits (the top 3 are flags).
            batch.classifications[i] = extended ? r[16] : static_cast<std::uint8_t>(r[15] & 0x1f);
            if (rgb) {
                for (int c = 0; c < 3; ++c) {
                    // LAS colours are 16-bit; keep the high byte.
                    batch.colors[i][c] =
                        static_cast<std::uint8_t>(loadLittle<std::uint16_t>(r + rgb + 2 * c) >> 8);
                }
            }
        }
        mDone += n;
        return n;
    }

private:
    std::unique_ptr<InputFile> mFile;
    LasHeader mHeader;
    std::uint64_t mDone = 0;
    std::vector<unsigned char> mChunk;
};

}  // namespace

namespace {

// The header's fields, checked against each other and against the file's @p size.
LasHeader parseLasHeader(const unsigned char* h, std::size_t got, std::uint64_t size,
                         const std::filesystem::path& path) {
    LasHeader hd;
    hd.versionMajor = h[24];
    hd.versionMinor = h[25];
    if (hd.versionMajor != 1 || hd.versionMinor > 4) {
        throw InputError(path, "unsupported LAS version " + std::to_string(hd.versionMajor) + "." +
                                   std::to_string(hd.versionMinor) + " (supported: 1.0 to 1.4)");
    }
    hd.headerSize = loadLittle<std::uint16_t>(h + 94);
    hd.pointOffset = loadLittle<std::uint32_t>(h + 96);
    hd.vlrCount = loadLittle<std::uint32_t>(h + 100);
    hd.pointFormat = h[104];
    hd.recordLength = loadLittle<std::uint16_t>(h + 105);
    hd.legacyCount = loadLittle<std::uint32_t>(h + 107);
    for (int a = 0; a < 3; ++a) {
        hd.scale[a] = loadLittle<double>(h + 131 + 8 * a);
        hd.offset[a] = loadLittle<double>(h + 155 + 8 * a);
        hd.max[a] = loadLittle<double>(h + 179 + 16 * a);
        hd.min[a] = loadLittle<double>(h + 187 + 16 * a);
    }
    const std::size_t minHeader = hd.versionMinor >= 4 ? kHeader14Bytes : kHeader12Bytes;
    if (hd.headerSize < minHeader) {
        throw InputError(path, "LAS " + std::to_string(hd.versionMajor) + "." +
                                   std::to_string(hd.versionMinor) + " header size " +
                                   std::to_string(hd.headerSize) + " is below " +
                                   std::to_string(minHeader));
    }
    if (got < minHeader) throw InputError(path, "truncated LAS 1.4 header");
    hd.pointCount = hd.legacyCount;
    if (hd.versionMinor >= 4) {
        const auto count64 = loadLittle<std::uint64_t>(h + 247);
        if (count64 != 0) hd.pointCount = count64;
    }
    if (hd.pointFormat > 10) {
        throw InputError(path, "unsupported LAS point data format " +
                                   std::to_string(hd.pointFormat) + " (supported: 0 to 10)");
    }
    if (hd.recordLength < kRecordBytes[hd.pointFormat]) {
        throw InputError(path, "LAS point record length " + std::to_string(hd.recordLength) +
                                   " is shorter than point format " +
                                   std::to_string(hd.pointFormat) + " needs (" +
                                   std::to_string(kRecordBytes[hd.pointFormat]) + ")");
    }
    if (hd.pointOffset < hd.headerSize) {
        throw InputError(path, "LAS offset to point data (" + std::to_string(hd.pointOffset) +
                                   ") lies inside the header");
    }
    for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(hd.scale[a]) || hd.scale[a] == 0.0 || !std::isfinite(hd.offset[a])) {
            throw InputError(path, "LAS scale or offset is zero or not finite");
        }
        // Every int32 coordinate times the scale plus the offset must be finite, so that no
        // point can overflow to infinity.
        if (!std::isfinite(std::abs(hd.scale[a]) * 0x1p31 + std::abs(hd.offset[a]))) {
            throw InputError(path, std::string("LAS ") + "XYZ"[a] + " scale " +
                                       formatDouble(hd.scale[a]) + " and offset " +
                                       formatDouble(hd.offset[a]) +
                                       " overflow double precision for 32-bit coordinates");
        }
    }
    // Compare by division first so that a hostile count cannot overflow the product.
    const std::uint64_t room = size > hd.pointOffset ? size - hd.pointOffset : 0;
    if (hd.pointCount > room / hd.recordLength) {
        // In floating point: the product of a hostile count would wrap in 64 bits.
        char need[32];
        std::snprintf(need, sizeof need, "%.0f",
                      double(hd.pointOffset) + double(hd.pointCount) * double(hd.recordLength));
        throw InputError(path, "truncated: header declares " + std::to_string(hd.pointCount) +
                                   " points ending at byte offset " + need + " but the file has " +
                                   std::to_string(size) + " bytes");
    }

    return hd;
}

// What the header tells of the file, for info and the readers' callers.
PointFileInfo lasInfo(const std::filesystem::path& path, const LasHeader& hd,
                      const unsigned char* h) {
    PointFileInfo info;
    info.path = path;
    info.format = PointFormat::Las;
    info.encoding = std::to_string(hd.versionMajor) + "." + std::to_string(hd.versionMinor) +
                    ", point format " + std::to_string(hd.pointFormat);
    info.declaredPoints = hd.pointCount;
    info.attributes.intensity = true;
    info.attributes.classification = true;
    info.attributes.colors = kRgbOffset[hd.pointFormat] != 0;
    info.properties = {"X", "Y", "Z", "intensity", "classification"};
    if (info.attributes.colors) {
        info.properties.insert(info.properties.end(), {"red", "green", "blue"});
    }
    if (hd.min[0] <= hd.max[0] && std::isfinite(hd.min[0])) {
        info.originHint = hd.min;
        BBoxd box;
        box.expand(hd.min);
        box.expand(hd.max);
        info.declaredBounds = box;
    }
    auto text = [&](std::size_t at, std::size_t n) {
        std::string s(reinterpret_cast<const char*>(h + at), n);
        s.erase(s.find_last_not_of(std::string("\0 ", 2)) + 1);
        return s;
    };
    info.facts = {
        {"version", std::to_string(hd.versionMajor) + "." + std::to_string(hd.versionMinor)},
        {"point format", std::to_string(hd.pointFormat)},
        {"record length", std::to_string(hd.recordLength)},
        {"extra bytes per point", std::to_string(hd.recordLength - kRecordBytes[hd.pointFormat])},
        {"point count", std::to_string(hd.pointCount)},
        {"legacy point count", std::to_string(hd.legacyCount)},
        {"scale", formatVec(hd.scale)},
        {"offset", formatVec(hd.offset)},
        {"header min", formatVec(hd.min)},
        {"header max", formatVec(hd.max)},
        {"system identifier", text(26, 32)},
        {"generating software", text(58, 32)},
        {"creation day/year", std::to_string(loadLittle<std::uint16_t>(h + 90)) + "/" +
                                  std::to_string(loadLittle<std::uint16_t>(h + 92))},
        {"VLRs", std::to_string(hd.vlrCount)},
        {"global encoding", std::to_string(loadLittle<std::uint16_t>(h + 6))},
    };
    return info;
}

}  // namespace

std::unique_ptr<PointReader> openLasPoints(std::unique_ptr<InputFile> file,
                                           const ReadOptions& options) {
    const std::filesystem::path path = file->path();
    unsigned char h[kHeader14Bytes] = {};
    const std::size_t got = file->read(h, sizeof(h));
    if (got < 4 || std::string_view(reinterpret_cast<char*>(h), 4) != "LASF") {
        throw InputError(path, "not a LAS file (bad signature, expected 'LASF')");
    }
    if (got < kHeader12Bytes) {
        throw InputError(path, "truncated LAS header: " + std::to_string(got) + " bytes, need " +
                                   std::to_string(kHeader12Bytes));
    }
    const LasHeader hd = parseLasHeader(h, got, file->size(), path);
    return std::make_unique<LasPointReader>(lasInfo(path, hd, h), options, std::move(file), hd);
}

}  // namespace vdbrecon::detail
