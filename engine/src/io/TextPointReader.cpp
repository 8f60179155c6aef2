// Text point reader: XYZ, PTS, TXT, CSV, ASC. One point per line, values separated by
// whitespace, commas or semicolons; '#' and '//' start comment lines.
//
// Columns come from a header line when the first non-comment line (or a '//'-prefixed
// comment before the data) holds names; otherwise from the column count:
//   3: x y z        4: x y z intensity        6: x y z nx ny nz (PTS: x y z r g b)
//   7: x y z intensity r g b                  9: x y z r g b nx ny nz
//   other counts of at least 3: x y z, the rest ignored.
// A PTS file may start with a line holding only the point count, which is then checked.
#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>

#include "io/FormatReaders.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"

namespace vdbrecon::detail {

namespace {

enum Column : int { kX, kY, kZ, kNx, kNy, kNz, kR, kG, kB, kIntensity, kClass, kLabel, kColumns };

bool isSeparator(char c) {
    return c == ' ' || c == '\t' || c == ',' || c == ';';
}

// Splits a line into fields; empty fields between separators are not kept.
void splitFields(std::string_view line, std::vector<std::string_view>& fields) {
    fields.clear();
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && isSeparator(line[i])) ++i;
        const std::size_t start = i;
        while (i < line.size() && !isSeparator(line[i])) ++i;
        if (i > start) fields.push_back(line.substr(start, i - start));
    }
}

bool parseNumber(std::string_view s, double& v) {
    const char* begin = s.data();
    if (!s.empty() && s[0] == '+') ++begin;
    auto [ptr, ec] = std::from_chars(begin, s.data() + s.size(), v);
    return ec == std::errc() && ptr == s.data() + s.size();
}

