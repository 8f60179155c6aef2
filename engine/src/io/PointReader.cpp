#include "vdbrecon/engine/PointReader.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <vector>

#include "io/FormatReaders.h"
#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"

namespace vdbrecon {

const char* pointFormatName(PointFormat format) {
    switch (format) {
        case PointFormat::Ply:
            return "PLY";
        case PointFormat::Text:
            return "XYZ text";
        case PointFormat::Las:
            return "LAS";
        case PointFormat::Pcd:
            return "PCD";
    }
    return "?";
}

void PointBatch::clear() {
    forEachArray([](auto& values) { values.clear(); });
}

std::size_t PointReader::read(PointBatch& batch, std::size_t maxPoints) {
    if (!mOptions.box) return readBatch(batch, maxPoints);
    const BBoxd& box = *mOptions.box;
    std::vector<char> keep;
    for (;;) {
        const std::size_t n = readBatch(batch, maxPoints);
        if (n == 0) return 0;
        keep.assign(n, 0);
        std::size_t kept = 0;
        for (std::size_t i = 0; i < n; ++i) {
            const Vec3d& p = batch.positions[i];
            keep[i] = p[0] >= box.min[0] && p[0] <= box.max[0] && p[1] >= box.min[1] &&
                      p[1] <= box.max[1] && p[2] >= box.min[2] && p[2] <= box.max[2];
            kept += keep[i] ? 1 : 0;
        }
        mSkippedOutside += n - kept;
        if (kept == n) return n;
        batch.forEachArray([&](auto& values) {
            if (values.empty()) return;
            std::size_t to = 0;
            for (std::size_t i = 0; i < n; ++i) {
                if (keep[i]) values[to++] = values[i];
            }
            values.resize(to);
        });
        if (kept > 0) return kept;
    }
}

bool PointReader::finite(const Vec3d& p) {
    return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

void PointReader::rejectInvalid(std::uint64_t index, const std::string& where) {
    if (mOptions.skipInvalid) {
        ++mSkippedInvalid;
        return;
    }
    throw InputError::ofSetting("skipInvalid", mInfo.path,
                                "point " + std::to_string(index) + " (" + where +
                                    ") has a non-finite coordinate; skip invalid points to "
                                    "drop such points");
}

namespace {

std::string lowerExtension(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return ext;
}

// Leaves @p file at its first byte.
PointFormat detectFormat(InputFile& file) {
    const std::filesystem::path& path = file.path();
    unsigned char head[512] = {};
    const std::size_t n = file.read(head, sizeof(head));
    const std::string ext = lowerExtension(path);
    if (n == 0) throw InputError(path, "empty file");

    const std::string_view text(reinterpret_cast<const char*>(head), n);
    if (text.starts_with("ply\n") || text.starts_with("ply\r\n")) {
        file.seek(0);
        return PointFormat::Ply;
    }
    if (text.starts_with("LASF")) {  // LAS, or LAZ / COPC: the LAS reader decodes both
        file.seek(0);
        return PointFormat::Las;
    }
    if (text.starts_with("# .PCD") || text.starts_with("VERSION") || text.starts_with("FIELDS")) {
        file.seek(0);
        return PointFormat::Pcd;
    }
    if (ext == ".ply") throw InputError(path, "not a PLY file (missing 'ply' magic line)");
    if (ext == ".las") throw InputError(path, "not a LAS file (bad signature, expected 'LASF')");
    if (ext == ".laz") throw InputError(path, "not a LAZ file (bad signature, expected 'LASF')");
    if (ext == ".pcd") throw InputError(path, "not a PCD file (no '# .PCD' or VERSION header)");
    if (ext == ".xyz" || ext == ".xyzn" || ext == ".pts" || ext == ".txt" || ext == ".csv" ||
        ext == ".asc") {
        file.seek(0);
        return PointFormat::Text;
    }
    throw InputError(
        path, "unknown point format '" + ext +
                  "' (expected .ply, .las, .laz, .pcd, .xyz, .xyzn, .pts, .txt, .csv or .asc)");
}

}  // namespace

PointFormat detectPointFormat(const std::filesystem::path& path) {
    InputFile file(path);
    return detectFormat(file);
}

std::unique_ptr<PointReader> openPointReader(std::unique_ptr<InputFile> input,
                                             const ReadOptions& options) {
    switch (detectFormat(*input)) {
        case PointFormat::Ply:
            return detail::openPlyPoints(std::move(input), options);
        case PointFormat::Text:
            return detail::openTextPoints(std::move(input), options);
        case PointFormat::Las:
            return detail::openLasPoints(std::move(input), options);
        case PointFormat::Pcd:
            return detail::openPcdPoints(std::move(input), options);
    }
    throw InputError(input->path(), "unknown point format");
}

std::unique_ptr<PointReader> openPointReader(const std::filesystem::path& path,
                                             const ReadOptions& options) {
    return openPointReader(std::make_unique<InputFile>(path), options);
}

}  // namespace vdbrecon