std::optional<Column> columnForName(std::string name) {
    std::transform(name.begin(), name.end(), name.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (name.starts_with("//")) name = name.substr(2);
    struct Alias {
        const char* name;
        Column column;
    };
    static constexpr Alias kAliases[] = {{"x", kX},
                                         {"y", kY},
                                         {"z", kZ},
                                         {"nx", kNx},
                                         {"ny", kNy},
                                         {"nz", kNz},
                                         {"normal_x", kNx},
                                         {"normal_y", kNy},
                                         {"normal_z", kNz},
                                         {"r", kR},
                                         {"g", kG},
                                         {"b", kB},
                                         {"red", kR},
                                         {"green", kG},
                                         {"blue", kB},
                                         {"i", kIntensity},
                                         {"intensity", kIntensity},
                                         {"scalar_intensity", kIntensity},
                                         {"classification", kClass},
                                         {"class", kClass},
                                         {"label", kLabel},
                                         {"segment", kLabel}};
    for (const auto& a : kAliases) {
        if (name == a.name) return a.column;
    }
    return std::nullopt;
}

class TextPointReader final : public PointReader {
public:
    TextPointReader(PointFileInfo info, const ReadOptions& options, std::unique_ptr<InputFile> file,
                    std::array<int, kColumns> columns, std::size_t fieldCount,
                    std::optional<std::string> firstDataLine, bool ptsIntensity)
        : PointReader(std::move(info), options),
          mFile(std::move(file)),
          mColumns(columns),
          mFieldCount(fieldCount),
          mPending(std::move(firstDataLine)),
          mPtsIntensity(ptsIntensity) {}

    std::size_t readBatch(PointBatch& batch, std::size_t maxPoints) override {
        batch.clear();
        const PointAttributes& attr = mInfo.attributes;
        while (batch.size() < maxPoints) {
            if (mPending) {
                mLine = std::move(*mPending);
                mPending.reset();
            } else if (!mFile->readLine(mLine)) {
                checkCount();
                break;
            }
            if (isBlankOrComment(mLine)) continue;
            splitFields(mLine, mFields);
            if (mFields.size() != mFieldCount) {
                throw InputError(mInfo.path, "line " + std::to_string(mFile->lineNumber()) +
                                                 ": expected " + std::to_string(mFieldCount) +
                                                 " values, found " +
                                                 std::to_string(mFields.size()));
            }
            for (std::size_t f = 0; f < mFields.size(); ++f) {
                if (!parseNumber(mFields[f], mNumbers[f])) {
                    throw InputError(mInfo.path, "line " + std::to_string(mFile->lineNumber()) +
                                                     ": '" + std::string(mFields[f]) +
                                                     "' is not a number");
                }
            }
            const std::uint64_t index = mSeen++;
            const Vec3d p{value(kX), value(kY), value(kZ)};
            if (!finite(p)) {
                rejectInvalid(index, "line " + std::to_string(mFile->lineNumber()));
                continue;
            }
            batch.positions.push_back(p);
            if (attr.normals) {
                batch.normals.push_back({static_cast<float>(value(kNx)),
                                         static_cast<float>(value(kNy)),
                                         static_cast<float>(value(kNz))});
            }
            if (attr.colors) {
                batch.colors.push_back({channel(kR), channel(kG), channel(kB)});
            }
            if (attr.intensity) {
                // Leica PTS intensities run from -2048 to 2047.
                const double i = value(kIntensity) + (mPtsIntensity ? 2048.0 : 0.0);
                batch.intensities.push_back(clampedCast<std::uint16_t>(std::round(i)));
            }
            if (attr.classification) {
                batch.classifications.push_back(clampedCast<std::uint8_t>(value(kClass)));
            }
            if (attr.labels) batch.labels.push_back(clampedCast<std::int32_t>(value(kLabel), -1));
        }
        return batch.size();
    }

    static bool isBlankOrComment(std::string_view line) {
        const auto start = line.find_first_not_of(" \t");
        if (start == std::string_view::npos) return true;
        return line[start] == '#' || line.substr(start).starts_with("//");
    }

private:
    double value(Column c) const { return mNumbers[static_cast<std::size_t>(mColumns[c])]; }
    std::uint8_t channel(Column c) const { return clampedCast<std::uint8_t>(std::round(value(c))); }

    void checkCount() const {
        if (mInfo.declaredPoints && *mInfo.declaredPoints != mSeen) {
            throw InputError(mInfo.path, "count line says " +
                                             std::to_string(*mInfo.declaredPoints) +
                                             " points but the file has " + std::to_string(mSeen));
        }
    }

    std::unique_ptr<InputFile> mFile;
    std::array<int, kColumns> mColumns;
    std::size_t mFieldCount;
    std::optional<std::string> mPending;
    bool mPtsIntensity;
    std::string mLine;
    std::vector<std::string_view> mFields;
    std::array<double, 64> mNumbers{};
    std::uint64_t mSeen = 0;
};

// Columns by position for a file without a header line.
std::array<int, kColumns> columnsByCount(std::size_t n, bool pts) {
    std::array<int, kColumns> c;
    c.fill(-1);
    c[kX] = 0;
    c[kY] = 1;
    c[kZ] = 2;
    auto set = [&](std::initializer_list<Column> cols, int first) {
        for (Column col : cols) c[col] = first++;
    };
    if (n == 4) set({kIntensity}, 3);
    if (n == 6 && pts) set({kR, kG, kB}, 3);
    if (n == 6 && !pts) set({kNx, kNy, kNz}, 3);
    if (n == 7) set({kIntensity, kR, kG, kB}, 3);
    if (n == 9) set({kR, kG, kB, kNx, kNy, kNz}, 3);
    return c;
}

}  // namespace

namespace {

// What precedes the records of a text file: the columns a header names (when it has one),
// and the first data line, read already.
struct Preamble {
    std::array<int, kColumns> columns;
    bool haveHeader = false;
    std::vector<std::string> names;
    std::optional<std::string> firstData;
};

// Scans comments, an optional count line (into info.declaredPoints) and an optional header up
// to the first data line.
Preamble scanPreamble(InputFile& file, const std::filesystem::path& path, PointFileInfo& info) {
    Preamble pre;
    pre.columns.fill(-1);
    auto& columns = pre.columns;
    auto& haveHeader = pre.haveHeader;
    auto& names = pre.names;
    std::vector<std::string_view> fields;
    std::string line;
    auto takeHeader = [&](std::string_view text) {
        splitFields(text, fields);
        std::array<int, kColumns> c;
        c.fill(-1);
        names.clear();
        for (std::size_t f = 0; f < fields.size(); ++f) {
            names.emplace_back(fields[f]);
            if (auto col = columnForName(std::string(fields[f]))) c[*col] = static_cast<int>(f);
        }
        if (c[kX] < 0 || c[kY] < 0 || c[kZ] < 0) return false;
        columns = c;
        haveHeader = true;
        return true;
    };
    while (file.readLine(line)) {
        const auto start = line.find_first_not_of(" \t");
        if (start == std::string::npos) continue;
        const std::string_view s = std::string_view(line).substr(start);
        if (s.starts_with("#") || s.starts_with("//")) {
            if (!haveHeader && s.starts_with("//")) takeHeader(s.substr(2));
            continue;
        }
        splitFields(s, fields);
        double v = 0;
        const bool numeric = std::all_of(fields.begin(), fields.end(),
                                         [&](std::string_view f) { return parseNumber(f, v); });
        if (!numeric) {
            if (haveHeader || !takeHeader(s)) {
                throw InputError(path, "line " + std::to_string(file.lineNumber()) +
                                           ": not numbers, and not a header naming x, y and z "
                                           "columns");
            }
            continue;
        }
        if (fields.size() == 1 && !info.declaredPoints && !haveHeader) {
            // A lone integer before the data is a PTS-style count line.
            std::uint64_t count = 0;
            auto [ptr, ec] =
                std::from_chars(fields[0].data(), fields[0].data() + fields[0].size(), count);
            if (ec == std::errc() && ptr == fields[0].data() + fields[0].size()) {
                info.declaredPoints = count;
                continue;
            }
        }
        pre.firstData = line;
        break;
    }
    return pre;
}

// The number of values per line, from the first data line, and the columns they hold.
std::size_t dataColumns(InputFile& file, const std::filesystem::path& path,
                        const PointFileInfo& info, bool pts, Preamble& pre) {
    auto& columns = pre.columns;
    const auto& names = pre.names;
    std::vector<std::string_view> fields;
    std::size_t fieldCount = 0;
    if (pre.firstData) {
        splitFields(*pre.firstData, fields);
        fieldCount = fields.size();
        if (fieldCount < 3 || fieldCount > 64) {
            throw InputError(path, "line " + std::to_string(file.lineNumber()) + ": " +
                                       std::to_string(fieldCount) +
                                       " values per line; expected between 3 and 64");
        }
        if (!pre.haveHeader) {
            columns = columnsByCount(fieldCount, pts);
        } else if (fieldCount != names.size()) {
            throw InputError(path, "line " + std::to_string(file.lineNumber()) + ": header names " +
                                       std::to_string(names.size()) + " columns but the data has " +
                                       std::to_string(fieldCount));
        }
    } else if (info.declaredPoints.value_or(0) > 0) {
        throw InputError(path, "count line says " + std::to_string(*info.declaredPoints) +
                                   " points but the file has none");
    }

    return fieldCount;
}

}  // namespace

std::unique_ptr<PointReader> openTextPoints(std::unique_ptr<InputFile> file,
                                            const ReadOptions& options) {
    const std::filesystem::path path = file->path();
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    const bool pts = ext == ".pts";

    PointFileInfo info;
    info.path = path;
    info.format = PointFormat::Text;
    info.encoding = ext.empty() ? "text" : ext.substr(1);
    Preamble pre = scanPreamble(*file, path, info);
    const std::size_t fieldCount = dataColumns(*file, path, info, pts, pre);
    const auto& columns = pre.columns;
    const bool haveHeader = pre.haveHeader;
    const char* kNames[kColumns] = {
        "x",      "y", "z", "nx", "ny", "nz", "red", "green", "blue", "intensity", "classification",
        "segment"};
    for (int c = 0; c < kColumns; ++c) {
        if (columns[c] >= 0) info.properties.emplace_back(kNames[c]);
    }
    info.attributes.normals = columns[kNx] >= 0 && columns[kNy] >= 0 && columns[kNz] >= 0;
    info.attributes.colors = columns[kR] >= 0 && columns[kG] >= 0 && columns[kB] >= 0;
    info.attributes.intensity = columns[kIntensity] >= 0;
    info.attributes.classification = columns[kClass] >= 0;
    info.attributes.labels = columns[kLabel] >= 0;
    info.facts.emplace_back("columns", std::to_string(fieldCount));
    info.facts.emplace_back("header line", haveHeader ? "yes" : "no");
    return std::make_unique<TextPointReader>(std::move(info), options, std::move(file), columns,
                                             fieldCount, std::move(pre.firstData), pts);
}

}  // namespace vdbrecon::detail
